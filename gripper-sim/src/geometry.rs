//! The real object as the simulator and the bridge see it: a convex polyhedron at a pose on
//! the bottom plate, its signed distance to pin tips, the pose metric and the tolerances.
//!
//! # Tolerances (all relative to the object's size, the bounding-box diagonal)
//!
//! | name                     | value          | meaning                                                  |
//! |--------------------------|----------------|----------------------------------------------------------|
//! | [`POSE_TOLERANCE`]       | 1e-4 × size    | largest pose error [`ObjectModel::pose_error`] after a step |
//! | [`PENETRATION_TOLERANCE`]| 1e-7 × size    | a pin or the top plate deeper than this is a collision   |
//! | [`CONTACT_TOLERANCE`]    | 1e-11 × size   | how exactly the quasi-static projection separates pins and object |
//!
//! The pose metric is `d² = Δx² + Δy² + (L · wrap(Δθ))²` with `L` half the object's size
//! ([`ObjectModel::lever`]), the same one the planner uses to snap a pose to a
//! configuration: an angle error weighs as the arc it moves the object's far points
//! through. The contact tolerance is what fixes the final pose: at δ0 the free poses shrink
//! to a point, and a slack ε leaves the orientation free by about `sqrt(2 ε / A)` (A the
//! contact sinusoid's amplitude), a few 1e-6 × size here — well inside the pose tolerance,
//! while a slipped object is off by a good fraction of the size.

use nalgebra::{Matrix3, Vector2, Vector3};
use planner_core::contact::BaseFrame;
use planner_core::graph_file::ObjectMeta;
use planner_core::mesh::{MeshError, Polyhedron};
use planner_core::pose;
use planner_core::Gripper;
use schemas::ipc::{PlanStep, Pose};

/// Largest pose error after a step, as a fraction of the object's size.
pub const POSE_TOLERANCE: f64 = 1e-4;
/// Penetration (pin into object, plate into object) that counts as a collision, as a
/// fraction of the object's size. Well above the τ = 1e-9 × size of the planned contacts.
pub const PENETRATION_TOLERANCE: f64 = 1e-7;
/// Feasibility tolerance of the quasi-static projection, as a fraction of the size.
pub const CONTACT_TOLERANCE: f64 = 1e-11;

/// A face in mesh coordinates, with its polygon's edges as inward half-planes.
#[derive(Clone, Debug)]
struct FaceData {
    normal: Vector3<f64>,
    offset: f64,
    corners: Vec<Vector3<f64>>,
    /// For each edge (corner i to i + 1): the in-plane inward unit normal and its offset.
    edges: Vec<(Vector3<f64>, f64)>,
}

/// What is fixed for the object resting on one face.
#[derive(Clone, Debug)]
struct BaseData {
    frame: BaseFrame,
    /// Some non-base face looks down, so a pin shaft (not only its tip) can touch it.
    overhang: bool,
    /// Largest horizontal distance of a vertex from the base face's centroid.
    radius: f64,
}

/// The object placed at a pose: mesh → gripper is `p = r p_mesh + t`.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    /// Rotation.
    pub r: Matrix3<f64>,
    /// Translation.
    pub t: Vector3<f64>,
    /// Gripper (x, y) of the base face's centroid: the point the object turns about.
    pub centre: Vector2<f64>,
}

/// The nearest point of the object to a query point, in gripper coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Proximity {
    /// Signed distance: positive outside, negative inside (the depth to the nearest face
    /// plane).
    pub distance: f64,
    /// The object's point nearest to the query (its foot on the nearest face inside).
    pub point: Vector3<f64>,
    /// Unit direction from `point` towards the query (outward face normal inside).
    pub normal: Vector3<f64>,
}

/// The object: its polyhedron and what every base face needs, precomputed.
#[derive(Clone, Debug)]
pub struct ObjectModel {
    poly: Polyhedron,
    faces: Vec<FaceData>,
    bases: Vec<BaseData>,
}

impl ObjectModel {
    /// Precomputes everything for `poly`.
    pub fn new(poly: Polyhedron) -> ObjectModel {
        let faces: Vec<FaceData> = poly
            .faces()
            .iter()
            .map(|f| {
                let corners: Vec<Vector3<f64>> =
                    f.loop_.iter().map(|&v| poly.vertices()[v].coords).collect();
                let edges = (0..corners.len())
                    .map(|i| {
                        let a = corners[i];
                        let b = corners[(i + 1) % corners.len()];
                        let n = f.normal.cross(&(b - a)).normalize();
                        (n, n.dot(&a))
                    })
                    .collect();
                FaceData {
                    normal: f.normal,
                    offset: f.offset,
                    corners,
                    edges,
                }
            })
            .collect();
        let bases = (0..faces.len())
            .map(|b| {
                let frame = BaseFrame::new(&poly, b);
                let overhang = frame
                    .faces
                    .iter()
                    .enumerate()
                    .any(|(i, f)| i != b && f.normal.z < -1e-9);
                let radius = poly
                    .vertices()
                    .iter()
                    .map(|v| (frame.rotation * (v - frame.origin)).xy().norm())
                    .fold(0.0, f64::max);
                BaseData {
                    frame,
                    overhang,
                    radius,
                }
            })
            .collect();
        ObjectModel { poly, faces, bases }
    }

