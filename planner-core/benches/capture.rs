//! Capture and robustness on the default graph: the index's build, captures per request
//! for boxes of three sizes, the margin of one step and those of a whole plan, a plain plan
//! with its margins (a server's answer), and robust plans against plain ones (labels and
//! search).
//!
//! `cargo bench -p planner-core --bench capture` builds the bundled default graph into a
//! temporary file first (20–40 s); `CAPTURE_GRAPH=path/to/file.graph` uses that file
//! instead. Criterion filters work as usual (`-- captures`).

use criterion::{criterion_group, criterion_main, Criterion};
use planner_core::capture::{CaptureIndex, PoseBox, RobustPlanner};
use planner_core::graph_file::{write_graph, Graph, GraphData};
use planner_core::pipeline::{build, EdgeMethod, Quiet};
use planner_core::pose::{of_record, Pose};
use planner_core::query::{Destination, Origin, Planner, Question};
use planner_core::search::Searcher;
use planner_core::{Gripper, Polyhedron};
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use std::time::Duration;

/// The graph to measure: `CAPTURE_GRAPH`, or the default built into `dir`.
fn graph(dir: &tempfile::TempDir) -> Graph {
    let path = match std::env::var_os("CAPTURE_GRAPH") {
        Some(p) => std::path::PathBuf::from(p),
        None => {
            let built = build(
                &Polyhedron::bundled(),
                &Gripper::bundled(),
                ("bundled", "bundled"),
                EdgeMethod::Dominance,
                &Quiet,
            );
            let path = dir.path().join("default.graph");
            let data = GraphData {
                meta: &built.meta,
                configs: &built.enumeration.configs,
                edges: &built.edges,
            };
            write_graph(&path, &data).expect("write graph");
            path
        }
    };
    Graph::open(&path).expect("open graph")
}

