//! Independent reference implementations for the tests: everything here works on the
//! transformed mesh in gripper coordinates, with none of planner-core's base-frame algebra.
//!
//! Conditions are written as `!(x > tolerance)` on purpose: a NaN fails them.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use planner_core::dominance::{edge_sites, EdgeSite};
use planner_core::pipeline::{build, Built, EdgeMethod, Quiet};
use planner_core::{Gripper, Polyhedron};
use rand::Rng;
use std::collections::BTreeMap;
use std::sync::OnceLock;

/// The default graph: the bundled tetrahedron on the bundled 5x5 gripper, edges by
/// dominance, with the edge sites the brute force works on.
pub struct DefaultGraph {
    pub built: Built,
    pub sites: Vec<EdgeSite>,
}

/// [`DefaultGraph`], built once per test binary (by the first test that asks; the others
/// wait for it), about 0.3 s.
pub fn default_graph() -> &'static DefaultGraph {
    static G: OnceLock<DefaultGraph> = OnceLock::new();
    G.get_or_init(|| {
        let gripper = Gripper::bundled();
        let built = build(
            &Polyhedron::bundled(),
            &gripper,
            ("bundled", "bundled"),
            EdgeMethod::Dominance,
            &Quiet,
        );
        let sites = edge_sites(&built.enumeration, &gripper);
        DefaultGraph { built, sites }
    })
}

/// A configuration's identity: base face and the sorted (face, q, r, k) contacts.
pub type Key = (u32, [[u32; 4]; 3]);

/// A configuration found by the brute-force enumerator.
#[derive(Clone, Debug)]
pub struct Found {
    pub jaw: f64,
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

/// The rotation of a pose at angle θ on base face `f`, the model's convention: the base
/// face's outward normal to -z, its first edge at angle θ.
pub fn pose_rotation(poly: &Polyhedron, f: usize, theta: f64) -> Matrix3<f64> {
    let face = &poly.faces()[f];
    let v0 = poly.vertices()[face.loop_[0]];
    let v1 = poly.vertices()[face.loop_[1]];
    let w = -face.normal;
    let u = (v1 - v0).normalize();
    let v = w.cross(&u);
    let rb = Matrix3::from_rows(&[u.transpose(), v.transpose(), w.transpose()]);
    *Rotation3::from_axis_angle(&Vector3::z_axis(), theta).matrix() * rb
}

/// Area centroid of a face polygon (fan triangulation), mesh coordinates.
pub fn centroid(poly: &Polyhedron, f: usize) -> Point3<f64> {
    let pts: Vec<Point3<f64>> = poly.face_points(f).collect();
    let mut acc = Vector3::zeros();
    let mut area = 0.0;
    for i in 1..pts.len() - 1 {
        let a = (pts[i] - pts[0]).cross(&(pts[i + 1] - pts[0])).norm() / 2.0;
        acc += a * (pts[0].coords + pts[i].coords + pts[i + 1].coords) / 3.0;
        area += a;
    }
    Point3::from(acc / area)
}

/// Smallest distance of `p` (on the plane of face `f`, mesh coordinates) inside the
/// polygon's edges; negative outside.
pub fn polygon_margin(poly: &Polyhedron, f: usize, p: &Point3<f64>) -> f64 {
    let face = &poly.faces()[f];
    let pts: Vec<Point3<f64>> = poly.face_points(f).collect();
    let mut m = f64::INFINITY;
    for i in 0..pts.len() {
        let a = pts[i];
        let b = pts[(i + 1) % pts.len()];
        let inward = face.normal.cross(&(b - a)).normalize();
        m = m.min(inward.dot(&(p - a)));
    }
    m
}

/// A rigid placement of the mesh in the gripper: p_g = r p_mesh + t.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
}

impl Placement {
    /// The placement on base face `f` at (θ, tx, ty): the face on z = 0.
    pub fn on_base(poly: &Polyhedron, f: usize, theta: f64, tx: f64, ty: f64) -> Placement {
        let r = pose_rotation(poly, f, theta);
        let face = &poly.faces()[f];
        Placement {
            r,
            t: Vector3::new(tx, ty, face.offset),
        }
    }

    pub fn to_mesh(self, p: &Vector3<f64>) -> Point3<f64> {
        Point3::from(self.r.transpose() * (p - self.t))
    }