    /// The object stored in a graph file's metadata.
    pub fn from_meta(meta: &ObjectMeta) -> Result<ObjectModel, MeshError> {
        Ok(ObjectModel::new(meta.polyhedron()?))
    }

    /// The polyhedron.
    pub fn poly(&self) -> &Polyhedron {
        &self.poly
    }

    /// The object's size (bounding-box diagonal).
    pub fn size(&self) -> f64 {
        self.poly.size()
    }

    /// `L`, the length that turns an angle into a distance in the pose metric
    /// ([`planner_core::pose::lever`]).
    pub fn lever(&self) -> f64 {
        pose::lever(self.poly.size())
    }

    /// Number of faces.
    pub fn num_faces(&self) -> usize {
        self.faces.len()
    }

    /// Whether `f` is a face number.
    pub fn has_face(&self, f: u32) -> bool {
        (f as usize) < self.faces.len()
    }

    /// The base frame of face `base` (which must exist).
    pub fn frame(&self, base: u32) -> &BaseFrame {
        &self.bases[base as usize].frame
    }

    /// Height of the object's top when resting on `base`.
    pub fn height(&self, base: u32) -> f64 {
        self.bases[base as usize].frame.height
    }

    /// Largest horizontal distance of the object from its base face's centroid.
    pub fn radius(&self, base: u32) -> f64 {
        self.bases[base as usize].radius
    }

    /// Whether a pin shaft, not only its tip, can touch the object resting on `base`.
    pub fn has_overhang(&self, base: u32) -> bool {
        self.bases[base as usize].overhang
    }

    /// The placement of pose `pose` (its base face must exist).
    pub fn placement(&self, pose: &Pose) -> Placement {
        let (r, t) = self.frame(pose.base_face).pose(pose.x, pose.y, pose.theta);
        Placement {
            r,
            t,
            centre: Vector2::new(pose.x, pose.y),
        }
    }

    /// Signed distance from gripper point `p` to the object at `at`.
    pub fn proximity(&self, at: &Placement, p: &Vector3<f64>) -> Proximity {
        let q = at.r.transpose() * (p - at.t);
        let (distance, foot, normal) = self.proximity_mesh(&q);
        Proximity {
            distance,
            point: at.r * foot + at.t,
            normal: at.r * normal,
        }
    }

