//! The margin of a pose, and of a box of poses, for one configuration, in closed form.
//!
//! [`ConfigGeometry`] holds what the margin depends on (the three [`PinPlane`]s and b's
//! orientation); see the [module above](super) for the formula
//! `d_i(p) = (Rz(θ − θ_b) w_i) · (P_i − (x, y, 0)) + e_i`.
//!
//! ## The margin of a box, exactly
//!
//! Write `φ = θ − θ_b`, `w_i = (a, b, w_z)` and `D = (P_x − x, P_y − y)`. Then
//! `Rz(φ) w_i`'s horizontal part is `u(φ) = cos φ (a, b) + sin φ (−b, a)` and
//!
//! ```text
//! d_i(x, y, θ) − ρ = K + u(φ) · D,   K = w_z P_z + e_i − ρ
//! ```
//!
//! For a fixed θ this is linear in (x, y), so over the rectangle `|x' − x| <= dx`,
//! `|y' − y| <= dy` its least value is the centre's less `|u_x| dx + |u_y| dy`, reached at
//! one of the four corners. As θ sweeps `[θ − dθ, θ + dθ]` that least value is piecewise
//! sinusoidal, with breaks where `u_x` or `u_y` changes sign — and on each piece it is the
//! value at the one corner whose signs match. So it is the lower envelope of the four
//! corner sinusoids
//!
//! ```text
//! f_σ(φ) = K + α_σ cos φ + β_σ sin φ,   α_σ = (a, b) · D_σ,  β_σ = (−b, a) · D_σ
//! ```
//!
//! (`D_σ` the corner's `D`), and the least value of an envelope over an interval is the
//! least of its members' least values over it: no break needs locating. The least value
//! of one sinusoid over an interval is that of its ends or, when its minimum `K − R`
//! (`R = hypot(α, β)`) falls inside, `K − R`. The interval is cut into pieces no longer
//! than π/2; on a piece shorter than π the derivative `−α sin φ + β cos φ` vanishes at
//! most once, so the minimum is inside exactly when the derivative is `<= 0` at the
//! piece's start and `>= 0` at its end. A box with `dθ >= π` holds every orientation and
//! the minimum is `K − R` outright. The box's margin is the least of this over the three
//! pins. Nothing is sampled; the cost is a few dozen multiplications per pin.

use crate::mesh::Polyhedron;
use crate::pose::{wrap_angle, Pose};
use crate::Gripper;
use nalgebra::{Matrix3, Point3, Vector3};
use schemas::ConfigRecord;
use std::f64::consts::{FRAC_PI_2, PI};

/// Why a [`PoseBox`] was refused.
#[derive(thiserror::Error, Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxError {
    /// A coordinate or an uncertainty is NaN or infinite.
    #[error("the pose box's {what} is not a finite number")]
    NotFinite {
        /// Which value.
        what: &'static str,
    },
    /// An uncertainty is negative.
    #[error("the pose box's {what} is negative; uncertainties are half-widths, >= 0")]
    Negative {
        /// Which value.
        what: &'static str,
    },
}

/// A pose with an uncertainty: every pose on the same base face with `|x' − x| <= dx`,
/// `|y' − y| <= dy` and `|wrap(θ' − θ)| <= dθ` (`model.md`, "Capture and robustness").
///
/// The centre's angle is kept wrapped to (−π, π] and `dθ` is capped at π, which already
/// holds every orientation; neither changes the set of poses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseBox {
    pose: Pose,
    dx: f64,
    dy: f64,
    dtheta: f64,
}

impl PoseBox {
    /// The box around `pose` with half-widths `dx`, `dy` (lengths) and `dtheta` (radians),
    /// all finite and >= 0.
    pub fn new(pose: Pose, dx: f64, dy: f64, dtheta: f64) -> Result<PoseBox, BoxError> {
        for (what, v) in [
            ("x", pose.x),
            ("y", pose.y),
            ("θ", pose.theta),
            ("dx", dx),
            ("dy", dy),
            ("dθ", dtheta),
        ] {
            if !v.is_finite() {
                return Err(BoxError::NotFinite { what });
            }
        }
        for (what, v) in [("dx", dx), ("dy", dy), ("dθ", dtheta)] {
            if v < 0.0 {
                return Err(BoxError::Negative { what });
            }
        }
        Ok(PoseBox {
            pose: Pose {
                theta: wrap_angle(pose.theta),
                ..pose
            },
            // +0.0 turns a -0.0 into 0, so that "no uncertainty" is one value.
            dx: dx + 0.0,
            dy: dy + 0.0,
            dtheta: dtheta.min(PI) + 0.0,
        })
    }

