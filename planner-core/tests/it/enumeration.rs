//! The fast enumeration against a brute-force one, every configuration against a direct 3D
//! check, and the closed-form δ* against a numeric scan of the enclosure condition.

use crate::common::{self, *};
use nalgebra::{Matrix2, Matrix3, Point3, Vector2, Vector3};
use planner_core::grasp::{enumerate, Enumeration};
use planner_core::{ConfigRecord, Gripper, Polyhedron};
use proptest::test_runner::{Config, RngAlgorithm, RngSeed, TestCaseError, TestRunner};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

fn data(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn tetrahedron() -> Polyhedron {
    Polyhedron::bundled()
}

/// A triangular prism: equilateral triangle of side `s` in the plane z = 0, swept by
/// `(skew, skew / 2, l)`.
///
/// No prism, right or oblique, can be held: resting on a side, the candidate triples hold
/// the other two sides, whose normals (like the base's) are orthogonal to the sweep, so
/// force balance along the sweep leaves the end face's weight at zero; resting on an end,
/// the sides' normals lie in one plane and cannot positively span. Zero is the answer the
/// brute force must confirm.
fn prism(s: f64, l: f64, skew: f64) -> Polyhedron {
    let h = s * 3f64.sqrt() / 2.0;
    let tri = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(s, 0.0, 0.0),
        Point3::new(s / 2.0, h, 0.0),
    ];
    let d = Vector3::new(skew, skew / 2.0, l);
    let v = vec![tri[0], tri[1], tri[2], tri[0] + d, tri[1] + d, tri[2] + d];
    let polys = vec![
        vec![0, 2, 1],
        vec![3, 4, 5],
        vec![0, 1, 4, 3],
        vec![1, 2, 5, 4],
        vec![2, 0, 3, 5],
    ];
    Polyhedron::from_polygons(v, polys, "prism").expect("prism is a valid polyhedron")
}

/// A truncated triangular pyramid with quadrilateral sides (coplanar merging matters).
fn triangular_frustum() -> Polyhedron {
    let h = 3f64.sqrt() / 2.0;
    let tri = |s: f64, z: f64| {
        let c = Vector3::new(s / 2.0, s * h / 3.0, 0.0);
        [
            Point3::new(0.0, 0.0, z) - c,
            Point3::new(s, 0.0, z) - c,
            Point3::new(s / 2.0, s * h, z) - c,
        ]
    };
    let (b, t) = (tri(36.0, 0.0), tri(14.0, 16.0));
    let v = vec![b[0], b[1], b[2], t[0], t[1], t[2]];
    let polys = vec![
        vec![0, 2, 1],
        vec![3, 4, 5],
        vec![0, 1, 4, 3],
        vec![1, 2, 5, 4],
        vec![2, 0, 3, 5],
    ];
    Polyhedron::from_polygons(v, polys, "triangular frustum").expect("valid frustum")
}

fn random_hull(seed: u64, n: usize, radius: f64) -> Option<Polyhedron> {
    common::random_hull(&mut rand::rngs::StdRng::seed_from_u64(seed), n, radius)
}

fn key_of(c: &ConfigRecord) -> Key {
    (
        c.base_face,
        std::array::from_fn(|i| [c.faces[i], c.pins[i][0], c.pins[i][1], c.pins[i][2]]),
    )
}

/// Fast and brute-force enumerations agree exactly, poses included.
fn assert_same_as_brute(poly: &Polyhedron, g: &Gripper, what: &str) -> usize {
    assert_same(poly, &enumerate(poly, g), &brute_enumerate(poly, g), what)
}

