//! Benchmarks of the offline pipeline: enumeration plus δ*, and the edges by dominance
//! against brute force, on the bundled default and on larger grids.
//!
//! `cargo bench -p planner-core --bench planner` (add a filter such as `edges/8x8`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use planner_core::dominance::{brute_force_edges, dominance_edges, edge_sites};
use planner_core::grasp::enumerate;
use planner_core::{Gripper, Polyhedron};
use std::time::Duration;

fn gripper(n: u32) -> Gripper {
    let mut g = Gripper::bundled();
    g.grid = [n, n];
    g
}

fn enumeration(c: &mut Criterion) {
    let poly = Polyhedron::bundled();
    let mut group = c.benchmark_group("enumerate+ics");
    group.sample_size(10).measurement_time(Duration::from_secs(5));
    for n in [5, 8, 12] {
        let g = gripper(n);
        group.bench_with_input(BenchmarkId::from_parameter(format!("{n}x{n}")), &g, |b, g| {
            b.iter(|| enumerate(&poly, g))
        });
    }
    group.finish();
}

fn edges(c: &mut Criterion) {
    let poly = Polyhedron::bundled();
    let mut group = c.benchmark_group("edges");
    group.sample_size(10).measurement_time(Duration::from_secs(5));
    let sizes: Vec<u32> = std::env::var("BENCH_GRIDS")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![5, 8, 12]);
    for n in sizes {
        let g = gripper(n);
        let en = enumerate(&poly, &g);
        let sites = edge_sites(&en, &g);
        let id = format!("{n}x{n}");
        group.bench_with_input(BenchmarkId::new("dominance", &id), &(), |b, _| {
            b.iter(|| dominance_edges(&en, &sites, &|_| {}))
        });
        group.bench_with_input(BenchmarkId::new("brute", &id), &(), |b, _| {
            b.iter(|| brute_force_edges(&sites, &|_| {}))
        });
    }
    group.finish();
}

criterion_group!(benches, enumeration, edges);
criterion_main!(benches);
