//! Contact between pins and faces, and the contact sinusoid (§2.1–§2.3).
//!
//! Everything here is expressed in the *base frame* of a resting face: origin at the base
//! face's area centroid, `w` along the base face's inward normal, `u` along the base face's
//! first edge. The gripper sees the base frame rotated by θ about z and translated by
//! (x, y): `p_gripper = Rz(θ) p_base + (x, y, 0)`, which is the pose convention of
//! `model.md`.
//!
//! For a pin at gripper position `P = (X, Y)`, extension `k`, jaw `δ`, touching face `i`
//! with outward normal `m = (mh ĥ, mz)` (ĥ a unit horizontal vector) and offset `o`, the pin
//! is free of the face's grown plane exactly when
//!
//! ```text
//! g(t, θ, δ) = (P - t) · Rz(θ) ĥ + d δ - e >= 0,   d = mz / mh,  e = (mz k h + o + ρ) / mh
//! ```
//!
//! (the paper's `C_i` with `α_i = Arg ĥ + π`). With force weights `w_i = μ_i mh_i`
//! (`Σ μ_i m_i = e_z`) the combination `Σ w_i g_i` does not depend on `t` and equals
//! `δ + F(θ) - B`, with `F(θ) = A cos(θ - θ0)`: the contact sinusoid. Its minimum
//! δ0 = B - A at θ0 is the immobilizing configuration.

use crate::mesh::Polyhedron;
use crate::Gripper;
use nalgebra::{Matrix2, Matrix3, Point3, Rotation3, Vector2, Vector3};

/// Below this, a unit-normal component counts as zero (faces vertical or horizontal).
pub const NORMAL_EPS: f64 = 1e-9;

/// A half-plane of a face polygon, in the base frame: a point `p` of the face's plane is
/// inside (with margin `s`) when `normal · p - offset >= s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeConstraint {
    /// Unit vector in the face's plane, orthogonal to the edge, pointing into the face.
    pub normal: Vector3<f64>,
    /// `normal · a` for the edge's points `a`.
    pub offset: f64,
}

impl EdgeConstraint {
    /// Signed distance of `p` (a point of the face's plane) from the edge, positive inside.
    pub fn margin(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) - self.offset
    }
}

/// A face of the object expressed in the base frame of a resting face.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceInBase {
    /// The face's number in the polyhedron.
    pub index: usize,
    /// Outward unit normal, base frame.
    pub normal: Vector3<f64>,
    /// `normal · p` for the face's points, base frame.
    pub offset: f64,
    /// Length of the normal's horizontal part (`mh`).
    pub mh: f64,
    /// Unit horizontal direction of the outward normal (`ĥ`); zero if the face is
    /// horizontal.
    pub horiz: Vector2<f64>,
    /// The polygon's edges as inward half-planes.
    pub edges: Vec<EdgeConstraint>,
}

impl FaceInBase {
    /// `mz`, the vertical part of the outward normal (> 0: the face looks up).
    pub fn mz(&self) -> f64 {
        self.normal.z
    }

    /// Slope term `d = mz / mh` of the contact line.
    pub fn d(&self) -> f64 {
        self.normal.z / self.mh
    }

    /// Offset term `e = (mz k h + o + ρ) / mh` of the contact line for extension `k`.
    pub fn e(&self, k: f64, gripper: &Gripper) -> f64 {
        (self.normal.z * k * gripper.height_step + self.offset + gripper.pin_radius) / self.mh
    }

    /// Smallest margin of `p` (a point of the face's plane) over the polygon's edges.
    pub fn inside_margin(&self, p: &Vector3<f64>) -> f64 {
        self.edges
            .iter()
            .map(|e| e.margin(p))
            .fold(f64::INFINITY, f64::min)
    }
}

/// The object seen resting on one of its faces.
#[derive(Clone, Debug)]
pub struct BaseFrame {
    /// The resting face.
    pub base_face: usize,
    /// Mesh → base frame rotation: `p_base = rotation (p_mesh - origin)`.
    pub rotation: Matrix3<f64>,
    /// The base face's area centroid, mesh coordinates.
    pub origin: Point3<f64>,
    /// Every face of the object, base frame, indexed by face number.
    pub faces: Vec<FaceInBase>,
    /// Height of the object's highest point above the bottom plate.
    pub height: f64,
}

