//! Edges: dominance against brute force, and every edge against the rule of model.md
//! checked in 3D on the transformed mesh.

mod common;

use common::gripper;
use nalgebra::{Matrix3, Vector3};
use planner_core::dominance::{brute_force_edges, dominance_edges, edge_sites};
use planner_core::grasp::enumerate;
use planner_core::{ConfigRecord, Gripper, Polyhedron};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};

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

fn check_graph(poly: &Polyhedron, g: &Gripper, what: &str) -> usize {
    let en = enumerate(poly, g);
    let sites = edge_sites(&en, g);
    let dom = dominance_edges(&en, &sites, &|_| {});
    let brute = brute_force_edges(&sites, &|_| {});
    assert_eq!(dom.len(), brute.len(), "{what}: edge counts differ");
    assert!(dom == brute, "{what}: edge sets differ");
    let tol = 1e-9 * poly.size();
    for &(a, b) in &dom {
        let (ca, cb) = (&en.configs[a as usize], &en.configs[b as usize]);
        assert_ne!(a, b);
        assert_eq!(ca.base_face, cb.base_face, "{what}: edge across base faces");
        assert!(
            clearance(poly, g, ca, cb) >= -tol,
            "{what}: edge {a}->{b} has a penetrating pin"
        );
    }
    // Sampled non-edges violate the rule.
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let n = en.configs.len();
    if n > 1 {
        for _ in 0..20_000 {
            let (a, b) = (rng.gen_range(0..n), rng.gen_range(0..n));
            if a == b || dom.binary_search(&(a as u32, b as u32)).is_ok() {
                continue;
            }
            let (ca, cb) = (&en.configs[a], &en.configs[b]);
            if ca.base_face == cb.base_face {
                assert!(
                    clearance(poly, g, ca, cb) < tol,
                    "{what}: non-edge {a}->{b} satisfies the rule"
                );
            }
        }
    }
    eprintln!(
        "{what}: {} configurations, {} edges, dominance == brute force",
        n,
        dom.len()
    );
    dom.len()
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

#[test]
fn default_graph_dominance_equals_brute_force() {
    // The bundled default in full: 81,888 configurations, every ordered pair in brute force.
    assert!(check_graph(&Polyhedron::bundled(), &Gripper::bundled(), "default") > 1_000_000);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(77), ..ProptestConfig::default() })]
    #[test]
    fn random_hulls_and_grippers(seed in 0u64..1_000_000, n in 5usize..9, grid in 3u32..6, pitch in 7.0f64..14.0, step in 2.0f64..5.0, ext in 8u32..24) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        if let Some(poly) = common::random_hull(&mut rng, n, 18.0) {
            let mut g = gripper(grid, pitch, ext);
            g.height_step = step;
            check_graph(&poly, &g, &format!("hull {seed}/{n} grid {grid} pitch {pitch:.2} step {step:.2} ext {ext}"));
        }
    }
}