/// `fast` and `brute` (the enumerations of `poly`) agree exactly, poses included; the
/// number of configurations.
fn assert_same(
    poly: &Polyhedron,
    fast: &Enumeration,
    brute: &BTreeMap<Key, Found>,
    what: &str,
) -> usize {
    let mut fast_keys: Vec<Key> = fast.configs.iter().map(key_of).collect();
    fast_keys.sort_unstable();
    let before = fast_keys.len();
    fast_keys.dedup();
    assert_eq!(
        before,
        fast_keys.len(),
        "{what}: a configuration appears twice"
    );
    let brute_keys: Vec<Key> = brute.keys().cloned().collect();
    let only_fast: Vec<_> = fast_keys
        .iter()
        .filter(|k| !brute.contains_key(k))
        .take(5)
        .collect();
    let only_brute: Vec<_> = brute_keys
        .iter()
        .filter(|k| fast_keys.binary_search(k).is_err())
        .take(5)
        .collect();
    assert!(
        only_fast.is_empty() && only_brute.is_empty(),
        "{what}: {} fast vs {} brute; only fast {only_fast:?}; only brute {only_brute:?}",
        fast_keys.len(),
        brute_keys.len()
    );
    let tol = 1e-7 * poly.size();
    for c in &fast.configs {
        let b = &brute[&key_of(c)];
        assert!(
            (c.jaw - b.jaw).abs() < tol,
            "{what}: jaw {} vs {}",
            c.jaw,
            b.jaw
        );
        assert!(
            (c.x - b.x).abs() < tol && (c.y - b.y).abs() < tol,
            "{what}: position"
        );
        assert!(
            planner_core::pose::wrap_angle(c.theta - b.theta).abs() < 1e-7,
            "{what}: theta"
        );
    }
    eprintln!(
        "{what}: {} configurations, fast and brute force agree",
        fast_keys.len()
    );
    fast_keys.len()
}

#[test]
fn tetrahedron_matches_brute_force() {
    let n = assert_same_as_brute(&tetrahedron(), &gripper(3, 10.0, 12), "tetrahedron 3x3");
    assert!(
        n > 0,
        "the tetrahedron must have configurations on a 3x3 grid"
    );
    let n4 = assert_same_as_brute(&tetrahedron(), &gripper(4, 9.0, 8), "tetrahedron 4x4");
    assert!(n4 > 0);
}

#[test]
fn cube_has_no_configuration() {
    let cube = Polyhedron::load(&data("cube.obj")).expect("cube loads");
    assert_eq!(enumerate(&cube, &Gripper::bundled()).configs.len(), 0);
    assert_eq!(assert_same_as_brute(&cube, &gripper(3, 10.0, 8), "cube"), 0);
}

#[test]
fn prism_and_frustum_match_brute_force() {
    // Right prism and frustum: no three up-facing faces positively span, so none.
    assert_eq!(
        assert_same_as_brute(
            &prism(30.0, 25.0, 0.0),
            &gripper(3, 10.0, 10),
            "right prism"
        ),
        0
    );
    let frustum = Polyhedron::load(&data("frustum.obj")).expect("frustum loads");
    assert_eq!(
        assert_same_as_brute(&frustum, &gripper(3, 12.0, 8), "frustum"),
        0
    );
    assert_eq!(
        assert_same_as_brute(
            &prism(30.0, 25.0, 12.0),
            &gripper(3, 10.0, 10),
            "oblique prism"
        ),
        0
    );
    let n = assert_same_as_brute(
        &triangular_frustum(),
        &gripper(3, 10.0, 10),
        "triangular frustum",
    );
    assert!(n > 0, "the triangular frustum has configurations");
}