impl BaseFrame {
    /// The base frame of `poly` resting on face `base_face`.
    pub fn new(poly: &Polyhedron, base_face: usize) -> BaseFrame {
        let face = &poly.faces()[base_face];
        let v0 = poly.vertices()[face.loop_[0]];
        let v1 = poly.vertices()[face.loop_[1]];
        let w = -face.normal;
        let u = (v1 - v0).normalize();
        let v = w.cross(&u);
        let rotation = Matrix3::from_rows(&[u.transpose(), v.transpose(), w.transpose()]);
        let origin = poly.face_centroid(base_face);
        let to_base = |p: &Point3<f64>| rotation * (p - origin);
        let faces = (0..poly.faces().len())
            .map(|f| {
                let pf = &poly.faces()[f];
                let normal = rotation * pf.normal;
                let corners: Vec<Vector3<f64>> = pf
                    .loop_
                    .iter()
                    .map(|&i| to_base(&poly.vertices()[i]))
                    .collect();
                let offset =
                    corners.iter().map(|c| normal.dot(c)).sum::<f64>() / corners.len() as f64;
                let edges = (0..corners.len())
                    .map(|i| {
                        let a = corners[i];
                        let b = corners[(i + 1) % corners.len()];
                        let n = normal.cross(&(b - a)).normalize();
                        EdgeConstraint {
                            normal: n,
                            offset: n.dot(&a),
                        }
                    })
                    .collect();
                let mh = normal.xy().norm();
                let horiz = if mh > NORMAL_EPS {
                    normal.xy() / mh
                } else {
                    Vector2::zeros()
                };
                FaceInBase {
                    index: f,
                    normal,
                    offset,
                    mh,
                    horiz,
                    edges,
                }
            })
            .collect();
        let height = poly
            .vertices()
            .iter()
            .map(|p| to_base(p).z)
            .fold(f64::NEG_INFINITY, f64::max);
        BaseFrame {
            base_face,
            rotation,
            origin,
            faces,
            height,
        }
    }

    /// The pose (rotation, translation) for base-frame placement (x, y, θ):
    /// `p_gripper = R p_mesh + t`.
    pub fn pose(&self, x: f64, y: f64, theta: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let rz = *Rotation3::from_axis_angle(&Vector3::z_axis(), theta).matrix();
        let r = rz * self.rotation;
        let t = Vector3::new(x, y, 0.0) - r * self.origin.coords;
        (r, t)
    }
}

/// Rotate a horizontal vector by θ.
pub fn rot2(v: &Vector2<f64>, cos: f64, sin: f64) -> Vector2<f64> {
    Vector2::new(cos * v.x - sin * v.y, sin * v.x + cos * v.y)
}

