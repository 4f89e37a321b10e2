//! The point-cloud layer against references of its own: Euclidean clustering against a
//! brute-force union-find over every pair, and the spacing estimate against brute force.

// Exact comparisons: the bounds are the points' own coordinates.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)]

use umr_core::cloud::bounds::bounding_box;
use umr_core::cloud::clusters::euclidean_clusters;
use umr_core::cloud::spacing::median_spacing_m;
use umr_core::rng::SplitMix64;

/// Union-find with path halving.
struct Sets(Vec<usize>);

impl Sets {
    fn root(&mut self, mut i: usize) -> usize {
        while self.0[i] != i {
            self.0[i] = self.0[self.0[i]];
            i = self.0[i];
        }
        i
    }

    fn join(&mut self, a: usize, b: usize) {
        let (a, b) = (self.root(a), self.root(b));
        self.0[a.max(b)] = a.min(b);
    }
}

/// The clusters by brute force: join every pair within `radius_m`, then list the components.
fn brute_force_clusters(points: &[[f32; 3]], radius_m: f32) -> Vec<Vec<usize>> {
    let mut sets = Sets((0..points.len()).collect());
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            let d2: f32 = (0..3).map(|a| (points[i][a] - points[j][a]).powi(2)).sum();
            if d2 <= radius_m * radius_m {
                sets.join(i, j);
            }
        }
    }
    let mut by_root = std::collections::BTreeMap::<usize, Vec<usize>>::new();
    for i in 0..points.len() {
        let r = sets.root(i);
        by_root.entry(r).or_default().push(i);
    }
    by_root.into_values().collect()
}

fn normalised(mut clusters: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
    for c in &mut clusters {
        c.sort_unstable();
    }
    clusters.sort();
    clusters
}

fn uniform(rng: &mut SplitMix64, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * rng.next_f64() as f32
}

#[test]
fn euclidean_clusters_equal_a_brute_force_union_find() {
    for seed in 0..6 {
        let mut rng = SplitMix64::new(seed);
        // Blobs of various sizes, chains that join only transitively, and scattered noise.
        let mut points = Vec::new();
        for _ in 0..6 {
            let c = [
                uniform(&mut rng, -0.5, 0.5),
                uniform(&mut rng, -0.5, 0.5),
                0.0,
            ];
            let spread = uniform(&mut rng, 0.005, 0.04);
            for _ in 0..=rng.index(60).unwrap() {
                points.push([
                    c[0] + uniform(&mut rng, -spread, spread),
                    c[1] + uniform(&mut rng, -spread, spread),
                    c[2] + uniform(&mut rng, -spread, spread),
                ]);
            }
        }
        for k in 0..20 {
            points.push([0.6 + 0.009 * k as f32, 0.6, 0.1]);
        }
        for _ in 0..40 {
            points.push([
                uniform(&mut rng, -1.0, 1.0),
                uniform(&mut rng, -1.0, 1.0),
                uniform(&mut rng, -1.0, 1.0),
            ]);
        }
        for radius in [0.0, 0.01, 0.015, 0.05] {
            let ours = euclidean_clusters(&points, radius);
            // Ordered by the lowest member, each member once.
            let firsts: Vec<usize> = ours.iter().map(|c| c[0]).collect();
            assert!(
                firsts.windows(2).all(|w| w[0] < w[1]),
                "seed {seed} r {radius}"
            );
            assert_eq!(ours.iter().map(Vec::len).sum::<usize>(), points.len());
            assert_eq!(
                normalised(ours),
                normalised(brute_force_clusters(&points, radius)),
                "seed {seed} r {radius}"
            );
        }
        // The chain of 9 mm steps is one cluster at 1 cm, twenty at 5 mm.
        let chain_start = points.len() - 60;
        let at = |r: f32| {
            euclidean_clusters(&points, r)
                .iter()
                .filter(|c| {
                    c.iter()
                        .any(|&i| (chain_start..chain_start + 20).contains(&i))
                })
                .count()
        };
        assert_eq!(at(0.0095), 1, "seed {seed}");
        assert_eq!(at(0.005), 20, "seed {seed}");
    }
    assert!(euclidean_clusters(&[], 0.01).is_empty());
}

#[test]
fn spacing_is_the_median_nearest_distance_and_bounds_hold_every_point() {
    let mut rng = SplitMix64::new(9);
    let points: Vec<[f32; 3]> = (0..500)
        .map(|_| {
            [
                uniform(&mut rng, 0.0, 1.0),
                uniform(&mut rng, 0.0, 1.0),
                uniform(&mut rng, 0.0, 0.1),
            ]
        })
        .collect();
    let mut nearest: Vec<f32> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            points
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, q)| (0..3).map(|a| (p[a] - q[a]).powi(2)).sum::<f32>().sqrt())
                .fold(f32::INFINITY, f32::min)
        })
        .collect();
    nearest.sort_by(f32::total_cmp);
    let median = nearest[nearest.len() / 2];
    let ours = median_spacing_m(&points, points.len()).unwrap();
    assert!((ours - median).abs() < 1e-6, "{ours} vs {median}");
    let (lo, hi) = bounding_box(&points);
    assert!(
        points
            .iter()
            .all(|p| (0..3).all(|a| lo[a] <= p[a] && p[a] <= hi[a]))
    );
    assert!(
        (0..3)
            .all(|a| points.iter().any(|p| p[a] == lo[a]) && points.iter().any(|p| p[a] == hi[a]))
    );
}