/// Random hulls on a 3x3 gripper: fast and brute force agree on 6 cases that have
/// configurations. A case without any (a degenerate point set, or a hull nothing can hold
/// on this gripper) is checked to have none in the fast enumeration either and replaced by
/// another; at most 12 replacements.
#[test]
fn random_hulls_match_brute_force() {
    let cases = 6;
    let mut runner = TestRunner::new(Config {
        cases,
        max_global_rejects: 12,
        failure_persistence: None,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(20261214),
        ..Config::default()
    });
    let (held, replaced) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let result = runner.run(&(0u64..1_000_000, 5usize..8), |(seed, n)| {
        let what = format!("hull seed {seed} n {n}");
        let Some(poly) = random_hull(seed, n, 18.0) else {
            replaced.fetch_add(1, Ordering::Relaxed);
            return Err(TestCaseError::reject("points not in general position"));
        };
        let g = gripper(3, 10.0, 8);
        let (fast, brute) = (enumerate(&poly, &g), brute_enumerate(&poly, &g));
        if brute.is_empty() {
            if !fast.configs.is_empty() {
                return Err(TestCaseError::fail(format!(
                    "{what}: {} configurations, brute force none",
                    fast.configs.len()
                )));
            }
            eprintln!("{what}: no configurations: replaced");
            replaced.fetch_add(1, Ordering::Relaxed);
            return Err(TestCaseError::reject("no configurations to compare"));
        }
        if assert_same(&poly, &fast, &brute, &what) == 0 {
            return Err(TestCaseError::fail(format!("{what}: compared nothing")));
        }
        held.fetch_add(1, Ordering::Relaxed);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (held, replaced) = (held.into_inner(), replaced.into_inner());
    eprintln!("{held} random hulls compared; {replaced} without configurations replaced");
    assert_eq!(held, cases as usize, "every case compares configurations");
}

/// Signed distance of every pin tip centre of `c` beyond its face's grown plane, with the
/// object placed by (r, t): 0 in contact, < 0 penetrating.
fn pin_clearances(
    poly: &Polyhedron,
    g: &Gripper,
    c: &ConfigRecord,
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    jaw: f64,
) -> [f64; 3] {
    std::array::from_fn(|i| {
        let [q, rr, k] = c.pins[i];
        let (x, y) = g.pin_xy(q as i64, rr as i64);
        let centre = Vector3::new(x, y, jaw - k as f64 * g.height_step);
        let p = r.transpose() * (centre - t);
        let f = &poly.faces()[c.faces[i] as usize];
        f.normal.dot(&p) - f.offset - g.pin_radius
    })
}

fn record_pose(c: &ConfigRecord) -> (Matrix3<f64>, Vector3<f64>) {
    (
        Matrix3::from_fn(|i, j| c.rotation[i][j]),
        Vector3::from(c.translation),
    )
}

/// Every configuration passes a direct 3D check, including isolation under perturbation.
fn assert_direct_checks(poly: &Polyhedron, g: &Gripper, what: &str) -> usize {
    let en = enumerate(poly, g);
    let tau = poly.tolerance();
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    for c in &en.configs {
        let (r, t) = record_pose(c);
        // The pose puts the base face on the plate, everything above it.
        let base = c.base_face as usize;
        for p in poly.face_points(base) {
            assert!(
                (r * p.coords + t).z.abs() < 1e-9 * poly.size(),
                "{what}: base face off the plate"
            );
        }
        let top = poly
            .vertices()
            .iter()
            .map(|p| (r * p.coords + t).z)
            .fold(f64::MIN, f64::max);
        assert!(top < c.jaw - g.pin_radius, "{what}: clearance");
        assert!(poly
            .vertices()
            .iter()
            .all(|p| (r * p.coords + t).z > -1e-9 * poly.size()));
        // Contact at the right distance, feet inside their faces.
        for (i, d) in pin_clearances(poly, g, c, &r, &t, c.jaw).iter().enumerate() {
            assert!(
                d.abs() < 1e-9 * poly.size(),
                "{what}: pin {i} off its plane by {d}"
            );
        }
        let cells = c.pins.map(|p| [p[0] as i64, p[1] as i64]);
        let k = c.pins.map(|p| p[2] as i64);
        let faces = c.faces.map(|f| f as usize);
        let found = check_candidate(poly, g, base, &faces, &cells, &k, c.theta)
            .unwrap_or_else(|| panic!("{what}: config fails the direct check: {c:?}"));
        assert!((found.jaw - c.jaw).abs() < 1e-9 * poly.size());
        // Isolation: any small motion in (x, y, θ) at the same jaw makes a pin penetrate.
        let eps = 1e-5 * poly.size();
        for _ in 0..16 {
            let dir = Vector3::new(
                rng.gen::<f64>() - 0.5,
                rng.gen::<f64>() - 0.5,
                rng.gen::<f64>() - 0.5,
            )
            .normalize();
            let theta = c.theta + dir.z * eps / poly.size();
            let rz =
                *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), theta - c.theta).matrix();
            // Rotate about the base centroid, then translate.
            let centre = Vector3::new(c.x, c.y, 0.0);
            let r2 = rz * r;
            let t2 = rz * (t - centre) + centre + Vector3::new(dir.x, dir.y, 0.0) * eps;
            let worst = pin_clearances(poly, g, c, &r2, &t2, c.jaw)
                .iter()
                .cloned()
                .fold(f64::MAX, f64::min);
            assert!(
                worst < -tau * 1e-3,
                "{what}: perturbation {dir:?} stays free ({worst})"
            );
        }
        assert!(c.jaw_critical >= c.jaw, "{what}: δ* below δ0");
        for p in &c.pins {
            let z = c.jaw - p[2] as f64 * g.height_step;
            assert!(
                z >= g.pin_radius - tau,
                "{what}: a tip centre at z = {z}, into the bottom plate: {c:?}"
            );
        }
    }
    en.configs.len()
}

