//! The index choice: remove a random stored point + insert a new one + count the points in a
//! window, for grovemap's store (a uniform hash grid) against `rstar`'s R*-tree, on the same
//! stream.
//!
//! `cargo bench -p grovemap --bench index`. grovemap's side uses the naive recursive policy
//! with one observation per period, which at the quota does exactly "evict one uniformly random
//! stored observation, insert the new one".

#[path = "common.rs"]
mod common;

use divan::Bencher;
use divan::counter::ItemsCount;
use grovemap::{ObservationStore, Point2, Policy, Rect};
use rand::{RngExt as _, SeedableRng as _};
use rstar::RTree;

const OPS: usize = 100_000;
const HALF_WINDOW_M: f64 = 1.93;

fn main() {
    divan::main();
}

#[divan::bench(args = [10_000, 100_000], sample_count = 5, sample_size = 1)]
fn grid_store(bencher: Bencher<'_, '_>, c: usize) {
    let obs = common::mixture_stream(c + OPS, 2);
    let mut base = ObservationStore::builder()
        .quota(c)
        .policy(Policy::NaiveRecursive)
        .seed(1)
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    base.insert_batch(&obs[..c]);
    let mut rng = common::Rng::seed_from_u64(5);
    let centres: Vec<Point2> = (0..OPS)
        .map(|_| Point2::new(rng.random_range(0.0..60.0), rng.random_range(0.0..50.0)))
        .collect();
    bencher
        .counter(ItemsCount::new(OPS))
        .with_inputs(|| base.clone())
        .bench_local_values(|mut s| {
            let mut hits = 0usize;
            for (o, q) in obs[c..].iter().zip(&centres) {
                s.insert_batch(std::slice::from_ref(o));
                if let Some(r) = Rect::around(*q, HALF_WINDOW_M, HALF_WINDOW_M) {
                    s.for_each_in_rect(&r, |_| hits += 1);
                }
            }
            (s, hits)
        });
}

#[divan::bench(args = [10_000, 100_000], sample_count = 5, sample_size = 1)]
fn rstar_tree(bencher: Bencher<'_, '_>, c: usize) {
    let obs = common::mixture_stream(c + OPS, 2);
    let pts: Vec<[f64; 2]> = obs.iter().map(|o| [o.position.x, o.position.y]).collect();
    let mut rng = common::Rng::seed_from_u64(5);
    let centres: Vec<[f64; 2]> = (0..OPS)
        .map(|_| [rng.random_range(0.0..60.0), rng.random_range(0.0..50.0)])
        .collect();
    bencher
        .counter(ItemsCount::new(OPS))
        .with_inputs(|| (RTree::bulk_load(pts[..c].to_vec()), pts[..c].to_vec()))
        .bench_local_values(|(mut tree, mut live)| {
            let mut rng = common::Rng::seed_from_u64(9);
            let mut hits = 0usize;
            for (p, q) in pts[c..].iter().zip(&centres) {
                let k = rng.random_range(0..live.len());
                let old = live.swap_remove(k);
                tree.remove(&old);
                tree.insert(*p);
                live.push(*p);
                let env = rstar::AABB::from_corners(
                    [q[0] - HALF_WINDOW_M, q[1] - HALF_WINDOW_M],
                    [q[0] + HALF_WINDOW_M, q[1] + HALF_WINDOW_M],
                );
                hits += tree.locate_in_envelope(env).count();
            }
            (tree, hits)
        });
}