    /// The box of the one pose `pose` (no uncertainty).
    pub fn at(pose: Pose) -> Result<PoseBox, BoxError> {
        PoseBox::new(pose, 0.0, 0.0, 0.0)
    }

    /// The centre (its angle wrapped to (−π, π]).
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Half-width in x.
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// Half-width in y.
    pub fn dy(&self) -> f64 {
        self.dy
    }

    /// Half-width in θ, at most π.
    pub fn dtheta(&self) -> f64 {
        self.dtheta
    }

    /// Whether `p` is one of the box's poses (its base face, within every half-width,
    /// angles compared wrapped).
    pub fn contains(&self, p: &Pose) -> bool {
        p.base_face == self.pose.base_face
            && (p.x - self.pose.x).abs() <= self.dx
            && (p.y - self.pose.y).abs() <= self.dy
            && wrap_angle(p.theta - self.pose.theta).abs() <= self.dtheta
    }
}

/// One pin of a configuration as the margin sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinPlane {
    /// `w_i = R_b n_i`: the outward normal of the pin's face in the gripper frame, the
    /// object at the configuration's own pose.
    pub normal: Vector3<f64>,
    /// The tip centre in gripper coordinates with the jaw at δ'(b).
    pub tip: Vector3<f64>,
    /// `e_i − ρ = n_i · c − o_i − ρ`.
    pub offset: f64,
}

impl PinPlane {
    /// `w_z · z_tip + e − ρ`: the part of the pin's margin that no pose or shift of the
    /// tip in the plane changes.
    pub(crate) fn height_term(&self) -> f64 {
        self.normal.z * self.tip.z + self.offset
    }

    /// `[w_x, w_y, w_z · z_tip + e − ρ]`: all a margin reads of the pin but its tip's
    /// (x, y) ([`plane_point`]).
    pub(crate) fn plane(&self) -> [f64; 3] {
        [self.normal.x, self.normal.y, self.height_term()]
    }
}

/// What the margin of a pose for one configuration depends on: its base face, its
/// orientation θ_b and its three pins. See [`super`] for the formula.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfigGeometry {
    base_face: u32,
    theta: f64,
    cos: f64,
    sin: f64,
    pins: [PinPlane; 3],
}

/// Why a configuration record gives no [`ConfigGeometry`].
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum RecordError {
    /// It names a face the object does not have.
    #[error("it names face {face}, and the object has {faces}")]
    NoSuchFace {
        /// The face named.
        face: u32,
        /// The object's number of faces.
        faces: usize,
    },
    /// It puts a pin on a cell the gripper does not have.
    #[error("it puts a pin on cell ({q}, {r}) of a {}x{} grid", grid[0], grid[1])]
    NoSuchCell {
        /// The cell's q.
        q: u32,
        /// The cell's r.
        r: u32,
        /// The gripper's grid.
        grid: [u32; 2],
    },
    /// One of its numbers is NaN or infinite.
    #[error("its {field} is not a finite number")]
    NotFinite {
        /// Which field.
        field: &'static str,
    },
}

impl ConfigGeometry {
    /// A configuration resting on `base_face` at orientation `theta` with these pins.
    pub fn new(base_face: u32, theta: f64, pins: [PinPlane; 3]) -> ConfigGeometry {
        let (sin, cos) = theta.sin_cos();
        ConfigGeometry {
            base_face,
            theta,
            cos,
            sin,
            pins,
        }
    }

    /// The geometry of record `rec` for the object `poly` on `gripper`: `w_i` from the
    /// record's rotation, tips at the record's cells and extensions with the jaw at
    /// δ' = min(δ*, jaw_max).
    pub fn from_record(
        rec: &ConfigRecord,
        poly: &Polyhedron,
        gripper: &Gripper,
    ) -> Result<ConfigGeometry, RecordError> {
        let centroid = |f: usize| (f < poly.faces().len()).then(|| poly.face_centroid(f));
        ConfigGeometry::from_record_with(rec, poly, centroid, gripper)
    }