    pub fn to_gripper(self, p: &Point3<f64>) -> Vector3<f64> {
        self.r * p.coords + self.t
    }
}

/// Solve the three contact equations (pin i on the grown plane of face i) for
/// (tx, ty, δ) at orientation θ.
pub fn solve_contacts(
    poly: &Polyhedron,
    g: &Gripper,
    base: usize,
    faces: &[usize; 3],
    cells: &[[i64; 2]; 3],
    k: &[i64; 3],
    theta: f64,
) -> Option<(f64, f64, f64)> {
    let r = pose_rotation(poly, base, theta);
    let tz = poly.faces()[base].offset;
    let mut m = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for i in 0..3 {
        let face = &poly.faces()[faces[i]];
        let n = r * face.normal;
        let (x, y) = g.pin_xy(cells[i][0], cells[i][1]);
        // n·(c - T) = o + ρ with c = (x, y, δ - k h), T = (tx, ty, tz).
        m[(i, 0)] = -n.x;
        m[(i, 1)] = -n.y;
        m[(i, 2)] = n.z;
        rhs[i] = face.offset + g.pin_radius - n.x * x - n.y * y
            + n.z * (k[i] as f64 * g.height_step + tz);
    }
    let s = m.lu().solve(&rhs)?;
    Some((s.x, s.y, s.z))
}

/// z-moment of unit-weighted pin forces (weights from force balance) at θ; its roots are
/// the equilibrium orientations.
fn moment_z(
    poly: &Polyhedron,
    g: &Gripper,
    base: usize,
    faces: &[usize; 3],
    cells: &[[i64; 2]; 3],
    mu: &[f64; 3],
    theta: f64,
) -> f64 {
    let r = pose_rotation(poly, base, theta);
    let mut tz = 0.0;
    for i in 0..3 {
        let f = -(r * poly.faces()[faces[i]].normal) * mu[i];
        let (x, y) = g.pin_xy(cells[i][0], cells[i][1]);
        tz += x * f.y - y * f.x;
    }
    tz
}

/// Pin force weights: Σ μ_i (-N_i) + (-N_base)·... in mesh coordinates: the plate pushes
/// along -N_base, pins along -N_i, and the sum vanishes.
pub fn force_weights(poly: &Polyhedron, base: usize, faces: &[usize; 3]) -> Option<[f64; 3]> {
    let n = |f: usize| poly.faces()[f].normal;
    let m = Matrix3::from_columns(&[n(faces[0]), n(faces[1]), n(faces[2])]);
    let mu = m.lu().solve(&(-n(base)))?;
    Some([mu.x, mu.y, mu.z])
}

/// Every check of model.md on one candidate, directly in 3D. Returns the pose if the
/// candidate is an immobilizing configuration *at these extensions* (canonical or not).
pub fn check_candidate(
    poly: &Polyhedron,
    g: &Gripper,
    base: usize,
    faces: &[usize; 3],
    cells: &[[i64; 2]; 3],
    k: &[i64; 3],
    theta: f64,
) -> Option<Found> {
    check_candidate_rules(poly, g, base, faces, cells, k, theta, Plate::Solid)
}

/// Whether the bottom plate stops the pins (model.md today) or, as before the rule, a
/// tip may reach below it (kept to show what the rule removes).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Plate {
    /// Every tip centre at z >= ρ (within τ).
    Solid,
    /// No condition on the tip heights.
    Ignored,
}