    /// Signed distance in mesh coordinates: (distance, nearest point, direction).
    fn proximity_mesh(&self, q: &Vector3<f64>) -> (f64, Vector3<f64>, Vector3<f64>) {
        let mut best_in = (f64::NEG_INFINITY, 0usize);
        for (i, f) in self.faces.iter().enumerate() {
            let s = f.normal.dot(q) - f.offset;
            if s > best_in.0 {
                best_in = (s, i);
            }
        }
        if best_in.0 <= 0.0 {
            let f = &self.faces[best_in.1];
            return (best_in.0, q - best_in.0 * f.normal, f.normal);
        }
        // Outside: the nearest point lies on a face whose plane separates q from the body.
        let mut best = (f64::INFINITY, *q, Vector3::z());
        for f in &self.faces {
            let s = f.normal.dot(q) - f.offset;
            if s <= 0.0 {
                continue;
            }
            let foot = q - s * f.normal;
            if f.edges.iter().all(|(n, o)| n.dot(&foot) >= *o) {
                if s < best.0 {
                    best = (s, foot, f.normal);
                }
                continue;
            }
            for i in 0..f.corners.len() {
                let a = f.corners[i];
                let b = f.corners[(i + 1) % f.corners.len()];
                let ab = b - a;
                let u = ((q - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                let c = a + u * ab;
                let d = (q - c).norm();
                if d < best.0 {
                    let dir = if d > 0.0 { (q - c) / d } else { f.normal };
                    best = (d, c, dir);
                }
            }
        }
        best
    }

    /// The derivative of a signed distance with respect to the pose `(x, y, θ)`, the query
    /// point fixed: the object's nearest point moves with the object, so the distance
    /// changes by `-normal · (velocity of that point)`.
    pub fn distance_gradient(&self, at: &Placement, prox: &Proximity) -> [f64; 3] {
        let n = prox.normal;
        let arm = prox.point.xy() - at.centre;
        // d(point)/dθ = e_z × (point - centre).
        let dtheta = -arm.y * n.x + arm.x * n.y;
        [-n.x, -n.y, -dtheta]
    }

    /// The pose error: the project's pose metric ([`planner_core::pose::distance`]).
    pub fn pose_error(&self, a: &Pose, b: &Pose) -> f64 {
        pose::distance(a, b, self.lever())
    }

    /// The largest acceptable pose error in length units.
    pub fn pose_tolerance(&self) -> f64 {
        POSE_TOLERANCE * self.size()
    }

    /// The penetration that counts as a collision, in length units.
    pub fn penetration_tolerance(&self) -> f64 {
        PENETRATION_TOLERANCE * self.size()
    }

    /// Whether the object at `pose` lies in V_b(δ) of configuration `b`: with b's pins at
    /// b's extensions and the jaw at δ, every pin tip centre is at distance at least ρ
    /// (less `slack`) on the outer side of the *plane* of its face (`model.md`, "Maximum
    /// ICS and edges"). With δ = δ'(b) this is membership in ICS(b).
    pub fn in_v(
        &self,
        gripper: &Gripper,
        b: &PlanStep,
        pose: &Pose,
        delta: f64,
        slack: f64,
    ) -> bool {
        if pose.base_face != b.base_face || !self.has_face(b.base_face) {
            return false;
        }
        let at = self.placement(pose);
        (0..3).all(|i| {
            let [q, r, k] = b.pins[i];
            let Some(face) = self.faces.get(b.faces[i] as usize) else {
                return false;
            };
            let (x, y) = gripper.pin_xy(q as i64, r as i64);
            let p = Vector3::new(x, y, delta - k as f64 * gripper.height_step);
            let m = at.r.transpose() * (p - at.t);
            face.normal.dot(&m) - face.offset >= gripper.pin_radius - slack
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_distance_is_exact_on_a_cube() {
        // Unit cube from 0 to 10: distances to faces, edges, corners, and inside.
        let mut v = Vec::new();
        for i in 0..8u32 {
            v.push(nalgebra::Point3::new(
                10.0 * (i & 1) as f64,
                10.0 * ((i >> 1) & 1) as f64,
                10.0 * ((i >> 2) & 1) as f64,
            ));
        }
        let polys = vec![
            vec![0, 2, 3, 1],
            vec![4, 5, 7, 6],
            vec![0, 1, 5, 4],
            vec![2, 6, 7, 3],
            vec![0, 4, 6, 2],
            vec![1, 3, 7, 5],
        ];
        let poly = Polyhedron::from_polygons(v, polys, "cube").expect("cube");
        let m = ObjectModel::new(poly);
        let id = Placement {
            r: Matrix3::identity(),
            t: Vector3::zeros(),
            centre: Vector2::zeros(),
        };
        let cases = [
            (Vector3::new(5.0, 5.0, 13.0), 3.0),
            (Vector3::new(13.0, 14.0, 5.0), 5.0),
            (Vector3::new(13.0, 14.0, 22.0), 13.0),
            (Vector3::new(5.0, 5.0, 8.0), -2.0),
            (Vector3::new(5.0, 5.0, 10.0), 0.0),
        ];
        for (p, want) in cases {
            let got = m.proximity(&id, &p);
            assert!((got.distance - want).abs() < 1e-12, "{p:?}: {got:?}");
            if want > 0.0 {
                assert!(((p - got.point).norm() - want).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn distance_gradient_matches_finite_differences() {
        let m = ObjectModel::new(Polyhedron::bundled());
        let pose = Pose {
            base_face: 1,
            x: 12.0,
            y: 9.0,
            theta: 0.4,
        };
        let points = [
            Vector3::new(20.0, 15.0, 12.0),
            Vector3::new(0.0, 0.0, 3.0),
            Vector3::new(30.0, 2.0, 40.0),
            Vector3::new(12.0, 9.0, 5.0),
        ];
        for p in points {
            let at = m.placement(&pose);
            let prox = m.proximity(&at, &p);
            let g = m.distance_gradient(&at, &prox);
            let h = 1e-6;
            for (i, gi) in g.iter().enumerate() {
                let mut a = pose;
                let mut b = pose;
                match i {
                    0 => {
                        a.x += h;
                        b.x -= h;
                    }
                    1 => {
                        a.y += h;
                        b.y -= h;
                    }
                    _ => {
                        a.theta += h;
                        b.theta -= h;
                    }
                }
                let da = m.proximity(&m.placement(&a), &p).distance;
                let db = m.proximity(&m.placement(&b), &p).distance;
                let fd = (da - db) / (2.0 * h);
                assert!(
                    (fd - gi).abs() < 1e-5,
                    "point {p:?} coord {i}: {fd} vs {gi}"
                );
            }
        }
    }

    #[test]
    fn rebuilt_object_keeps_face_numbers_and_poses() {
        let poly = Polyhedron::bundled();
        let meta = ObjectMeta::of(&poly);
        let m = ObjectModel::from_meta(&meta).expect("rebuild");
        let direct = ObjectModel::new(poly);
        for f in 0..direct.num_faces() as u32 {
            let p = Pose {
                base_face: f,
                x: 3.0,
                y: 4.0,
                theta: 1.0,
            };
            let (a, b) = (m.placement(&p), direct.placement(&p));
            assert!((a.r - b.r).norm() < 1e-12 && (a.t - b.t).norm() < 1e-12);
        }
    }
}
