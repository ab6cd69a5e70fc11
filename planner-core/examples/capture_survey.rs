//! The capture and robustness figures of the README, measured on a graph file:
//!
//! 1. How large a box the gripper captures across the plate: on a grid of observed poses
//!    (every base face, x and y every `pitch / 4` over the plate, θ every 15°), the
//!    largest square box (±d mm in x and y, θ exact) and the largest turn (±dθ, position
//!    exact) that some configuration captures, by bisection on the capture index (a box
//!    inside a captured one is captured: the set of captures only shrinks as a box
//!    grows).
//! 2. Plain against robust plans: for random reachable pairs of configurations, the
//!    robustness (least step margin) of the plan the planner returns and of the robust
//!    plan (same length, largest least margin).
//! 3. What a request costs in process: captures of boxes of three sizes, plain and robust
//!    plans of the pairs above (medians and 99th percentiles over the calls).
//!
//! `cargo run --release -p planner-core --example capture_survey -- GRAPH [PAIRS]`
//! (GRAPH from `planner build`; PAIRS defaults to 200).

use std::time::Instant;

use planner_core::capture::{CaptureIndex, PoseBox};
use planner_core::graph_file::Graph;
use planner_core::pose::Pose;
use planner_core::query::{Destination, Origin, Planner, Question};
use rand::{Rng, SeedableRng};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: capture_survey GRAPH [PAIRS]")?;
    let pairs: usize = args.next().map_or(Ok(200), |s| s.parse())?;
    let graph = Graph::open(std::path::Path::new(&path))?;
    let index = CaptureIndex::new(&graph)?;
    let mut planner = Planner::new(&graph, &index);
    let meta = graph.meta();
    let g = &meta.gripper;
    let faces = meta.object.faces.len() as u32;
    println!(
        "graph {path}: {} configurations, {} edges, labels {}",
        graph.num_configs(),
        graph.num_edges(),
        graph.has_labels()
    );

    // 1. Largest captured boxes over a grid of observed poses.
    let step = g.pitch / 4.0;
    let (nx, ny) = (
        ((g.grid[0] - 1) as f64 * g.pitch / step).round() as usize,
        ((g.grid[1] - 1) as f64 * g.pitch / step).round() as usize,
    );
    let mut squares = Vec::new();
    let mut turns = Vec::new();
    let mut poses = 0usize;
    for face in 0..faces {
        for i in 0..=nx {
            for j in 0..=ny {
                for k in 0..24 {
                    let pose = Pose {
                        base_face: face,
                        x: i as f64 * step,
                        y: j as f64 * step,
                        theta: (k as f64 * 15.0).to_radians(),
                    };
                    poses += 1;
                    let captured = |d: f64, dt: f64| {
                        PoseBox::new(pose, d, d, dt)
                            .map(|b| !index.captures(&b).is_empty())
                            .unwrap_or(false)
                    };
                    if !captured(0.0, 0.0) {
                        continue;
                    }
                    squares.push(largest(|d| captured(d, 0.0), 20.0));
                    turns.push(largest(|t| captured(0.0, t), 1.0).to_degrees());
                }
            }
        }
    }
    let captured = squares.len();
    println!(
        "{poses} observed poses on a {step} mm grid over the plate (x 0..{}, y 0..{}), \
         θ every 15°, {faces} base faces: {captured} ({:.1}%) captured when exact",
        nx as f64 * step,
        ny as f64 * step,
        100.0 * captured as f64 / poses as f64
    );
    for (what, unit, v) in [
        ("square box ±d", "mm", &mut squares),
        ("turn ±dθ", "°", &mut turns),
    ] {
        v.sort_by(f64::total_cmp);
        println!(
            "  largest {what} captured, over the captured poses: median {:.3} {unit}, \
             90th percentile {:.3} {unit}, max {:.3} {unit}",
            pct(v, 50.0),
            pct(v, 90.0),
            pct(v, 100.0)
        );
    }

    // 2. Plain against robust plans over random reachable pairs.
    let n = graph.num_configs() as u32;
    let mut rng = rand::rngs::StdRng::seed_from_u64(14);
    let (mut plain, mut robust) = (Vec::new(), Vec::new());
    let (mut t_plain, mut t_robust) = (Vec::new(), Vec::new());
    let mut better = 0;
    let mut gains = Vec::new();
    while plain.len() < pairs {
        let (a, b) = (rng.gen_range(0..n), rng.gen_range(0..n));
        if a == b {
            continue;
        }
        let q = Question {
            from: Origin::Config(a),
            to: Destination::Config(b),
            max_steps: None,
            robust: false,
        };
        let t = Instant::now();
        let Ok(p) = planner.plan(&q) else {
            continue;
        };
        t_plain.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        let r = planner.plan(&Question { robust: true, ..q })?;
        t_robust.push(t.elapsed().as_secs_f64() * 1e6);
        assert_eq!(p.steps(), r.steps(), "robust plans are shortest plans");
        assert!(r.robustness >= p.robustness);
        if r.robustness > p.robustness {
            better += 1;
            gains.push((r.robustness - p.robustness) * 1e3);
        }
        plain.push(p.robustness * 1e3);
        robust.push(r.robustness * 1e3);
    }
    plain.sort_by(f64::total_cmp);
    robust.sort_by(f64::total_cmp);
    gains.sort_by(f64::total_cmp);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!(
        "{pairs} random reachable pairs: robustness (least step margin, µm) of the plain \
         plan min {:.1}, p10 {:.1}, p25 {:.1}, median {:.1}, mean {:.1}; of the robust plan \
         min {:.1}, p10 {:.1}, p25 {:.1}, median {:.1}, mean {:.1}; the robust plan keeps \
         more in {better} pairs, by a median {:.1} µm where it does",
        pct(&plain, 0.0),
        pct(&plain, 10.0),
        pct(&plain, 25.0),
        pct(&plain, 50.0),
        mean(&plain),
        pct(&robust, 0.0),
        pct(&robust, 10.0),
        pct(&robust, 25.0),
        pct(&robust, 50.0),
        mean(&robust),
        pct(&gains, 50.0)
    );

    // 3. Costs per request.
    for v in [&mut t_plain, &mut t_robust] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "  per request in process: plain plan p50 {:.1} µs, p99 {:.1} µs; robust plan p50 \
         {:.1} µs, p99 {:.1} µs",
        pct(&t_plain, 50.0),
        pct(&t_plain, 99.0),
        pct(&t_robust, 50.0),
        pct(&t_robust, 99.0)
    );
    for (d, dt) in [(0.0, 0.0), (0.2, 0.005), (0.5, 0.035)] {
        let mut times = Vec::new();
        let mut found = 0usize;
        for _ in 0..5000 {
            let c = graph.config(rng.gen_range(0..n)).ok_or("config")?;
            let pose = Pose {
                base_face: c.base_face,
                x: c.x + rng.gen_range(-0.3..0.3),
                y: c.y + rng.gen_range(-0.3..0.3),
                theta: c.theta + rng.gen_range(-0.01..0.01),
            };
            let b = PoseBox::new(pose, d, d, dt)?;
            let t = Instant::now();
            let caps = planner.captures(&b)?;
            times.push(t.elapsed().as_secs_f64() * 1e6);
            found += caps.len();
        }
        times.sort_by(f64::total_cmp);
        println!(
            "  captures of a ±{d} mm, ±{:.1}° box near a configuration: p50 {:.1} µs, p99 \
             {:.1} µs, {:.1} captures on average",
            dt.to_degrees(),
            pct(&times, 50.0),
            pct(&times, 99.0),
            found as f64 / 5000.0
        );
    }
    Ok(())
}

/// The largest `s` in [0, hi] with `ok(s)`, to 1e-4 of `hi`, given `ok(0)` and that `ok`
/// only turns false as `s` grows.
fn largest(ok: impl Fn(f64) -> bool, hi: f64) -> f64 {
    if ok(hi) {
        return hi;
    }
    let (mut lo, mut hi) = (0.0, hi);
    while hi - lo > 1e-4 * hi.max(1e-3) {
        let mid = 0.5 * (lo + hi);
        if ok(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The `p`-th percentile of sorted `v` (nearest rank).
fn pct(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let i = ((p / 100.0) * (v.len() - 1) as f64).round() as usize;
    v[i.min(v.len() - 1)]
}