/// [`check_candidate`] with a choice of the bottom-plate rule.
#[allow(clippy::too_many_arguments)]
pub fn check_candidate_rules(
    poly: &Polyhedron,
    g: &Gripper,
    base: usize,
    faces: &[usize; 3],
    cells: &[[i64; 2]; 3],
    k: &[i64; 3],
    theta: f64,
    plate: Plate,
) -> Option<Found> {
    let tau = poly.tolerance();
    let (tx, ty, jaw) = solve_contacts(poly, g, base, faces, cells, k, theta)?;
    if k.iter().any(|&ki| ki < 0 || ki > g.max_extension as i64)
        || jaw < g.jaw_min
        || jaw > g.jaw_max
    {
        return None;
    }
    let pl = Placement::on_base(poly, base, theta, tx, ty);
    // Clearance: the highest point below the retracted pins' tips.
    let top = poly
        .vertices()
        .iter()
        .map(|p| pl.to_gripper(p).z)
        .fold(f64::MIN, f64::max);
    if !(jaw - g.pin_radius - top > tau) {
        return None;
    }
    // Feet inside the faces.
    let mut centres = [Vector3::zeros(); 3];
    for i in 0..3 {
        let (x, y) = g.pin_xy(cells[i][0], cells[i][1]);
        let c = Vector3::new(x, y, jaw - k[i] as f64 * g.height_step);
        // No pin reaches into the bottom plate: the tip sphere stays above z = 0.
        if plate == Plate::Solid && c.z < g.pin_radius - tau {
            return None;
        }
        centres[i] = c;
        let n = poly.faces()[faces[i]].normal;
        let p = pl.to_mesh(&c);
        let foot = p - g.pin_radius * n;
        if !(polygon_margin(poly, faces[i], &foot) > tau) {
            return None;
        }
    }
    // Equilibrium: forces in the gripper frame, base reaction +z with weight 1.
    let fr = |f: usize| -(pl.r * poly.faces()[f].normal);
    let m = Matrix3::from_columns(&[fr(faces[0]), fr(faces[1]), fr(faces[2])]);
    let mu = m.lu().solve(&(-Vector3::z()))?;
    if mu.iter().any(|&x| !(x > 1e-9)) {
        return None;
    }
    let mut moment = Vector3::zeros();
    for i in 0..3 {
        moment += centres[i].cross(&(fr(faces[i]) * mu[i]));
    }
    // b × e_z = (b_y, -b_x, 0) must cancel the pins' moment.
    let (bx, by) = (moment.y, -moment.x);
    assert!(
        moment.z.abs() < 1e-6 * poly.size(),
        "not an equilibrium orientation"
    );
    let b_mesh = pl.to_mesh(&Vector3::new(bx, by, 0.0));
    if !(polygon_margin(poly, base, &b_mesh) > tau) {
        return None;
    }
    let c = pl.to_gripper(&centroid(poly, base));
    Some(Found {
        jaw,
        x: c.x,
        y: c.y,
        theta,
    })
}

/// The immobilizing equilibrium orientation for pins at `cells` on `faces`, if any: the
/// root of the z-moment at which the contact jaw (from the linear contact solve) is a
/// strict local minimum.
pub fn immobilizing_theta(
    poly: &Polyhedron,
    g: &Gripper,
    base: usize,
    faces: &[usize; 3],
    cells: &[[i64; 2]; 3],
) -> Option<f64> {
    let mu = force_weights(poly, base, faces)?;
    let a = moment_z(poly, g, base, faces, cells, &mu, 0.0);
    let b = moment_z(
        poly,
        g,
        base,
        faces,
        cells,
        &mu,
        std::f64::consts::FRAC_PI_2,
    );
    if a.hypot(b) < 1e-12 {
        return None;
    }
    // a cos θ + b sin θ = 0.
    let root = (-a).atan2(b);
    let k = [10, 10, 10];
    for theta in [root, root + std::f64::consts::PI] {
        let theta = planner_core::pose::wrap_angle(theta);
        let d = |th: f64| solve_contacts(poly, g, base, faces, cells, &k, th).map(|s| s.2);
        let (Some(d0), Some(dm), Some(dp)) = (d(theta), d(theta - 1e-3), d(theta + 1e-3)) else {
            continue;
        };
        let eps = 1e-9 * poly.size();
        if dm - d0 > eps && dp - d0 > eps {
            return Some(theta);
        }
    }
    None
}

