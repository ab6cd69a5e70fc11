//! Benchmarks of the offline pipeline: enumeration plus δ*, and the edges by dominance
//! against brute force, on the bundled default and on larger grids.
//!
//! `cargo bench -p planner-core --bench planner` (add a filter such as `edges/8x8`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use planner_core::dominance::{dominance_edges, edge_sites, is_edge, EdgeSite};
use planner_core::grasp::enumerate;
use planner_core::{Gripper, Polyhedron};
use rayon::prelude::*;
use std::time::Duration;

fn gripper(n: u32) -> Gripper {
    let mut g = Gripper::bundled();
    g.grid = [n, n];
    g
}

fn enumeration(c: &mut Criterion) {
    let poly = Polyhedron::bundled();
    let mut group = c.benchmark_group("enumerate+ics");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
    for n in [5, 8, 12] {
        let g = gripper(n);
        group.bench_with_input(
            BenchmarkId::from_parameter(format!("{n}x{n}")),
            &g,
            |b, g| b.iter(|| enumerate(&poly, g)),
        );
    }
    group.finish();
}

fn edges(c: &mut Criterion) {
    let poly = Polyhedron::bundled();
    let mut group = c.benchmark_group("edges");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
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
        // Brute force is quadratic: time one source row in `stride` against every target
        // and multiply by `stride` for the whole graph (the rows are spread evenly).
        let stride = brute_stride(n);
        group.bench_with_input(
            BenchmarkId::new(format!("brute-1-in-{stride}"), &id),
            &(),
            |b, _| b.iter(|| brute_rows(&sites, stride)),
        );
        eprintln!(
            "edges/{id}: {} configurations, {} edges; multiply brute-1-in-{stride} by {stride}",
            sites.len(),
            dominance_edges(&en, &sites, &|_| {}).len()
        );
    }
    group.finish();
}

fn brute_stride(n: u32) -> usize {
    match n {
        0..=5 => 16,
        6..=8 => 128,
        _ => 1024,
    }
}

/// The brute-force builder's work for every `stride`-th source configuration.
fn brute_rows(sites: &[EdgeSite], stride: usize) -> usize {
    (0..sites.len())
        .into_par_iter()
        .step_by(stride)
        .map(|a| (0..sites.len()).filter(|&b| is_edge(sites, a, b)).count())
        .sum()
}

criterion_group!(benches, enumeration, edges);
criterion_main!(benches);