    /// [`Self::from_record`] with the base faces' centroids from `centroid` (the index
    /// computes them once per face).
    pub(crate) fn from_record_with(
        rec: &ConfigRecord,
        poly: &Polyhedron,
        centroid: impl Fn(usize) -> Option<Point3<f64>>,
        gripper: &Gripper,
    ) -> Result<ConfigGeometry, RecordError> {
        let faces = poly.faces();
        let face = |f: u32| {
            faces.get(f as usize).ok_or(RecordError::NoSuchFace {
                face: f,
                faces: faces.len(),
            })
        };
        face(rec.base_face)?;
        let finite = |field, ok: bool| {
            if ok {
                Ok(())
            } else {
                Err(RecordError::NotFinite { field })
            }
        };
        finite("theta", rec.theta.is_finite())?;
        finite(
            "rotation",
            rec.rotation.iter().flatten().all(|v| v.is_finite()),
        )?;
        // min(NaN, jaw_max) would be jaw_max: a NaN δ* must not pass for a capped one.
        finite("jaw_critical", !rec.jaw_critical.is_nan())?;
        let r = Matrix3::from_fn(|i, j| rec.rotation[i][j]);
        let c = centroid(rec.base_face as usize)
            .ok_or(RecordError::NoSuchFace {
                face: rec.base_face,
                faces: faces.len(),
            })?
            .coords;
        let usable = rec.jaw_usable(gripper.jaw_max);
        let mut pins = [PinPlane {
            normal: Vector3::zeros(),
            tip: Vector3::zeros(),
            offset: 0.0,
        }; 3];
        for (i, pin) in pins.iter_mut().enumerate() {
            let f = face(rec.faces[i])?;
            let [q, r_, k] = rec.pins[i];
            let (x, y) = gripper.pin_xy(i64::from(q), i64::from(r_));
            *pin = PinPlane {
                normal: r * f.normal,
                tip: Vector3::new(x, y, gripper.tip_height(usable, f64::from(k))),
                offset: f.normal.dot(&c) - f.offset - gripper.pin_radius,
            };
        }
        finite("pin geometry", pins.iter().all(|p| p.offset.is_finite()))?;
        Ok(ConfigGeometry::new(rec.base_face, rec.theta, pins))
    }

    /// The base face.
    pub fn base_face(&self) -> u32 {
        self.base_face
    }

    /// The orientation θ_b.
    pub fn theta(&self) -> f64 {
        self.theta
    }

    /// The three pins.
    pub fn pins(&self) -> &[PinPlane; 3] {
        &self.pins
    }

    /// Each pin's signed distance from its face's plane less ρ, the object at `pose`;
    /// `None` for a pose on another base face or with a coordinate that is not finite.
    pub fn pin_margins(&self, pose: &Pose) -> Option<[f64; 3]> {
        if pose.base_face != self.base_face
            || !(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite())
        {
            return None;
        }
        let (s, c) = pose.theta.sin_cos();
        let rel = self.relative(c, s);
        Some(
            self.pins
                .map(|p| pin_point(&p, rel, pose.x, pose.y, 0.0, 0.0)),
        )
    }

    /// The margin of `pose` for this configuration: the least of [`Self::pin_margins`];
    /// `>= 0` exactly when the pose lies in V_b(δ'(b)).
    pub fn margin(&self, pose: &Pose) -> Option<f64> {
        self.pin_margins(pose).map(|m| m[0].min(m[1]).min(m[2]))
    }

    /// The margin of the box: the least margin of its poses, in closed form (module
    /// documentation). `None` for a box on another base face.
    pub fn box_margin(&self, b: &PoseBox) -> Option<f64> {
        (b.pose.base_face == self.base_face)
            .then(|| self.box_margin_in(&Sweep::of(b).relative(self.cos, self.sin), b))
    }

    /// [`Self::box_margin`] with the box's orientations already seen from θ_b (shared by
    /// all shifts of one prototype).
    pub(crate) fn box_margin_in(&self, sweep: &Sweep, b: &PoseBox) -> f64 {
        let (x, y) = (b.pose.x, b.pose.y);
        let m = |p: &PinPlane| match sweep {
            Sweep::Point(c, s) => pin_point(p, (*c, *s), x, y, b.dx, b.dy),
            _ => pin_swept(p, sweep, x, y, b.dx, b.dy),
        };
        m(&self.pins[0]).min(m(&self.pins[1])).min(m(&self.pins[2]))
    }

    /// cos, sin of θ − θ_b from those of θ.
    fn relative(&self, c: f64, s: f64) -> (f64, f64) {
        rotate_back((c, s), self.cos, self.sin)
    }

    /// The same configuration with its pins' tips moved to these gripper (x, y) (a shift
    /// of the prototype; heights unchanged).
    pub(crate) fn with_tips_xy(&self, xy: [(f64, f64); 3]) -> ConfigGeometry {
        let mut g = *self;
        for (p, (x, y)) in g.pins.iter_mut().zip(xy) {
            p.tip.x = x;
            p.tip.y = y;
        }
        g
    }

    /// cos, sin of θ_b.
    pub(crate) fn cos_sin(&self) -> (f64, f64) {
        (self.cos, self.sin)
    }
}

