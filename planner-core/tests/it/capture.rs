//! Margins, captures and robust plans against independent references: the margin
//! against the transformed mesh, the box margin against a dense scan, the capture index
//! against every configuration of a base face, robust plans against every shortest path.

use super::common;
use bytemuck::Zeroable;
use nalgebra::Vector3;
use planner_core::capture::{
    margin_of_step, CaptureError, CaptureIndex, ConfigGeometry, PinPlane, PoseBox, RecordError,
    RobustError, RobustPlanner, Start,
};
use planner_core::contact::BaseFrame;
use planner_core::graph_file::{write_graph, Graph, GraphData, GraphMeta, ObjectMeta};
use planner_core::pipeline::{build, Built, EdgeMethod, Quiet};
use planner_core::pose::{of_record, wrap_angle, Pose};
use planner_core::search::{plan_bfs_reference, Searcher, Unreachable};
use planner_core::{ConfigRecord, Gripper, Polyhedron};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::collections::{BTreeSet, VecDeque};
use std::f64::consts::PI;
use std::sync::OnceLock;

/// A built graph, written and mapped, with its index.
pub struct Fixture {
    pub built: &'static Built,
    pub graph: Graph,
    pub index: CaptureIndex,
    pub poly: Polyhedron,
    pub gripper: Gripper,
    _dir: tempfile::TempDir,
}

fn fixture(poly: Polyhedron, gripper: Gripper, method: EdgeMethod) -> Fixture {
    let built: &'static Built = Box::leak(Box::new(build(
        &poly,
        &gripper,
        ("bundled", "test"),
        method,
        &Quiet,
    )));
    written(built, poly, gripper)
}

/// `built` written with distance labels and mapped, with its index.
fn written(built: &'static Built, poly: Polyhedron, gripper: Gripper) -> Fixture {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("test.graph");
    let data = GraphData {
        meta: &built.meta,
        configs: &built.enumeration.configs,
        edges: &built.edges,
    };
    write_graph(&path, &data).expect("write");
    let graph = Graph::open(&path).expect("open");
    let index = CaptureIndex::new(&graph).expect("index");
    Fixture {
        built,
        graph,
        index,
        poly,
        gripper,
        _dir: dir,
    }
}

/// The default graph (bundled tetrahedron, bundled 5x5 gripper), the one the other
/// modules use, written with its labels once per run.
pub fn default_graph() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        written(
            &common::default_graph().built,
            Polyhedron::bundled(),
            Gripper::bundled(),
        )
    })
}

/// The tetrahedron on a 3x3 gripper, edges by brute force.
fn small_graph() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        fixture(
            Polyhedron::bundled(),
            common::gripper(3, 10.0, 20),
            EdgeMethod::Brute,
        )
    })
}

/// Each pin's signed distance from its face's plane less ρ, computed in the mesh: the
/// pose's (R, t) from the base frame, the tip centre taken into mesh coordinates.
fn direct_pin_margins(f: &Fixture, frames: &[BaseFrame], rec: &ConfigRecord, p: &Pose) -> [f64; 3] {
    let (r, t) = frames[p.base_face as usize].pose(p.x, p.y, p.theta);
    let usable = rec.jaw_usable(f.gripper.jaw_max);
    std::array::from_fn(|i| {
        let [q, rr, k] = rec.pins[i];
        let (x, y) = f.gripper.pin_xy(q as i64, rr as i64);
        let tip = Vector3::new(x, y, usable - k as f64 * f.gripper.height_step);
        let in_mesh = r.transpose() * (tip - t);
        let face = &f.poly.faces()[rec.faces[i] as usize];
        face.normal.dot(&in_mesh) - face.offset - f.gripper.pin_radius
    })
}

fn frames(f: &Fixture) -> Vec<BaseFrame> {
    (0..f.poly.faces().len())
        .map(|b| BaseFrame::new(&f.poly, b))
        .collect()
}

fn pose(base_face: u32, x: f64, y: f64, theta: f64) -> Pose {
    Pose {
        base_face,
        x,
        y,
        theta,
    }
}

fn boxed(p: Pose, dx: f64, dy: f64, dt: f64) -> PoseBox {
    PoseBox::new(p, dx, dy, dt).expect("a valid box")
}

// ---------------------------------------------------------------------------------------
// 1. The margin of a pose
// ---------------------------------------------------------------------------------------

