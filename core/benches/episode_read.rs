//! Reading a shared 222×8192 robosuite episode: from a path (file read + inflate + decode +
//! validation) and from bytes already in memory. `bench/read_vs_numpy.sh` runs this next to
//! numpy's `np.load` of every array of the same file (and of a stored copy, `UMR_BENCH_STORED`).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use umr_core::episode::{read_npz_bytes, read_npz_file};

fn episode_path() -> PathBuf {
    let shared = std::env::var_os("UMR_SHARED_DIR").map_or_else(
        || {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("..")
                .join("shared")
        },
        PathBuf::from,
    );
    shared
        .join("data")
        .join("robosuite_lift")
        .join("lift_s0_e00.npz")
}

fn bench_read(c: &mut Criterion) {
    let path = episode_path();
    let bytes = match std::fs::read(&path) {
        Ok(bytes) => bytes,
        Err(error) => {
            eprintln!(
                "episode_read: cannot read {}: {error} (set UMR_SHARED_DIR)",
                path.display()
            );
            return;
        }
    };
    let points = match read_npz_bytes("lift_s0_e00.npz", &bytes) {
        Ok(episode) => episode.points().len() as u64,
        Err(error) => {
            eprintln!("episode_read: {error}");
            return;
        }
    };
    let mut group = c.benchmark_group("episode_read");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(8));
    group.throughput(Throughput::Elements(points));
    group.bench_function("read_npz_file", |b| {
        b.iter(|| read_npz_file(black_box(&path)));
    });
    group.bench_function("read_npz_bytes", |b| {
        b.iter(|| read_npz_bytes("lift_s0_e00.npz", black_box(&bytes)));
    });
    // The same episode written stored (np.savez), when the bench script made one.
    if let Some(stored) = std::env::var_os("UMR_BENCH_STORED").map(PathBuf::from) {
        if let Err(error) = read_npz_file(&stored) {
            eprintln!("episode_read: {error}");
            return;
        }
        group.bench_function("read_npz_file_stored", |b| {
            b.iter(|| read_npz_file(black_box(&stored)));
        });
    }
    group.finish();
}

criterion_group!(benches, bench_read);
criterion_main!(benches);