/// cos, sin of `a − b` from those of `a` and `b`.
#[inline]
pub(crate) fn rotate_back((c, s): (f64, f64), cb: f64, sb: f64) -> (f64, f64) {
    (c * cb + s * sb, s * cb - c * sb)
}

/// Most cuts a sweep needs: four pieces of at most π/2 cover anything below 2π.
const MAX_CUTS: usize = 5;

/// The orientations of a box, as cos and sin of the cuts of its range (in absolute angles
/// from [`Sweep::of`], relative to some θ_b after [`Sweep::relative`]).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Sweep {
    /// One orientation (dθ = 0).
    Point(f64, f64),
    /// `n` cuts, the range's ends first and last, at most π/2 apart.
    Arc {
        n: usize,
        cs: [(f64, f64); MAX_CUTS],
    },
    /// Every orientation.
    Full,
}

impl Sweep {
    /// The range of orientations of `b`.
    pub(crate) fn of(b: &PoseBox) -> Sweep {
        let (theta, dt) = (b.pose.theta, b.dtheta);
        if dt >= PI {
            return Sweep::Full;
        }
        if dt == 0.0 {
            let (s, c) = theta.sin_cos();
            return Sweep::Point(c, s);
        }
        let pieces = ((2.0 * dt / FRAC_PI_2).ceil() as usize).clamp(1, MAX_CUTS - 1);
        let step = 2.0 * dt / pieces as f64;
        let mut cs = [(1.0, 0.0); MAX_CUTS];
        for (j, slot) in cs.iter_mut().enumerate().take(pieces + 1) {
            // The last cut is computed from the end itself, not accumulated steps.
            let a = if j == pieces {
                theta + dt
            } else {
                theta - dt + j as f64 * step
            };
            let (s, c) = a.sin_cos();
            *slot = (c, s);
        }
        Sweep::Arc { n: pieces + 1, cs }
    }

    /// The same orientations seen from θ_b (cos, sin of θ_b given).
    pub(crate) fn relative(&self, cb: f64, sb: f64) -> Sweep {
        match *self {
            Sweep::Point(c, s) => {
                let (c, s) = rotate_back((c, s), cb, sb);
                Sweep::Point(c, s)
            }
            Sweep::Arc { n, mut cs } => {
                for v in cs.iter_mut().take(n) {
                    *v = rotate_back(*v, cb, sb);
                }
                Sweep::Arc { n, cs }
            }
            Sweep::Full => Sweep::Full,
        }
    }
}

/// One pin's least margin over the rectangle at one orientation (cos, sin of φ): the
/// centre's less `|u_x| dx + |u_y| dy`.
#[inline]
fn pin_point(p: &PinPlane, turned: (f64, f64), x: f64, y: f64, dx: f64, dy: f64) -> f64 {
    plane_point(p.plane(), (p.tip.x, p.tip.y), turned, x, y, dx, dy)
}

/// [`pin_point`] of a pin given as `[w_x, w_y, w_z · z_tip + e − ρ]` with its tip at
/// `(x_tip, y_tip)`: all a margin reads of a pin, which the capture index keeps compact.
#[inline]
pub(crate) fn plane_point(
    [a, b, k]: [f64; 3],
    (tx, ty): (f64, f64),
    (c, s): (f64, f64),
    x: f64,
    y: f64,
    dx: f64,
    dy: f64,
) -> f64 {
    let (ux, uy) = (c * a - s * b, s * a + c * b);
    ux * (tx - x) + uy * (ty - y) + k - ux.abs() * dx - uy.abs() * dy
}

/// One pin's least margin over the box: the least over the rectangle's corners of the
/// least of that corner's sinusoid over the swept orientations.
fn pin_swept(p: &PinPlane, sweep: &Sweep, x: f64, y: f64, dx: f64, dy: f64) -> f64 {
    let [a, b, k] = p.plane();
    let xs = [p.tip.x - x - dx, p.tip.x - x + dx];
    let ys = [p.tip.y - y - dy, p.tip.y - y + dy];
    // A zero half-width has one corner, not two equal ones.
    let nx = if dx > 0.0 { 2 } else { 1 };
    let ny = if dy > 0.0 { 2 } else { 1 };
    let mut best = f64::INFINITY;
    for &ddx in &xs[..nx] {
        for &ddy in &ys[..ny] {
            let alpha = a * ddx + b * ddy;
            let beta = a * ddy - b * ddx;
            best = best.min(sinusoid_min(k, alpha, beta, sweep));
        }
    }
    best
}