#[test]
fn pose_margin_closed_form_matches_the_transformed_mesh() {
    let f = default_graph();
    let fr = frames(f);
    let tol = 1e-12 * f.poly.size();
    let mut rng = StdRng::seed_from_u64(1);
    let mut worst = 0.0f64;
    let configs = f.graph.configs();
    for id in (0..configs.len()).step_by(37) {
        let rec = &configs[id];
        let g = ConfigGeometry::from_record(rec, &f.poly, &f.gripper).expect("geometry");
        let own = of_record(rec);
        let mut poses = vec![own];
        for _ in 0..4 {
            poses.push(pose(
                rec.base_face,
                own.x + rng.gen_range(-5.0..5.0),
                own.y + rng.gen_range(-5.0..5.0),
                own.theta + rng.gen_range(-0.5..0.5),
            ));
        }
        // Across the wrap: just below π, just above −π, and the same a turn away.
        for theta in [
            PI - 1e-3,
            -PI + 1e-3,
            PI,
            PI + 1e-3,
            -PI - 2e-3,
            3.0 * PI - 1e-4,
        ] {
            poses.push(pose(rec.base_face, own.x + 1.0, own.y - 2.0, theta));
        }
        for p in &poses {
            let got = g.pin_margins(p).expect("same base face");
            let want = direct_pin_margins(f, &fr, rec, p);
            for i in 0..3 {
                worst = worst.max((got[i] - want[i]).abs());
                assert!(
                    (got[i] - want[i]).abs() <= tol,
                    "config {id} pin {i} at {p:?}: closed form {} direct {}",
                    got[i],
                    want[i]
                );
            }
            let m = want[0].min(want[1]).min(want[2]);
            assert!((g.margin(p).expect("margin") - m).abs() <= tol);
            // The index gives the very same numbers as the record.
            assert_eq!(f.index.margin(p, id as u32), g.margin(p));
        }
        // A turn is no change at all.
        let q = pose(rec.base_face, own.x, own.y, own.theta + 2.0 * PI);
        assert!((g.margin(&q).expect("margin") - g.margin(&own).expect("margin")).abs() <= tol);
        assert_eq!(
            g.margin(&pose(rec.base_face + 1, own.x, own.y, own.theta)),
            None
        );
    }
    println!("largest difference from the direct computation: {worst:e}");
}

#[test]
fn step_margins_agree_with_the_edges() {
    let f = default_graph();
    let tau = f.poly.tolerance();
    let mut rng = StdRng::seed_from_u64(2);
    let n = f.graph.len() as u32;
    let mut checked = 0;
    for _ in 0..3000 {
        let a = rng.gen_range(0..n);
        for &b in f.graph.successors(a) {
            let m = f.index.margin_of_step(a, b).expect("same base face");
            assert!(m >= -tau, "edge {a} -> {b} has margin {m}");
            if checked % 97 == 0 {
                assert_eq!(margin_of_step(&f.graph, a, b).expect("a margin"), m);
            }
            checked += 1;
        }
        // Non-edges on the same base face: a margin clearly >= 0 would be a missed edge.
        for _ in 0..20 {
            let b = rng.gen_range(0..n);
            if b == a
                || f.graph.configs()[b as usize].base_face
                    != f.graph.configs()[a as usize].base_face
            {
                continue;
            }
            let m = f.index.margin_of_step(a, b).expect("same base face");
            let edge = f.graph.successors(a).binary_search(&b).is_ok();
            assert!(edge || m < tau, "{a} -> {b}: margin {m} but no edge");
            assert!(!edge || m > -tau, "{a} -> {b}: an edge with margin {m}");
        }
    }
    assert!(checked > 1000);
    let other = (0..n)
        .find(|&b| f.graph.configs()[b as usize].base_face != f.graph.configs()[0].base_face)
        .expect("two base faces");
    assert!(matches!(
        f.index.margin_of_step(0, other),
        Err(CaptureError::OtherBaseFace { .. })
    ));
    assert!(matches!(
        f.index.margin_of_step(0, n),
        Err(CaptureError::UnknownConfig { id, .. }) if id == n
    ));
    assert!(matches!(
        f.index.margin_of_step(n + 5, 0),
        Err(CaptureError::UnknownConfig { .. })
    ));
    assert!(matches!(
        margin_of_step(&f.graph, 0, other),
        Err(CaptureError::OtherBaseFace { .. })
    ));
    assert!(matches!(
        margin_of_step(&f.graph, n, 0),
        Err(CaptureError::UnknownConfig { .. })
    ));
}

/// The margins of a whole path at once are those of its steps asked one by one, bit for
/// bit, with `-∞` where a step has none (another base face, an unknown id).
#[test]
fn step_margins_of_a_path_are_those_of_its_steps() {
    let f = default_graph();
    let mut rng = StdRng::seed_from_u64(3);
    let n = f.graph.len() as u32;
    let mut out = Vec::new();
    for len in [0usize, 1, 2, 5, 17, 40] {
        // A walk along the edges (real steps, margins >= -τ), broken at one step.
        let mut path = vec![rng.gen_range(0..n)];
        while path.len() < len {
            let last = *path.last().expect("non-empty");
            let next = match f.graph.successors(last) {
                [] => rng.gen_range(0..n),
                s => s[rng.gen_range(0..s.len())],
            };
            path.push(next);
        }
        path.truncate(len);
        if len == 40 {
            path[20] = n + 3;
            path[30] = rng.gen_range(0..n);
        }
        out.clear();
        out.push(7.0);
        f.index.step_margins(&path, &mut out);
        assert_eq!(
            out.len(),
            len.max(1),
            "one margin a step, after what was there"
        );
        assert_eq!(out[0], 7.0);
        for (i, w) in path.windows(2).enumerate() {
            let one = f
                .index
                .margin_of_step(w[0], w[1])
                .unwrap_or(f64::NEG_INFINITY);
            assert_eq!(out[i + 1].to_bits(), one.to_bits(), "step {i} of {path:?}");
        }
    }
}

/// A graph of the small graph's records with record 7 changed by `damage`.
fn damaged(damage: impl Fn(&mut ConfigRecord)) -> Result<CaptureIndex, CaptureError> {
    damaged_at(7, damage)
}

/// A graph of the small graph's records with record `id` changed by `damage`.
fn damaged_at(id: usize, damage: impl Fn(&mut ConfigRecord)) -> Result<CaptureIndex, CaptureError> {
    let f = small_graph();
    let mut configs = f.built.enumeration.configs.clone();
    damage(&mut configs[id]);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("damaged.graph");
    let data = GraphData {
        meta: &f.built.meta,
        configs: &configs,
        edges: &f.built.edges,
    };
    write_graph(&path, &data).expect("write");
    CaptureIndex::new(&Graph::open(&path).expect("open"))
}