/// A configuration of the default that every other condition admits, but whose pin tips
/// reach 0.17 mm into the bottom plate (tip centres at z = 0.83 with ρ = 1): the rule
/// drops it, and the enumeration counts it among the ones it drops.
#[test]
fn bottom_plate_rule_drops_a_configuration_the_old_rule_kept() {
    let poly = tetrahedron();
    let g = Gripper::bundled();
    let (base, faces) = (0usize, [1usize, 2, 3]);
    let cells = [[3i64, 1], [0, 0], [1, 0]];
    let k = [8i64, 8, 7];
    let theta = immobilizing_theta(&poly, &g, base, &faces, &cells).expect("an equilibrium");
    let old = check_candidate_rules(&poly, &g, base, &faces, &cells, &k, theta, Plate::Ignored)
        .expect("the old rule keeps it");
    let lowest = k
        .iter()
        .map(|&ki| old.jaw - ki as f64 * g.height_step)
        .fold(f64::MAX, f64::min);
    assert!(lowest < g.pin_radius - 0.1, "tip centre at {lowest}");
    assert!(check_candidate(&poly, &g, base, &faces, &cells, &k, theta).is_none());
    let en = enumerate(&poly, &g);
    let key: Key = (
        base as u32,
        std::array::from_fn(|i| {
            [
                faces[i] as u32,
                cells[i][0] as u32,
                cells[i][1] as u32,
                k[i] as u32,
            ]
        }),
    );
    assert!(
        !en.configs.iter().any(|c| key_of(c) == key),
        "the enumeration still holds it"
    );
    assert!(en.stats.below_plate > 0);
}

/// On small grippers whose pins reach the plate, the brute force and the enumeration drop
/// the same configurations: the rule is exercised, not only present.
#[test]
fn bottom_plate_rule_matches_brute_force_where_it_bites() {
    let poly = tetrahedron();
    let mut bites = 0;
    for (grid, pitch, max_ext, step) in [(3, 10.0, 12, 4.0), (4, 9.0, 10, 3.0), (3, 8.0, 16, 2.5)] {
        let mut g = gripper(grid, pitch, max_ext);
        g.height_step = step;
        let en = enumerate(&poly, &g);
        bites += en.stats.below_plate;
        let what = format!("tetrahedron {grid}x{grid} step {step}");
        assert!(assert_same_as_brute(&poly, &g, &what) > 0, "{what}: none");
    }
    assert!(bites > 0, "no gripper of this test reaches the plate");
}

#[test]
fn every_configuration_passes_direct_checks() {
    let n = assert_direct_checks(&tetrahedron(), &Gripper::bundled(), "tetrahedron default");
    assert!(n > 100);
    assert!(
        assert_direct_checks(
            &triangular_frustum(),
            &Gripper::bundled(),
            "triangular frustum"
        ) > 0
    );
    for seed in [3, 5] {
        let p = random_hull(seed, 7, 18.0).expect("a hull in general position");
        let what = format!("hull {seed}");
        assert!(
            assert_direct_checks(&p, &Gripper::bundled(), &what) > 0,
            "{what}: no configuration checked"
        );
    }
}

/// Where pins i and j both touch their grown planes at (δ, θ): the placement's (tx, ty).
fn vertex_placement(
    poly: &Polyhedron,
    g: &Gripper,
    c: &ConfigRecord,
    i: usize,
    j: usize,
    delta: f64,
    theta: f64,
) -> Option<Placement> {
    let base = c.base_face as usize;
    let r = pose_rotation(poly, base, theta);
    let tz = poly.faces()[base].offset;
    let mut m = Matrix2::zeros();
    let mut rhs = Vector2::zeros();
    for (row, &p) in [i, j].iter().enumerate() {
        let f = &poly.faces()[c.faces[p] as usize];
        let n = r * f.normal;
        let [q, rr, k] = c.pins[p];
        let (x, y) = g.pin_xy(q as i64, rr as i64);
        let cz = delta - k as f64 * g.height_step;
        m[(row, 0)] = n.x;
        m[(row, 1)] = n.y;
        rhs[row] = n.x * x + n.y * y + n.z * (cz - tz) - f.offset - g.pin_radius;
    }
    let s = m.try_inverse()? * rhs;
    Some(Placement {
        r,
        t: Vector3::new(s.x, s.y, tz),
    })
}

fn foot_margin(
    poly: &Polyhedron,
    g: &Gripper,
    c: &ConfigRecord,
    pl: &Placement,
    p: usize,
    delta: f64,
) -> f64 {
    let [q, rr, k] = c.pins[p];
    let (x, y) = g.pin_xy(q as i64, rr as i64);
    let centre = Vector3::new(x, y, delta - k as f64 * g.height_step);
    let f = c.faces[p] as usize;
    let foot = pl.to_mesh(&centre) - g.pin_radius * poly.faces()[f].normal;
    polygon_margin(poly, f, &foot)
}

