//! Importing DP3 replay buffers: every episode of the zarr stores named in `UMR_BENCH_DP3`
//! (paths separated by `:`) read into validated episodes, with the layouts the fixture writer
//! declares (`tests/python/dp3_fixture.py`). `bench/import_vs_zarr.sh` writes a realistic buffer
//! and runs this next to zarr reading the same arrays.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use umr_core::import::{ImportOptions, read_episodes};

fn bench_import(c: &mut Criterion) {
    let Some(paths) = std::env::var_os("UMR_BENCH_DP3") else {
        eprintln!("import_read: set UMR_BENCH_DP3 (bench/import_vs_zarr.sh does)");
        return;
    };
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
    let mut group = c.benchmark_group("import_read");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(10));
    for path in std::env::split_paths(&paths) {
        let points = match read_episodes(&path, &options) {
            Ok(all) => all.iter().map(|i| i.episode.points().len() as u64).sum(),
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