/// `perp(v)`: `v` turned by +90°.
pub fn perp(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// Three faces that could hold the object on a base face: the force-closure part of §2.2,
/// which depends on the faces alone.
#[derive(Clone, Debug)]
pub struct FaceTriple {
    /// Face numbers, increasing.
    pub faces: [usize; 3],
    /// Force weights with `Σ μ_i m_i = e_z` (all > 0).
    pub mu: [f64; 3],
    /// `w_i = μ_i mh_i`: the weights that cancel `t` in `Σ w_i g_i`.
    pub w: [f64; 3],
}

impl FaceTriple {
    /// The triple `faces` of `frame` if its faces look up, are not horizontal, and their
    /// normals and the base's positively span space (`μ_i > eps`); else `None`.
    pub fn new(frame: &BaseFrame, faces: [usize; 3]) -> Option<FaceTriple> {
        let f = faces.map(|i| &frame.faces[i]);
        if f.iter()
            .any(|fi| fi.mz() <= NORMAL_EPS || fi.mh <= NORMAL_EPS)
        {
            return None;
        }
        let m = Matrix3::from_columns(&[f[0].normal, f[1].normal, f[2].normal]);
        let mu = m.lu().solve(&Vector3::z())?;
        if mu.iter().any(|&x| !(x > NORMAL_EPS) || !x.is_finite()) {
            return None;
        }
        let mu = [mu.x, mu.y, mu.z];
        let w = [mu[0] * f[0].mh, mu[1] * f[1].mh, mu[2] * f[2].mh];
        Some(FaceTriple { faces, mu, w })
    }

    /// The contact sinusoid's amplitude and phase for pins at horizontal gripper positions
    /// `pins`: `F(θ) = Σ w_i P_i · Rz(θ) ĥ_i = A cos(θ - θ0)`. Returns `(A, θ0)`.
    ///
    /// Shifting all pins together leaves it unchanged (`Σ w_i ĥ_i = 0`), so θ0 is a
    /// property of the prototype.
    pub fn sinusoid(&self, frame: &BaseFrame, pins: &[Vector2<f64>; 3]) -> (f64, f64) {
        let (mut c, mut s) = (0.0, 0.0);
        for ((&face, &w), pin) in self.faces.iter().zip(&self.w).zip(pins) {
            let h = frame.faces[face].horiz;
            c += w * pin.dot(&h);
            s += w * pin.dot(&perp(&h));
        }
        (c.hypot(s), s.atan2(c))
    }

    /// `B = Σ w_i e_i` for extensions `k`.
    pub fn b(&self, frame: &BaseFrame, k: &[f64; 3], gripper: &Gripper) -> f64 {
        (0..3)
            .map(|i| self.w[i] * frame.faces[self.faces[i]].e(k[i], gripper))
            .sum()
    }
}

/// The contact-line terms of one pin of a configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinLine {
    /// Gripper (x, y) of the pin.
    pub p: Vector2<f64>,
    /// Horizontal direction of its face's outward normal, base frame.
    pub horiz: Vector2<f64>,
    /// `d` of its face.
    pub d: f64,
    /// `e` of its face at its extension.
    pub e: f64,
}

impl PinLine {
    /// The line's right-hand side at (δ, θ): `s = P · u + d δ - e`, so that the pin is free
    /// when `t · u <= s`, `u = Rz(θ) ĥ`.
    pub fn rhs(&self, u: &Vector2<f64>, delta: f64) -> f64 {
        self.p.dot(u) + self.d * delta - self.e
    }
}

/// The three contact lines of a configuration.
pub fn pin_lines(
    frame: &BaseFrame,
    faces: &[usize; 3],
    pins: &[Vector2<f64>; 3],
    k: &[f64; 3],
    gripper: &Gripper,
) -> [PinLine; 3] {
    std::array::from_fn(|i| {
        let f = &frame.faces[faces[i]];
        PinLine {
            p: pins[i],
            horiz: f.horiz,
            d: f.d(),
            e: f.e(k[i], gripper),
        }
    })
}

/// The point where all three lines meet at (δ, θ) in the least-squares sense (exact when
/// `(δ, θ)` is on the contact sinusoid).
pub fn meeting_point(lines: &[PinLine; 3], theta: f64, delta: f64) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    let mut m = Matrix2::zeros();
    let mut rhs = Vector2::zeros();
    for l in lines {
        let u = rot2(&l.horiz, c, s);
        m += u * u.transpose();
        rhs += u * l.rhs(&u, delta);
    }
    // The u_i positively span the plane, so m is positive definite.
    m.try_inverse()
        .map(|inv| inv * rhs)
        .unwrap_or_else(Vector2::zeros)
}

/// The intersection of lines `i` and `j` at (δ, θ): a vertex of T(δ, θ).
pub fn line_intersection(a: &PinLine, b: &PinLine, theta: f64, delta: f64) -> Option<Vector2<f64>> {
    let (s, c) = theta.sin_cos();
    let ua = rot2(&a.horiz, c, s);
    let ub = rot2(&b.horiz, c, s);
    let m = Matrix2::new(ua.x, ua.y, ub.x, ub.y);
    m.try_inverse()
        .map(|inv| inv * Vector2::new(a.rhs(&ua, delta), b.rhs(&ub, delta)))
}

/// Position in the base frame of a pin tip centre at gripper (p, z) with the object at
/// (t, θ).
pub fn pin_in_base(p: &Vector2<f64>, z: f64, t: &Vector2<f64>, theta: f64) -> Vector3<f64> {
    let (s, c) = theta.sin_cos();
    let r = rot2(&(p - t), c, -s);
    Vector3::new(r.x, r.y, z)
}
