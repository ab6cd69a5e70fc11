//! Edges: dominance against brute force, and every edge against the rule of model.md
//! checked in 3D on the transformed mesh.

use crate::common::{self, gripper};
use nalgebra::{Matrix3, Vector3};
use planner_core::dominance::{brute_force_edges, dominance_edges, edge_sites, is_edge, EdgeSite};
use planner_core::grasp::{enumerate, Enumeration};
use planner_core::{ConfigRecord, Gripper, Polyhedron};
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Smallest signed clearance of b's pins (at b's extensions, jaw δ'(b)) beyond the grown
/// planes of b's faces, with the object at pose a.
fn clearance(poly: &Polyhedron, g: &Gripper, a: &ConfigRecord, b: &ConfigRecord) -> f64 {
    let r = Matrix3::from_fn(|i, j| a.rotation[i][j]);
    let t = Vector3::from(a.translation);
    let jaw = b.jaw_usable(g.jaw_max);
    (0..3)
        .map(|i| {
            let [q, rr, k] = b.pins[i];
            let (x, y) = g.pin_xy(q as i64, rr as i64);
            let centre = Vector3::new(x, y, jaw - k as f64 * g.height_step);
            let p = r.transpose() * (centre - t);
            let f = &poly.faces()[b.faces[i] as usize];
            f.normal.dot(&p) - f.offset - g.pin_radius
        })
        .fold(f64::INFINITY, f64::min)
}

