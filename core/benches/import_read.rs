//! Importing datasets: every episode of the DP3 zarr stores named in `UMR_BENCH_DP3` (paths
//! separated by `:`, with the layouts the fixture writer declares, `tests/python/dp3_fixture.py`)
//! and of the robomimic HDF5 files in `UMR_BENCH_HDF5` and `LeRobot` datasets in
//! `UMR_BENCH_LEROBOT` (state layout `pos3,quat_xyzw4,gripper1`), read into validated episodes.
//! `bench/import_vs_python.sh` writes realistic files and runs this next to zarr and h5py
//! reading the same arrays.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use umr_core::import::{ImportOptions, read_episodes};

fn bench_import(c: &mut Criterion) {
    let dp3 = std::env::var_os("UMR_BENCH_DP3").unwrap_or_default();
    let hdf5 = std::env::var_os("UMR_BENCH_HDF5").unwrap_or_default();
    let lerobot = std::env::var_os("UMR_BENCH_LEROBOT").unwrap_or_default();
    if dp3.is_empty() && hdf5.is_empty() && lerobot.is_empty() {
        eprintln!(
            "import_read: set UMR_BENCH_DP3 or UMR_BENCH_HDF5 (bench/import_vs_python.sh does)"
        );
        return;
    }
    let (Ok(state_layout), Ok(action_layout)) =
        ("skip7,pos3,quat_xyzw4".parse(), "skip6,gripper_pm1".parse())
    else {
        eprintln!("import_read: bad layouts");
        return;
    };
    let options = ImportOptions {
        state_layout: Some(state_layout),
        action_layout: Some(action_layout),
        ..ImportOptions::default()
    };
    let lerobot_options = ImportOptions {
        state_layout: "pos3,quat_xyzw4,gripper1".parse().ok(),
        ..ImportOptions::default()
    };
    let mut group = c.benchmark_group("import_read");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(10));
    let paths = std::env::split_paths(&dp3)
        .map(|p| (p, options.clone()))
        .chain(std::env::split_paths(&hdf5).map(|p| (p, ImportOptions::default())))
        .chain(std::env::split_paths(&lerobot).map(|p| (p, lerobot_options.clone())))
        .filter(|(p, _)| !p.as_os_str().is_empty());
    for (path, options) in paths {
        let points = match read_episodes(&path, &options) {
            // Points for datasets with clouds, frames for trajectory-only ones.
            Ok(all) => all
                .iter()
                .map(|i| i.episode.points().len().max(i.episode.frames()) as u64)
                .sum(),
            Err(error) => {
                eprintln!("import_read: {error}");
                continue;
            }
        };
        group.throughput(Throughput::Elements(points));
        let name = path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        group.bench_function(name, |b| {
            b.iter(|| read_episodes(black_box(&path), &options).map(|all| all.len()));
        });
    }
    group.finish();
}

criterion_group!(benches, bench_import);
criterion_main!(benches);