/// T(δ, θ) is non-empty: at the vertex of lines 0 and 1, pin 2 is free.
fn in_range(poly: &Polyhedron, g: &Gripper, c: &ConfigRecord, delta: f64, theta: f64) -> bool {
    let Some(pl) = vertex_placement(poly, g, c, 0, 1, delta, theta) else {
        return false;
    };
    pin_clearances(poly, g, c, &pl.r, &pl.t, delta)[2] >= 0.0
}

fn enclosure(poly: &Polyhedron, g: &Gripper, c: &ConfigRecord, delta: f64, theta: f64) -> bool {
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let Some(pl) = vertex_placement(poly, g, c, i, j, delta, theta) else {
            return false;
        };
        if foot_margin(poly, g, c, &pl, i, delta) < 0.0
            || foot_margin(poly, g, c, &pl, j, delta) < 0.0
        {
            return false;
        }
    }
    true
}

/// The ends of the range of orientations at δ, by bisection from θ0.
fn range_ends(poly: &Polyhedron, g: &Gripper, c: &ConfigRecord, delta: f64) -> (f64, f64) {
    let end = |sign: f64| {
        if in_range(poly, g, c, delta, c.theta + sign * std::f64::consts::PI) {
            return c.theta + sign * std::f64::consts::PI;
        }
        let (mut lo, mut hi) = (0.0, std::f64::consts::PI);
        for _ in 0..60 {
            let mid = (lo + hi) / 2.0;
            if in_range(poly, g, c, delta, c.theta + sign * mid) {
                lo = mid
            } else {
                hi = mid
            }
        }
        c.theta + sign * lo
    };
    (end(-1.0), end(1.0))
}

fn fails_at(poly: &Polyhedron, g: &Gripper, c: &ConfigRecord, delta: f64, samples: usize) -> bool {
    let (a, b) = range_ends(poly, g, c, delta);
    (0..=samples).any(|s| !enclosure(poly, g, c, delta, a + (b - a) * s as f64 / samples as f64))
}

/// δ* by scanning δ upward and bisecting the first failure.
fn scanned_critical(poly: &Polyhedron, g: &Gripper, c: &ConfigRecord) -> f64 {
    let step = poly.size() / 400.0;
    let mut lo = c.jaw;
    let mut hi = c.jaw + step;
    while !fails_at(poly, g, c, hi, 64) {
        lo = hi;
        hi += step;
        assert!(hi < c.jaw + 10.0 * poly.size(), "no failure found");
    }
    for _ in 0..40 {
        let mid = (lo + hi) / 2.0;
        if fails_at(poly, g, c, mid, 2000) {
            hi = mid
        } else {
            lo = mid
        }
    }
    hi
}

fn assert_critical_matches_scan(poly: &Polyhedron, g: &Gripper, limit: usize, what: &str) -> usize {
    let en = enumerate(poly, g);
    // δ* is shift-invariant: one configuration per prototype.
    let mut seen = std::collections::HashSet::new();
    let picks: Vec<&ConfigRecord> = en
        .configs
        .iter()
        .filter(|c| seen.insert((c.layer, c.pins.map(|p| p[2]))))
        .collect();
    let stride = (picks.len() / limit).max(1);
    let mut n = 0;
    for c in picks.iter().step_by(stride) {
        let scanned = scanned_critical(poly, g, c);
        assert!(
            (scanned - c.jaw_critical).abs() < 1e-4 * poly.size(),
            "{what}: δ* closed {} vs scan {} (δ0 {})",
            c.jaw_critical,
            scanned,
            c.jaw
        );
        n += 1;
    }
    eprintln!("{what}: δ* of {n} prototypes agrees with the scan");
    n
}

#[test]
fn critical_jaw_matches_numeric_scan() {
    let mut n =
        assert_critical_matches_scan(&tetrahedron(), &Gripper::bundled(), 120, "tetrahedron");
    n += assert_critical_matches_scan(
        &triangular_frustum(),
        &Gripper::bundled(),
        60,
        "triangular frustum",
    );
    for seed in [3, 5, 8] {
        let p = random_hull(seed, 7, 18.0).expect("a hull in general position");
        let what = format!("hull {seed}");
        let scanned = assert_critical_matches_scan(&p, &Gripper::bundled(), 30, &what);
        assert!(scanned > 0, "{what}: nothing scanned");
        n += scanned;
    }
    assert!(n >= 200, "only {n} configurations scanned");
}