/// Every edge of `edges` obeys the rule in 3D (no pin of b inside the object at a's pose,
/// same base face), and sampled pairs of one base face that are no edge break it.
/// Returns how many non-edges were checked.
fn check_rule(
    poly: &Polyhedron,
    g: &Gripper,
    en: &Enumeration,
    edges: &[(u32, u32)],
    what: &str,
) -> usize {
    let tol = 1e-9 * poly.size();
    for &(a, b) in edges {
        let (ca, cb) = (&en.configs[a as usize], &en.configs[b as usize]);
        assert_ne!(a, b);
        assert_eq!(ca.base_face, cb.base_face, "{what}: edge across base faces");
        assert!(
            clearance(poly, g, ca, cb) >= -tol,
            "{what}: edge {a}->{b} has a penetrating pin"
        );
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let n = en.configs.len();
    let mut non_edges = 0;
    if n > 1 {
        for _ in 0..20_000 {
            let (a, b) = (rng.gen_range(0..n), rng.gen_range(0..n));
            if a == b || edges.binary_search(&(a as u32, b as u32)).is_ok() {
                continue;
            }
            let (ca, cb) = (&en.configs[a], &en.configs[b]);
            if ca.base_face == cb.base_face {
                assert!(
                    clearance(poly, g, ca, cb) < tol,
                    "{what}: non-edge {a}->{b} satisfies the rule"
                );
                non_edges += 1;
            }
        }
    }
    non_edges
}

/// Dominance equals `brute` (every edge by brute force) exactly, and both obey the rule.
/// Returns the number of edges compared.
fn check_edges(
    poly: &Polyhedron,
    g: &Gripper,
    en: &Enumeration,
    sites: &[EdgeSite],
    brute: &[(u32, u32)],
    what: &str,
) -> usize {
    let dom = dominance_edges(en, sites, &|_| {});
    assert_eq!(dom.len(), brute.len(), "{what}: edge counts differ");
    assert!(dom == brute, "{what}: edge sets differ");
    let non_edges = check_rule(poly, g, en, &dom, what);
    eprintln!(
        "{what}: {} configurations, {} edges, dominance == brute force; {non_edges} sampled \
         non-edges break the rule",
        en.configs.len(),
        dom.len()
    );
    dom.len()
}

/// [`check_edges`] from scratch: enumeration, edge sites and the brute force.
fn check_graph(poly: &Polyhedron, g: &Gripper, what: &str) -> usize {
    let en = enumerate(poly, g);
    let sites = edge_sites(&en, g);
    let brute = brute_force_edges(&sites, &|_| {});
    check_edges(poly, g, &en, &sites, &brute, what)
}

#[test]
fn shipped_objects_dominance_equals_brute_force() {
    assert!(
        check_graph(
            &Polyhedron::bundled(),
            &gripper(4, 10.0, 20),
            "tetrahedron 4x4"
        ) > 0
    );
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let cube = Polyhedron::load(&data.join("cube.obj")).expect("cube");
    assert_eq!(check_graph(&cube, &gripper(4, 10.0, 20), "cube"), 0);
}

/// The sampled rows of the default graph: every `STRIDE`-th source.
const STRIDE: usize = 32;

/// Dominance against brute force on the default graph, row by row: every [`STRIDE`]-th
/// source configuration, and the first and last configuration of every base face, against
/// all 81,888 targets (2,566 rows, about a second on two cores); the rows must be equal
/// and most of them non-empty. Every dominance edge is checked against the rule in 3D
/// besides. The full comparison is [`default_graph_dominance_equals_brute_force_full`].
#[test]
fn default_graph_dominance_equals_brute_force_on_sampled_rows() {
    let poly = Polyhedron::bundled();
    let g = Gripper::bundled();
    let f = common::default_graph();
    let (en, dom) = (&f.built.enumeration, &f.built.edges);
    let n = en.configs.len();
    let mut rows: Vec<usize> = (0..n).step_by(STRIDE).collect();
    let mut faces = std::collections::BTreeMap::<u32, (usize, usize)>::new();
    for (i, c) in en.configs.iter().enumerate() {
        let e = faces.entry(c.base_face).or_insert((i, i));
        e.0 = e.0.min(i);
        e.1 = e.1.max(i);
    }
    assert_eq!(faces.len(), 4, "the tetrahedron rests on each of its faces");
    rows.extend(faces.values().flat_map(|&(first, last)| [first, last]));
    rows.sort_unstable();
    rows.dedup();
    let start = Instant::now();
    let per_row: Vec<(usize, usize)> = rows
        .par_iter()
        .map(|&a| {
            let lo = dom.partition_point(|&(s, _)| (s as usize) < a);
            let hi = dom.partition_point(|&(s, _)| (s as usize) <= a);
            let by_dominance: Vec<u32> = dom[lo..hi].iter().map(|&(_, b)| b).collect();
            let by_brute: Vec<u32> = (0..n)
                .filter(|&b| is_edge(&f.sites, a, b))
                .map(|b| b as u32)
                .collect();
            assert!(
                by_dominance == by_brute,
                "default: row {a} differs: dominance {} targets, brute force {}",
                by_dominance.len(),
                by_brute.len()
            );
            (by_brute.len(), !by_brute.is_empty() as usize)
        })
        .collect();
    let compared: usize = per_row.iter().map(|r| r.0).sum();
    let non_empty: usize = per_row.iter().map(|r| r.1).sum();
    let secs = start.elapsed().as_secs_f64();
    // The graph has about 15.6 edges a configuration.
    assert!(
        non_empty * 2 > rows.len() && compared > 10 * rows.len(),
        "trivial sample: {compared} edges in {non_empty} of {} rows",
        rows.len()
    );
    let non_edges = check_rule(&poly, &g, en, dom, "default");
    assert!(non_edges > 1000, "only {non_edges} non-edges checked");
    eprintln!(
        "default: {} of {n} rows ({compared} edges, {non_empty} rows with edges) equal brute \
         force in {secs:.2} s; all {} edges obey the rule, {non_edges} sampled non-edges break it",
        rows.len(),
        dom.len()
    );
}

/// Every ordered pair of the default graph (81,888², 6.7·10⁹ pairs) in brute force: about
/// 30 s on two idle cores (90 s measured while other builds ran). Run it with `cargo test --profile ci --workspace --test it --
/// --ignored default_graph_dominance_equals_brute_force_full`.
#[test]
#[ignore = "every ordered pair of the default graph: 30-90 s on two cores"]
fn default_graph_dominance_equals_brute_force_full() {
    let f = common::default_graph();
    let brute = brute_force_edges(&f.sites, &|_| {});
    let m = check_edges(
        &Polyhedron::bundled(),
        &Gripper::bundled(),
        &f.built.enumeration,
        &f.sites,
        &brute,
        "default",
    );
    assert!(m > 1_000_000);
}

/// Random hulls on random grippers: dominance equals brute force on 12 cases that have
/// edges. A case without edges (a degenerate point set, an object nothing can hold, a
/// gripper too small for two configurations to cage each other) is checked to have no
/// dominance edges either and replaced by another; at most 24 replacements.
#[test]
fn random_hulls_and_grippers() {
    let cases = 12;
    let mut runner = TestRunner::new(Config {
        cases,
        max_global_rejects: 24,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(77),
        ..Config::default()
    });
    let with_edges = AtomicUsize::new(0);
    let replaced = AtomicUsize::new(0);
    let strategy = (
        0u64..1_000_000,
        5usize..9,
        3u32..6,
        7.0f64..14.0,
        2.0f64..5.0,
        8u32..24,
    );
    let result = runner.run(&strategy, |(seed, n, grid, pitch, step, ext)| {
        let what = format!("hull {seed}/{n} grid {grid} pitch {pitch:.2} step {step:.2} ext {ext}");
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let Some(poly) = common::random_hull(&mut rng, n, 18.0) else {
            replaced.fetch_add(1, Ordering::Relaxed);
            return Err(TestCaseError::reject("points not in general position"));
        };
        let mut g = gripper(grid, pitch, ext);
        g.height_step = step;
        let en = enumerate(&poly, &g);
        let sites = edge_sites(&en, &g);
        let brute = brute_force_edges(&sites, &|_| {});
        if brute.is_empty() {
            let dom = dominance_edges(&en, &sites, &|_| {});
            if !dom.is_empty() {
                return Err(TestCaseError::fail(format!(
                    "{what}: dominance finds {} edges, brute force none",
                    dom.len()
                )));
            }
            eprintln!(
                "{what}: {} configurations, no edges: replaced",
                en.configs.len()
            );
            replaced.fetch_add(1, Ordering::Relaxed);
            return Err(TestCaseError::reject("no edges to compare"));
        }
        let m = check_edges(&poly, &g, &en, &sites, &brute, &what);
        if m == 0 {
            return Err(TestCaseError::fail(format!("{what}: compared no edges")));
        }
        with_edges.fetch_add(1, Ordering::Relaxed);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (with_edges, replaced) = (with_edges.into_inner(), replaced.into_inner());
    eprintln!("{with_edges} random cases compared edges; {replaced} without edges replaced");
    assert_eq!(with_edges, cases as usize, "every case compares edges");
}