/// The least value of `k + α cos φ + β sin φ` over the swept φ.
#[inline]
fn sinusoid_min(k: f64, alpha: f64, beta: f64, sweep: &Sweep) -> f64 {
    match *sweep {
        Sweep::Point(c, s) => k + alpha * c + beta * s,
        Sweep::Full => k - alpha.hypot(beta),
        Sweep::Arc { n, ref cs } => {
            let value = |(c, s): (f64, f64)| k + alpha * c + beta * s;
            let slope = |(c, s): (f64, f64)| beta * c - alpha * s;
            let mut best = value(cs[0]);
            let mut falling = slope(cs[0]) <= 0.0;
            let mut inside = false;
            for &v in &cs[1..n] {
                best = best.min(value(v));
                let sl = slope(v);
                inside |= falling && sl >= 0.0;
                falling = sl <= 0.0;
            }
            if inside {
                best.min(k - alpha.hypot(beta))
            } else {
                best
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pin(normal: [f64; 3], tip: [f64; 3], offset: f64) -> PinPlane {
        PinPlane {
            normal: Vector3::from(normal),
            tip: Vector3::from(tip),
            offset,
        }
    }

    /// The least of the sinusoid by a fine scan over [lo, hi].
    fn scan(k: f64, alpha: f64, beta: f64, lo: f64, hi: f64) -> f64 {
        (0..=20_000)
            .map(|j| lo + (hi - lo) * j as f64 / 20_000.0)
            .map(|p| k + alpha * p.cos() + beta * p.sin())
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn sinusoid_minimum_over_arcs_matches_a_scan() {
        let pose = |theta| Pose {
            base_face: 0,
            x: 0.0,
            y: 0.0,
            theta,
        };
        for (alpha, beta) in [(1.0, 0.0), (0.3, -2.0), (-1.5, 0.7), (0.0, 0.0)] {
            for centre in [-3.0, -1.0, 0.0, 0.4, 2.9, PI] {
                for dt in [0.0, 0.01, 0.5, 1.2, 2.0, 3.0, PI, 4.0] {
                    let b = PoseBox::new(pose(centre), 0.0, 0.0, dt).expect("valid");
                    let got = sinusoid_min(2.0, alpha, beta, &Sweep::of(&b));
                    let d = dt.min(PI);
                    let want = scan(2.0, alpha, beta, b.pose.theta - d, b.pose.theta + d);
                    assert!(
                        got <= want + 1e-12 && want - got < 1e-6,
                        "α {alpha} β {beta} centre {centre} dθ {dt}: {got} vs scan {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_point_box_is_the_pose_margin() {
        let g = ConfigGeometry::new(
            1,
            0.3,
            [
                pin([0.5, 0.2, 0.8], [10.0, 0.0, 20.0], -3.0),
                pin([-0.6, 0.1, 0.7], [0.0, 10.0, 16.0], -2.0),
                pin([0.05, -0.7, 0.7], [10.0, 10.0, 12.0], -1.0),
            ],
        );
        let p = Pose {
            base_face: 1,
            x: 4.0,
            y: 6.0,
            theta: 2.0,
        };
        let b = PoseBox::at(p).expect("valid");
        assert_eq!(g.margin(&p), g.box_margin(&b));
        assert_eq!(g.margin(&Pose { base_face: 0, ..p }), None);
        assert_eq!(g.margin(&Pose { x: f64::NAN, ..p }), None);
    }

    #[test]
    fn boxes_are_validated() {
        let p = Pose {
            base_face: 0,
            x: 1.0,
            y: 2.0,
            theta: 7.0,
        };
        assert_eq!(
            PoseBox::new(p, -1.0, 0.0, 0.0),
            Err(BoxError::Negative { what: "dx" })
        );
        assert_eq!(
            PoseBox::new(p, 0.0, f64::INFINITY, 0.0),
            Err(BoxError::NotFinite { what: "dy" })
        );
        assert_eq!(
            PoseBox::new(
                Pose {
                    theta: f64::NAN,
                    ..p
                },
                0.0,
                0.0,
                0.0
            ),
            Err(BoxError::NotFinite { what: "θ" })
        );
        let b = PoseBox::new(p, 0.5, 0.5, 9.0).expect("valid");
        assert_eq!(b.dtheta(), PI);
        assert!((b.pose().theta - (7.0 - 2.0 * PI)).abs() < 1e-12);
        assert!(b.contains(&Pose { theta: -3.0, ..p }));
        assert!(!b.contains(&Pose { x: 1.6, ..p }));
        assert!(!b.contains(&Pose { base_face: 1, ..p }));
    }
}