#[test]
fn records_the_index_cannot_read_are_refused_by_id() {
    let err = damaged(|c| c.faces[1] = 9).expect_err("no face 9");
    assert!(matches!(
        err,
        CaptureError::Record {
            id: 7,
            source: RecordError::NoSuchFace { face: 9, faces: 4 }
        }
    ));
    assert!(err.to_string().contains("configuration 7"), "{err}");
    let err = damaged(|c| c.pins[2][0] = 3).expect_err("a 3x3 grid");
    assert!(matches!(
        err,
        CaptureError::Record {
            id: 7,
            source: RecordError::NoSuchCell { q: 3, .. }
        }
    ));
    let err = damaged(|c| c.jaw_critical = f64::NAN).expect_err("NaN δ*");
    assert!(matches!(
        err,
        CaptureError::Record {
            id: 7,
            source: RecordError::NotFinite { .. }
        }
    ));
    // A record whose numbers differ from its layer's only makes a prototype of its own,
    // and leaves a gap in the shifts of the one it came from (which is listed then).
    let configs = &small_graph().built.enumeration.configs;
    let shifted = (0..configs.len() - 2)
        .find(|&i| {
            let same = |a: &ConfigRecord, b: &ConfigRecord| {
                a.layer == b.layer && a.pins.map(|p| p[2]) == b.pins.map(|p| p[2])
            };
            same(&configs[i], &configs[i + 1]) && same(&configs[i + 1], &configs[i + 2])
        })
        .expect("a prototype with three shifts")
        + 1;
    let index = damaged_at(shifted, |c| c.theta += 1e-3).expect("a readable record");
    assert_eq!(
        index.num_prototypes(),
        small_graph().index.num_prototypes() + 1
    );
    assert_eq!(index.num_listed_prototypes(), 1);
}

// ---------------------------------------------------------------------------------------
// 2. The margin of a box
// ---------------------------------------------------------------------------------------

/// The least of `margin` over a grid of the box's poses (corners and ends included), and
/// a bound on how far above the true least value it can be: the closed form's minimum
/// is at a corner in (x, y) and, in θ, at an end or where a sinusoid of amplitude at most
/// `amp` bottoms out, which a step `h` misses by at most `amp h² / 8`.
fn scan(b: &PoseBox, amp: f64, margin: impl Fn(&Pose) -> f64) -> (f64, f64) {
    let (nxy, nt) = (6, 400);
    let c = b.pose();
    let mut least = f64::INFINITY;
    for i in 0..=nxy {
        for j in 0..=nxy {
            for k in 0..=nt {
                let x = c.x - b.dx() + 2.0 * b.dx() * i as f64 / nxy as f64;
                let y = c.y - b.dy() + 2.0 * b.dy() * j as f64 / nxy as f64;
                let t = c.theta - b.dtheta() + 2.0 * b.dtheta() * k as f64 / nt as f64;
                least = least.min(margin(&pose(c.base_face, x, y, t)));
            }
        }
    }
    let h = 2.0 * b.dtheta() / nt as f64;
    (least, amp * h * h / 8.0)
}

/// The largest sinusoid amplitude of a pin over the box: |w_h| times the farthest corner.
fn amplitude(g: &ConfigGeometry, b: &PoseBox) -> f64 {
    let c = b.pose();
    g.pins()
        .iter()
        .map(|p| {
            let d = ((p.tip.x - c.x).abs() + b.dx()).hypot((p.tip.y - c.y).abs() + b.dy());
            p.normal.xy().norm() * d
        })
        .fold(0.0, f64::max)
}

fn box_sizes() -> Vec<(f64, f64, f64)> {
    vec![
        (0.0, 0.0, 0.0),
        (0.5, 0.5, 2f64.to_radians()),
        (2.0, 1.0, 0.2),
        (4.0, 4.0, 0.9),
        (0.0, 0.0, 0.3),
        (1.5, 0.7, 0.0),
        (0.0, 3.0, 2.5),
        (1.0, 1.0, 3.5),
    ]
}

#[test]
fn box_margin_closed_form_matches_a_dense_scan() {
    let f = default_graph();
    let fr = frames(f);
    let tau = f.poly.tolerance();
    let configs = f.graph.configs();
    let mut rng = StdRng::seed_from_u64(3);
    let mut boxes = 0;
    for id in (0..configs.len()).step_by(2731) {
        let rec = &configs[id];
        let g = ConfigGeometry::from_record(rec, &f.poly, &f.gripper).expect("geometry");
        let own = of_record(rec);
        let centres = [
            own,
            pose(
                rec.base_face,
                own.x + rng.gen_range(-2.0..2.0),
                own.y + rng.gen_range(-2.0..2.0),
                own.theta + rng.gen_range(-0.3..0.3),
            ),
            // A box whose orientations straddle ±π.
            pose(rec.base_face, own.x, own.y, PI - 0.01),
            pose(rec.base_face, own.x - 1.0, own.y, -PI + 0.02),
        ];
        for c in centres {
            for (dx, dy, dt) in box_sizes() {
                let b = boxed(c, dx, dy, dt);
                let closed = g.box_margin(&b).expect("same base face");
                let direct = |p: &Pose| {
                    let m = direct_pin_margins(f, &fr, rec, p);
                    m[0].min(m[1]).min(m[2])
                };
                let (scanned, bound) = scan(&b, amplitude(&g, &b), direct);
                assert!(
                    scanned >= closed - tau && scanned - closed <= bound + tau,
                    "config {id}, box {b:?}: closed form {closed}, scan {scanned} (bound {bound})"
                );
                assert_eq!(f.index.box_margin(&b, id as u32), Some(closed));
                boxes += 1;
            }
        }
    }
    assert!(boxes > 100);
}