/// Request centres: configuration poses moved by up to 2 mm and 0.1 rad, as a measured
/// pose would be.
fn centres(g: &Graph, count: usize) -> Vec<Pose> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let n = g.len();
    (0..count)
        .map(|_| {
            let p = of_record(&g.configs()[rng.gen_range(0..n)]);
            Pose {
                x: p.x + rng.gen_range(-2.0..2.0),
                y: p.y + rng.gen_range(-2.0..2.0),
                theta: p.theta + rng.gen_range(-0.1..0.1),
                ..p
            }
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let g = graph(&dir);
    let index = CaptureIndex::new(&g).expect("index");
    eprintln!(
        "graph {}: {} configurations, {} edges, {} prototypes, labels: {}",
        g.path().display(),
        g.len(),
        g.num_edges(),
        index.num_prototypes(),
        g.has_labels()
    );

    let mut group = c.benchmark_group("capture");
    group.measurement_time(Duration::from_secs(4));
    group.sample_size(20);
    group.bench_function("index-build", |b| {
        b.iter(|| CaptureIndex::new(black_box(&g)).expect("index"))
    });

    let poses = centres(&g, 4096);
    let sizes = [
        ("zero", 0.0, 0.0),
        ("small-0.5mm-2deg", 0.5, 2f64.to_radians()),
        ("larger-1mm-5deg", 1.0, 5f64.to_radians()),
        ("large-3mm-10deg", 3.0, 10f64.to_radians()),
    ];
    let mut out = Vec::new();
    for (name, d, dt) in sizes {
        let boxes: Vec<PoseBox> = poses
            .iter()
            .map(|&p| PoseBox::new(p, d, d, dt).expect("box"))
            .collect();
        let total: usize = boxes.iter().map(|b| index.captures(b).len()).sum();
        eprintln!(
            "captures/{name}: {:.1} captures a request on average",
            total as f64 / boxes.len() as f64
        );
        let mut i = 0;
        group.bench_function(format!("captures/{name}"), |b| {
            b.iter(|| {
                i = (i + 1) % boxes.len();
                index.captures_into(black_box(&boxes[i]), &mut out);
                out.len()
            })
        });
    }

    let mut rng = rand::rngs::StdRng::seed_from_u64(2);
    let n = g.len() as u32;
    let edges: Vec<(u32, u32)> = (0..4096)
        .filter_map(|_| {
            let a = rng.gen_range(0..n);
            let s = g.successors(a);
            (!s.is_empty()).then(|| (a, s[rng.gen_range(0..s.len())]))
        })
        .collect();
    let mut i = 0;
    group.bench_function("margin-of-step", |b| {
        b.iter(|| {
            i = (i + 1) % edges.len();
            let (a, c) = edges[i];
            index.margin_of_step(black_box(a), black_box(c))
        })
    });

    // Reachable pairs, as in the search benchmark.
    let mut searcher = Searcher::new(&g);
    let mut pairs = Vec::new();
    while pairs.len() < 2000 {
        let (a, b) = (rng.gen_range(0..n), rng.gen_range(0..n));
        if searcher.plan(a, b, None).is_ok() {
            pairs.push((a, b));
        }
    }
    // The margins of a whole plan, as a server computes them for every plain plan it
    // answers (the plans of the pairs above, one a call, so most reads miss the cache).
    let paths: Vec<Vec<u32>> = pairs
        .iter()
        .filter_map(|&(a, b)| searcher.plan(a, b, None).ok().map(|p| p.path))
        .collect();
    let (mut k, mut out) = (0, Vec::new());
    group.bench_function("step-margins-of-a-plan", |b| {
        b.iter(|| {
            k = (k + 1) % paths.len();
            out.clear();
            index.step_margins(black_box(&paths[k]), &mut out);
            out.len()
        })
    });

    let mut planner = RobustPlanner::new(&g);
    let ways: &[(&str, bool)] = if g.has_labels() {
        &[("labels", true), ("search", false)]
    } else {
        &[("search", false)]
    };
    for &(way, labels) in ways {
        searcher.set_use_labels(labels);
        let mut i = 0;
        group.bench_function(format!("plan-plain/{way}"), |b| {
            b.iter(|| {
                i = (i + 1) % pairs.len();
                let (a, c) = pairs[i];
                searcher.plan(a, c, None).map(|p| p.steps())
            })
        });
    }
    // The whole answer a server gives a plan request between two configurations: the
    // plan and its margins (`query::Planner`, labels when the file has them).
    let mut query = Planner::new(&g, &index);
    let mut i = 0;
    group.bench_function("plan-with-margins", |b| {
        b.iter(|| {
            i = (i + 1) % pairs.len();
            let (a, c) = pairs[i];
            let q = Question {
                from: Origin::Config(a),
                to: Destination::Config(c),
                max_steps: None,
                robust: false,
            };
            query.plan(black_box(&q)).map(|p| p.robustness)
        })
    });
    // From a small box around a reachable start's pose.
    let boxes: Vec<(PoseBox, u32)> = pairs
        .iter()
        .map(|&(a, c)| {
            let p = of_record(&g.configs()[a as usize]);
            (
                PoseBox::new(p, 0.5, 0.5, 2f64.to_radians()).expect("box"),
                c,
            )
        })
        .collect();
    for &(way, labels) in ways {
        planner.set_use_labels(labels);
        let mut i = 0;
        group.bench_function(format!("plan-robust/{way}"), |b| {
            b.iter(|| {
                i = (i + 1) % pairs.len();
                let (a, c) = pairs[i];
                planner.plan(a, c, &index).map(|p| p.steps())
            })
        });
        let mut i = 0;
        group.bench_function(format!("plan-robust-from-box/{way}"), |b| {
            b.iter(|| {
                i = (i + 1) % boxes.len();
                let (bx, c) = &boxes[i];
                planner.plan_from_box(bx, &[*c], &index).map(|p| p.steps())
            })
        });
    }
    planner.set_use_labels(true);
    let steps: usize = pairs
        .iter()
        .map(|&(a, c)| planner.plan(a, c, &index).map_or(0, |p| p.steps()))
        .sum();
    eprintln!(
        "plans: mean {:.2} steps over {} reachable pairs",
        steps as f64 / pairs.len() as f64,
        pairs.len()
    );
    group.finish();
}

criterion_group!(capture, benches);
criterion_main!(capture);