/// Brute force: every base face, every face triple, every assignment of distinct cells,
/// every extension triple, checked directly; canonical heights by checking k - 1.
pub fn brute_enumerate(poly: &Polyhedron, g: &Gripper) -> BTreeMap<Key, Found> {
    let mut out = BTreeMap::new();
    let nf = poly.faces().len();
    let cells: Vec<[i64; 2]> = (0..g.grid[0] as i64)
        .flat_map(|q| (0..g.grid[1] as i64).map(move |r| [q, r]))
        .collect();
    let kmax = g.max_extension as i64;
    for base in 0..nf {
        let nb = poly.faces()[base].normal;
        for f1 in 0..nf {
            for f2 in f1 + 1..nf {
                for f3 in f2 + 1..nf {
                    let faces = [f1, f2, f3];
                    if faces.contains(&base) {
                        continue;
                    }
                    if faces
                        .iter()
                        .any(|&f| !(nb.dot(&poly.faces()[f].normal) < -1e-9))
                    {
                        continue;
                    }
                    match force_weights(poly, base, &faces) {
                        Some(mu) if mu.iter().all(|&m| m > 1e-9) => {}
                        _ => continue,
                    }
                    for c1 in &cells {
                        for c2 in &cells {
                            for c3 in &cells {
                                if c1 == c2 || c1 == c3 || c2 == c3 {
                                    continue;
                                }
                                let cs = [*c1, *c2, *c3];
                                let Some(theta) = immobilizing_theta(poly, g, base, &faces, &cs)
                                else {
                                    continue;
                                };
                                for k1 in 0..=kmax {
                                    for k2 in 0..=kmax {
                                        for k3 in 0..=kmax {
                                            let k = [k1, k2, k3];
                                            let Some(found) = check_candidate(
                                                poly, g, base, &faces, &cs, &k, theta,
                                            ) else {
                                                continue;
                                            };
                                            if is_lowerable(poly, g, base, &faces, &cs, &k, theta) {
                                                continue;
                                            }
                                            let key: Key = (
                                                base as u32,
                                                std::array::from_fn(|i| {
                                                    [
                                                        faces[i] as u32,
                                                        cs[i][0] as u32,
                                                        cs[i][1] as u32,
                                                        k[i] as u32,
                                                    ]
                                                }),
                                            );
                                            out.insert(key, found);
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    out
}

/// Whether all extensions one step lower still give clearance and jaw_min (then `k` is not
/// canonical).
fn is_lowerable(
    poly: &Polyhedron,
    g: &Gripper,
    base: usize,
    faces: &[usize; 3],
    cells: &[[i64; 2]; 3],
    k: &[i64; 3],
    theta: f64,
) -> bool {
    let lower = k.map(|x| x - 1);
    if lower.iter().any(|&x| x < 0) {
        return false;
    }
    let Some((tx, ty, jaw)) = solve_contacts(poly, g, base, faces, cells, &lower, theta) else {
        return false;
    };
    let pl = Placement::on_base(poly, base, theta, tx, ty);
    let top = poly
        .vertices()
        .iter()
        .map(|p| pl.to_gripper(p).z)
        .fold(f64::MIN, f64::max);
    jaw - g.pin_radius - top > poly.tolerance() && jaw >= g.jaw_min
}

/// Build a gripper for tests.
pub fn gripper(grid: u32, pitch: f64, max_extension: u32) -> Gripper {
    Gripper {
        grid: [grid, grid],
        pitch,
        pin_radius: 1.0,
        height_step: 4.0,
        max_extension,
        jaw_min: 0.0,
        jaw_max: 100.0,
        jaw_speed: 20.0,
        pin_speed: 10.0,
        approach_speed: 2.0,
    }
}

/// The convex hull of random points near a sphere of `radius`, faces found by brute force
/// over triples (points in general position).
pub fn random_hull(rng: &mut rand::rngs::StdRng, n: usize, radius: f64) -> Option<Polyhedron> {
    let pts: Vec<Point3<f64>> = (0..n)
        .map(|_| {
            let v = Vector3::new(
                rng.gen::<f64>() - 0.5,
                rng.gen::<f64>() - 0.5,
                rng.gen::<f64>() - 0.5,
            );
            Point3::from(v.normalize() * radius * rng.gen_range(0.8..1.0))
        })
        .collect();
    let mut tris = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let nrm = (pts[j] - pts[i]).cross(&(pts[k] - pts[i]));
                let side: Vec<f64> = pts.iter().map(|p| nrm.dot(&(p - pts[i]))).collect();
                let eps = 1e-9 * nrm.norm();
                if side.iter().all(|&s| s <= eps) {
                    tris.push(vec![i, j, k]);
                } else if side.iter().all(|&s| s >= -eps) {
                    tris.push(vec![i, k, j]);
                }
            }
        }
    }
    Polyhedron::from_polygons(pts, tris, "hull").ok()
}