fn unit(v: [f64; 3]) -> Vector3<f64> {
    Vector3::from(v).normalize()
}

#[test]
fn box_margin_in_degenerate_cases() {
    // A pin on a face whose normal is almost vertical, one whose normal is horizontal
    // along x, and an ordinary one; the scan uses the pose margin, itself checked against
    // the mesh above.
    let pins = [
        PinPlane {
            normal: unit([1e-9, 2e-10, 1.0]),
            tip: Vector3::new(10.0, 20.0, 30.0),
            offset: -25.0,
        },
        PinPlane {
            normal: unit([-1.0, 0.0, 0.0]),
            tip: Vector3::new(0.0, 10.0, 12.0),
            offset: 9.0,
        },
        PinPlane {
            normal: unit([0.3, -0.8, 0.5]),
            tip: Vector3::new(20.0, 0.0, 8.0),
            offset: -1.0,
        },
    ];
    let tau = 1e-9 * 54.0;
    for theta_b in [0.0, 3.1, -3.1, PI] {
        let g = ConfigGeometry::new(2, theta_b, pins);
        for centre in [
            pose(2, 9.0, 11.0, theta_b),
            pose(2, 7.0, 13.0, PI - 0.001),
            pose(2, 12.0, 10.0, -PI + 0.05),
        ] {
            for (dx, dy, dt) in box_sizes() {
                let b = boxed(centre, dx, dy, dt);
                let closed = g.box_margin(&b).expect("same base face");
                let (scanned, bound) = scan(&b, amplitude(&g, &b), |p| {
                    g.margin(p).expect("same base face")
                });
                assert!(
                    scanned >= closed - tau && scanned - closed <= bound + tau,
                    "θ_b {theta_b}, box {b:?}: closed {closed}, scan {scanned}"
                );
            }
            // A box of no size is the pose itself, and a box's margin is at most its
            // centre's.
            let c = g.margin(&centre).expect("same base face");
            assert_eq!(g.box_margin(&boxed(centre, 0.0, 0.0, 0.0)), Some(c));
            assert!(
                g.box_margin(&boxed(centre, 0.1, 0.0, 0.01))
                    .expect("margin")
                    <= c
            );
            assert_eq!(
                g.box_margin(&boxed(pose(0, 0.0, 0.0, 0.0), 1.0, 1.0, 0.1)),
                None
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// 3. The capture index
// ---------------------------------------------------------------------------------------

/// Every configuration of the box's base face with box margin >= 0, by the record alone.
fn brute_captures(geoms: &[(u32, ConfigGeometry)], b: &PoseBox) -> Vec<(u32, f64)> {
    geoms
        .iter()
        .filter_map(|(id, g)| g.box_margin(b).map(|m| (*id, m)))
        .filter(|&(_, m)| m >= 0.0)
        .collect()
}

/// `index`'s captures of `b` against the brute force over `geoms`, margins within τ of 0
/// not counted either way.
fn compare(index: &CaptureIndex, geoms: &[(u32, ConfigGeometry)], b: &PoseBox, tau: f64) -> usize {
    let got = index.captures(b);
    for w in got.windows(2) {
        assert!(
            w[0].margin > w[1].margin || (w[0].margin == w[1].margin && w[0].id < w[1].id),
            "not widest first: {w:?}"
        );
    }
    let firm = |m: f64| m.abs() > tau;
    let mut got: Vec<(u32, f64)> = got
        .iter()
        .map(|c| (c.id, c.margin))
        .filter(|&(_, m)| firm(m))
        .collect();
    got.sort_by_key(|c| c.0);
    let want: Vec<(u32, f64)> = brute_captures(geoms, b)
        .into_iter()
        .filter(|&(_, m)| firm(m))
        .collect();
    assert_eq!(got, want, "box {b:?}");
    want.len()
}

#[test]
fn captures_match_a_brute_force_over_a_base_face() {
    let f = default_graph();
    let tau = f.poly.tolerance();
    assert_eq!(f.index.num_listed_prototypes(), 0);
    assert_eq!(
        f.index.num_prototypes(),
        f.built.enumeration.prototypes.len()
    );
    let configs = f.graph.configs();
    for face in [0u32, 3] {
        let geoms: Vec<(u32, ConfigGeometry)> = (0..configs.len() as u32)
            .filter(|&i| configs[i as usize].base_face == face)
            .map(|i| {
                let g = ConfigGeometry::from_record(&configs[i as usize], &f.poly, &f.gripper);
                (i, g.expect("geometry"))
            })
            .collect();
        let mut rng = StdRng::seed_from_u64(4 + face as u64);
        let mut centres = Vec::new();
        for _ in 0..60 {
            let (id, _) = geoms[rng.gen_range(0..geoms.len())];
            let own = of_record(&configs[id as usize]);
            centres.push(own);
            centres.push(pose(
                face,
                own.x + rng.gen_range(-3.0..3.0),
                own.y + rng.gen_range(-3.0..3.0),
                own.theta + rng.gen_range(-0.3..0.3),
            ));
            centres.push(pose(
                face,
                rng.gen_range(-10.0..50.0),
                rng.gen_range(-10.0..50.0),
                rng.gen_range(-PI..PI),
            ));
        }
        let (mut boxes, mut found) = (0, 0);
        for c in centres {
            for (dx, dy, dt) in [
                (0.0, 0.0, 0.0),
                (0.5, 0.5, 2f64.to_radians()),
                (2.0, 2.0, 0.15),
                (0.0, 0.0, 0.05),
                (1.0, 1.0, 0.0),
            ] {
                found += compare(&f.index, &geoms, &boxed(c, dx, dy, dt), tau);
                boxes += 1;
            }
        }
        assert!(found > boxes, "only {found} captures in {boxes} boxes");
    }
}

#[test]
fn a_configuration_s_own_pose_is_captured_by_it_and_its_out_neighbours() {
    let f = default_graph();
    let tau = f.poly.tolerance();
    let configs = f.graph.configs();
    for id in 0..configs.len() as u32 {
        let p = of_record(&configs[id as usize]);
        let got: BTreeSet<u32> = f
            .index
            .captures(&boxed(p, 0.0, 0.0, 0.0))
            .iter()
            .filter(|c| c.margin > tau)
            .map(|c| c.id)
            .collect();
        let mut want: BTreeSet<u32> = f.graph.successors(id).iter().copied().collect();
        want.insert(id);
        want.retain(|&b| f.index.margin(&p, b).expect("same base face").abs() > tau);
        assert_eq!(got, want, "configuration {id}");
    }
}

#[test]
fn captures_across_the_wrap_and_off_the_plate() {
    let f = default_graph();
    let tau = f.poly.tolerance();
    let configs = f.graph.configs();
    // Configurations whose orientation is nearest ±π, boxes centred on the other side.
    let mut near: Vec<u32> = (0..configs.len() as u32).collect();
    near.sort_by(|&a, &b| {
        let d = |i: u32| PI - configs[i as usize].theta.abs();
        d(a).total_cmp(&d(b))
    });
    for &id in near.iter().take(20) {
        let rec = &configs[id as usize];
        let face = rec.base_face;
        let geoms: Vec<(u32, ConfigGeometry)> = (0..configs.len() as u32)
            .filter(|&i| configs[i as usize].base_face == face)
            .map(|i| {
                let g = ConfigGeometry::from_record(&configs[i as usize], &f.poly, &f.gripper);
                (i, g.expect("geometry"))
            })
            .collect();
        let mirrored = wrap_angle(rec.theta + if rec.theta > 0.0 { 0.02 } else { -0.02 });
        for c in [of_record(rec), pose(face, rec.x, rec.y, mirrored)] {
            for (dx, dy, dt) in [(0.0, 0.0, 0.0), (0.3, 0.3, 0.03), (0.0, 0.0, 0.1)] {
                compare(&f.index, &geoms, &boxed(c, dx, dy, dt), tau);
            }
        }
    }
    // Nothing rests on a face the object does not have, and nothing holds a far pose.
    assert!(f
        .index
        .captures(&boxed(pose(9, 0.0, 0.0, 0.0), 1.0, 1.0, 0.1))
        .is_empty());
    assert!(f
        .index
        .captures(&boxed(pose(0, 500.0, -300.0, 1.0), 1.0, 1.0, 0.1))
        .is_empty());
    // A box around every orientation is captured by nothing on the default graph (every
    // range of orientations is narrower than a turn), and the brute force agrees.
    let geoms: Vec<(u32, ConfigGeometry)> = (0..configs.len() as u32)
        .filter(|&i| configs[i as usize].base_face == 1)
        .map(|i| {
            let g = ConfigGeometry::from_record(&configs[i as usize], &f.poly, &f.gripper);
            (i, g.expect("geometry"))
        })
        .collect();
    let c = of_record(&configs[geoms[0].0 as usize]);
    compare(&f.index, &geoms, &boxed(c, 0.0, 0.0, PI), tau);
}

/// The small graph written with its records in another order (edges renumbered), so that
/// no prototype's shifts are contiguous ids.
fn shuffled(f: &Fixture, seed: u64) -> (tempfile::TempDir, Graph, Vec<u32>) {
    let configs = &f.built.enumeration.configs;
    let n = configs.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut rng = StdRng::seed_from_u64(seed);
    for i in (1..n).rev() {
        order.swap(i, rng.gen_range(0..=i));
    }
    // new id of old id i: position of i in order.
    let mut new_of = vec![0u32; n];
    for (new, &old) in order.iter().enumerate() {
        new_of[old as usize] = new as u32;
    }
    let recs: Vec<ConfigRecord> = order.iter().map(|&o| configs[o as usize]).collect();
    let mut edges: Vec<(u32, u32)> = f
        .built
        .edges
        .iter()
        .map(|&(a, b)| (new_of[a as usize], new_of[b as usize]))
        .collect();
    edges.sort_unstable();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("shuffled.graph");
    let data = GraphData {
        meta: &f.built.meta,
        configs: &recs,
        edges: &edges,
    };
    write_graph(&path, &data).expect("write");
    (dir, Graph::open(&path).expect("open"), new_of)
}

#[test]
fn a_file_without_contiguous_shifts_gets_the_same_captures() {
    let f = small_graph();
    assert_eq!(f.index.num_listed_prototypes(), 0);
    let (_dir, graph, new_of) = shuffled(f, 5);
    let index = CaptureIndex::new(&graph).expect("index");
    assert!(index.num_listed_prototypes() > 0);
    assert_eq!(index.num_prototypes(), f.index.num_prototypes());
    let tau = f.poly.tolerance();
    let configs = f.graph.configs();
    let mut rng = StdRng::seed_from_u64(6);
    for _ in 0..400 {
        let rec = &configs[rng.gen_range(0..configs.len())];
        let own = of_record(rec);
        let c = pose(
            own.base_face,
            own.x + rng.gen_range(-2.0..2.0),
            own.y + rng.gen_range(-2.0..2.0),
            own.theta + rng.gen_range(-0.2..0.2),
        );
        let b = boxed(c, 0.4, 0.4, 0.03);
        let mut a: Vec<(u32, f64)> = f
            .index
            .captures(&b)
            .iter()
            .map(|c| (new_of[c.id as usize], c.margin))
            .filter(|c| c.1.abs() > tau)
            .collect();
        let mut s: Vec<(u32, f64)> = index
            .captures(&b)
            .iter()
            .map(|c| (c.id, c.margin))
            .filter(|c| c.1.abs() > tau)
            .collect();
        a.sort_by_key(|c| c.0);
        s.sort_by_key(|c| c.0);
        assert_eq!(a, s, "box {b:?}");
    }
}

#[test]
fn configs_in_a_box_are_those_whose_pose_it_contains() {
    let f = small_graph();
    let configs = f.graph.configs();
    let c = of_record(&configs[3]);
    let b = boxed(c, 5.0, 5.0, 0.5);
    let got = f.index.configs_in(&b);
    let want: Vec<u32> = (0..configs.len() as u32)
        .filter(|&i| b.contains(&of_record(&configs[i as usize])))
        .collect();
    assert_eq!(got, want);
    assert!(got.contains(&3));
}

// ---------------------------------------------------------------------------------------
// 4. Robust plans
// ---------------------------------------------------------------------------------------

/// Fewest steps from every vertex to the goal set (`u32::MAX`: none), by BFS backwards.
fn dist_to(graph: &Graph, goals: &[u32]) -> Vec<u32> {
    let mut d = vec![u32::MAX; graph.len()];
    let mut q = VecDeque::new();
    for &g in goals {
        if d[g as usize] != 0 {
            d[g as usize] = 0;
            q.push_back(g);
        }
    }
    while let Some(v) = q.pop_front() {
        for &p in graph.predecessors(v) {
            if d[p as usize] == u32::MAX {
                d[p as usize] = d[v as usize] + 1;
                q.push_back(p);
            }
        }
    }
    d
}

/// Every shortest plan from the nearest starts, scored exhaustively: the fewest steps and
/// the largest robustness, or `None` without a plan. Also the number of plans scored.
fn exhaustive(
    graph: &Graph,
    starts: &[Start],
    goals: &[u32],
    margin: &dyn Fn(u32, u32) -> f64,
) -> Option<(usize, f64, usize)> {
    let d = dist_to(graph, goals);
    let best_d = starts.iter().map(|s| d[s.id as usize]).min()?;
    if best_d == u32::MAX {
        return None;
    }
    fn walk(
        graph: &Graph,
        d: &[u32],
        v: u32,
        value: f64,
        margin: &dyn Fn(u32, u32) -> f64,
        best: &mut f64,
        count: &mut usize,
    ) {
        if d[v as usize] == 0 {
            *best = best.max(value);
            *count += 1;
            return;
        }
        for &w in graph.successors(v) {
            if d[w as usize] + 1 == d[v as usize] {
                let m = margin(v, w);
                walk(graph, d, w, value.min(m), margin, best, count);
            }
        }
    }
    let (mut best, mut count) = (f64::NEG_INFINITY, 0);
    for s in starts.iter().filter(|s| d[s.id as usize] == best_d) {
        walk(graph, &d, s.id, s.margin, margin, &mut best, &mut count);
    }
    Some((best_d as usize, best, count))
}

/// The checks every robust plan must pass: real edges, shortest, its own margins, its
/// robustness their least, and the exhaustive best.
fn check_plan(
    graph: &Graph,
    planner: &mut RobustPlanner,
    starts: &[Start],
    goals: &[u32],
    margin: &dyn Fn(u32, u32) -> f64,
) -> Option<usize> {
    let want = exhaustive(graph, starts, goals, margin);
    let got = planner.plan_with(starts, goals, &margin);
    match (want, got) {
        (None, Err(RobustError::Unreachable(_))) => None,
        (Some((steps, best, count)), Ok(plan)) => {
            assert_eq!(plan.steps(), steps, "not shortest: {plan:?}");
            let first = starts
                .iter()
                .filter(|s| s.id == plan.path[0])
                .map(|s| s.margin)
                .fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(plan.start_margin, first);
            assert!(goals.contains(plan.path.last().expect("non-empty")));
            for (k, w) in plan.path.windows(2).enumerate() {
                assert!(
                    graph.successors(w[0]).binary_search(&w[1]).is_ok(),
                    "{w:?} is no edge"
                );
                assert_eq!(plan.margins[k], margin(w[0], w[1]));
            }
            let least = plan.margins.iter().fold(first, |a, &b| a.min(b));
            assert_eq!(plan.robustness, least);
            assert_eq!(plan.robustness, best, "{plan:?}: exhaustive best {best}");
            Some(count)
        }
        (want, got) => panic!("starts {starts:?} goals {goals:?}: want {want:?}, got {got:?}"),
    }
}

/// A random graph of `n` configurations on one base face, written with labels.
fn random_graph(seed: u64, n: usize, p: f64) -> (tempfile::TempDir, Graph) {
    let mut rng = StdRng::seed_from_u64(seed);
    let configs = vec![ConfigRecord::zeroed(); n];
    let mut edges = Vec::new();
    for a in 0..n as u32 {
        for b in 0..n as u32 {
            if a != b && rng.gen_bool(p) {
                edges.push((a, b));
            }
        }
    }
    let meta = GraphMeta {
        object: ObjectMeta::of(&Polyhedron::bundled()),
        gripper: Gripper::bundled(),
        object_source: "test".into(),
        gripper_source: "test".into(),
        method: "test".into(),
        layers: 0,
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("random.graph");
    let data = GraphData {
        meta: &meta,
        configs: &configs,
        edges: &edges,
    };
    write_graph(&path, &data).expect("write");
    (dir, Graph::open(&path).expect("open"))
}

/// Margins from a few values, so that ties are common.
fn edge_margin(seed: u64) -> impl Fn(u32, u32) -> f64 {
    move |a: u32, b: u32| {
        let h = (a as u64 * 0x9e37_79b9 + b as u64 * 0x85eb_ca6b + seed).wrapping_mul(0xc2b2_ae35);
        [-1.0, 0.0, 0.5, 1.0, 2.0, 3.5][((h >> 17) % 6) as usize]
    }
}

#[test]
fn robust_plans_on_random_graphs_are_the_exhaustive_best() {
    let mut scored = 0;
    for seed in 0..16u64 {
        let n = 12 + 3 * (seed as usize % 5);
        let (_dir, graph) = random_graph(seed, n, 0.12 + 0.02 * (seed % 4) as f64);
        let margin = edge_margin(seed);
        let mut rng = StdRng::seed_from_u64(100 + seed);
        // With labels, then by search on the same planner (over the first round's marks).
        let mut planner = RobustPlanner::new(&graph);
        for labels in [true, false] {
            planner.set_use_labels(labels);
            for a in 0..n as u32 {
                for b in 0..n as u32 {
                    let start = [Start {
                        id: a,
                        margin: f64::INFINITY,
                    }];
                    if let Some(c) = check_plan(&graph, &mut planner, &start, &[b], &margin) {
                        scored += c;
                        let bfs = plan_bfs_reference(&graph, a, b).expect("reachable");
                        assert_eq!(
                            planner.plan_with(&start, &[b], &margin).map(|p| p.steps()),
                            Ok(bfs.len() - 1)
                        );
                    }
                }
            }
            // Sets of starts with their own margins, and goal sets of several sizes.
            for _ in 0..300 {
                let starts: Vec<Start> = (0..rng.gen_range(1..5))
                    .map(|_| Start {
                        id: rng.gen_range(0..n as u32),
                        margin: [0.2, 1.0, 3.0, f64::INFINITY][rng.gen_range(0..4)],
                    })
                    .collect();
                let goals: Vec<u32> = (0..rng.gen_range(1..8))
                    .map(|_| rng.gen_range(0..n as u32))
                    .collect();
                check_plan(&graph, &mut planner, &starts, &goals, &margin);
            }
        }
    }
    assert!(scored > 5000, "only {scored} shortest plans scored");
}

#[test]
fn robust_plans_on_the_small_real_graph() {
    let f = small_graph();
    let g = &f.graph;
    let margin = |a: u32, b: u32| f.index.margin_of_step(a, b).expect("same base face");
    let mut planner = RobustPlanner::new(g);
    let mut rng = StdRng::seed_from_u64(7);
    let n = g.len() as u32;
    let mut found = 0;
    for _ in 0..400 {
        let a = rng.gen_range(0..n);
        // Half of the goals a few steps away, so that plans exist.
        let mut b = rng.gen_range(0..n);
        if found % 2 == 0 {
            let mut v = a;
            for _ in 0..rng.gen_range(1..5) {
                let s = g.successors(v);
                if s.is_empty() {
                    break;
                }
                v = s[rng.gen_range(0..s.len())];
            }
            b = v;
        }
        let start = [Start {
            id: a,
            margin: f64::INFINITY,
        }];
        planner.set_use_labels(found % 3 != 0);
        if check_plan(g, &mut planner, &start, &[b], &margin).is_some() {
            found += 1;
            let p = planner.plan(a, b, &f.index).expect("a plan");
            assert_eq!(
                p.robustness,
                planner
                    .plan_with(&start, &[b], &margin)
                    .expect("a plan")
                    .robustness
            );
        }
    }
    assert!(found > 100, "only {found} plans");
    // From boxes: the captures are the starts, their margins the start margins.
    let configs = g.configs();
    for _ in 0..200 {
        let rec = &configs[rng.gen_range(0..configs.len())];
        let own = of_record(rec);
        let b = boxed(
            pose(
                own.base_face,
                own.x + rng.gen_range(-1.0..1.0),
                own.y,
                own.theta,
            ),
            0.3,
            0.3,
            0.02,
        );
        let goal = rng.gen_range(0..n);
        let starts: Vec<Start> = f
            .index
            .captures(&b)
            .iter()
            .map(|c| Start {
                id: c.id,
                margin: c.margin,
            })
            .collect();
        let got = planner.plan_from_box(&b, &[goal], &f.index);
        if starts.is_empty() {
            assert_eq!(got, Err(RobustError::NoStart));
            continue;
        }
        let want = exhaustive(g, &starts, &[goal], &margin);
        match (want, got) {
            (None, Err(RobustError::Unreachable(_))) => {}
            (Some((steps, best, _)), Ok(p)) => {
                assert_eq!((p.steps(), p.robustness), (steps, best));
                assert_eq!(Some(p.start_margin), f.index.box_margin(&b, p.path[0]));
            }
            (w, g) => panic!("box {b:?}: want {w:?}, got {g:?}"),
        }
    }
}

#[test]
fn robust_plans_on_the_default_graph_are_shortest_and_no_less_robust() {
    let f = default_graph();
    let g = &f.graph;
    let mut searcher = Searcher::new(g);
    let mut planner = RobustPlanner::new(g);
    let mut rng = StdRng::seed_from_u64(8);
    let n = g.len() as u32;
    let mut found = 0;
    while found < 300 {
        let (a, b) = (rng.gen_range(0..n), rng.gen_range(0..n));
        let Ok(plain) = searcher.plan(a, b, None) else {
            assert!(planner.plan(a, b, &f.index).is_err());
            continue;
        };
        found += 1;
        let plain_robustness = plain
            .path
            .windows(2)
            .map(|w| f.index.margin_of_step(w[0], w[1]).expect("edge"))
            .fold(f64::INFINITY, f64::min);
        for labels in [true, false] {
            planner.set_use_labels(labels);
            let p = planner.plan(a, b, &f.index).expect("a plan");
            assert_eq!(p.steps(), plain.steps());
            assert!(p
                .path
                .windows(2)
                .all(|w| g.successors(w[0]).binary_search(&w[1]).is_ok()));
            assert!(
                p.robustness >= plain_robustness,
                "{p:?} vs the plain plan {plain:?}"
            );
        }
    }
}

#[test]
fn robust_plan_errors() {
    let f = small_graph();
    let g = &f.graph;
    let mut planner = RobustPlanner::new(g);
    let n = g.len() as u32;
    let one = |id| {
        [Start {
            id,
            margin: f64::INFINITY,
        }]
    };
    assert_eq!(
        planner.plan(n, 0, &f.index),
        Err(RobustError::UnknownConfig {
            id: n,
            len: n as usize
        })
    );
    assert_eq!(
        planner.plan_with(&one(0), &[n + 1], &f.index),
        Err(RobustError::UnknownConfig {
            id: n + 1,
            len: n as usize
        })
    );
    assert_eq!(
        planner.plan_with(&[], &[0], &f.index),
        Err(RobustError::NoStart)
    );
    assert_eq!(
        planner.plan_with(&one(0), &[], &f.index),
        Err(RobustError::NoGoal)
    );
    let configs = g.configs();
    let other = (0..n)
        .find(|&b| configs[b as usize].base_face != configs[0].base_face)
        .expect("two base faces");
    assert_eq!(
        planner.plan(0, other, &f.index),
        Err(RobustError::Unreachable(Unreachable::OtherBaseFace))
    );
    // Sets are refused for the same reasons, without a search.
    let two = [Start { id: 0, margin: 1.0 }, Start { id: 1, margin: 2.0 }];
    assert_eq!(configs[1].base_face, configs[0].base_face);
    assert_eq!(
        planner.plan_with(&two, &[other, other + 1], &f.index),
        Err(RobustError::Unreachable(Unreachable::OtherBaseFace))
    );
    let far = boxed(pose(0, 900.0, 900.0, 0.0), 0.1, 0.1, 0.01);
    assert_eq!(
        planner.plan_from_box(&far, &[0], &f.index),
        Err(RobustError::NoStart)
    );
    // No steps: the start is a goal.
    let p = planner.plan(4, 4, &f.index).expect("no steps");
    assert_eq!((p.path.clone(), p.robustness), (vec![4], f64::INFINITY));
}

#[test]
fn grids_beyond_32_bit_cells_are_refused() {
    let f = small_graph();
    let dir = tempfile::tempdir().expect("tempdir");
    // The small graph's records use a 3x3 corner of any grid; a 1-wide grid makes its
    // records unreadable (cells off the grid), which is another error than the grid's.
    for (grid, refused) in [
        ([2, 1 << 31], true),
        ([1, (1 << 31) + 5], true),
        ([1 << 16, 1 << 16], true),
        ([1, (1 << 31) - 1], false),
        ([3, 1 << 30], false),
    ] {
        let mut meta = f.built.meta.clone();
        meta.gripper.grid = grid;
        let path = dir.path().join("grid.graph");
        let data = GraphData {
            meta: &meta,
            configs: &f.built.enumeration.configs,
            edges: &f.built.edges,
        };
        write_graph(&path, &data).expect("write");
        let got = CaptureIndex::new(&Graph::open(&path).expect("open"));
        match got {
            Err(e @ CaptureError::GridTooLarge { grid: g }) => {
                assert!(refused, "{grid:?} refused");
                assert_eq!(g, grid);
                let text = e.to_string();
                assert!(text.contains(&format!("{}x{}", grid[0], grid[1])), "{text}");
            }
            _ => assert!(!refused, "{grid:?} not refused for its grid"),
        }
    }
}
