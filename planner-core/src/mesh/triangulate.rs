//! Polygons into triangles, each turned to face away from the vertex centroid.

use nalgebra::{Point3, Vector3};

use super::build::Mesh;
use super::error::fmt_point;
use super::geometry::{newell_normal, turn};
use super::MeshError;

/// Triangulates every polygon, in file order, and orients each triangle away from the
/// centroid. Guarantees non-degenerate triangles with unit normals, whose planes miss the
/// centroid by more than τ, each knowing its polygon; closure and convexity are not yet
/// known, only assumed by the orientation.
pub(super) fn outward_triangles(
    mesh: &Mesh,
    polygons: &[Vec<usize>],
) -> Result<Vec<Triangle>, MeshError> {
    let Mesh {
        vertices,
        centroid,
        tolerance,
        labels,
    } = *mesh;
    // A convex solid contains the mean of its vertices strictly inside, so it tells every
    // triangle which side is out, whatever order the file lists its corners in.
    let mut triangles = Vec::new();
    for (j, polygon) in polygons.iter().enumerate() {
        let zero_area = || {
            labels.degenerate(format!(
                "{} has zero area (its vertices are collinear within τ = {tolerance:e})",
                labels.polygon(j)
            ))
        };
        for [a, b, c] in triangulate(polygon, vertices, tolerance).ok_or_else(zero_area)? {
            let (pa, pb, pc) = (vertices[a], vertices[b], vertices[c]);
            let cross = (pb - pa).cross(&(pc - pa));
            let length = cross.norm();
            if !length.is_normal() {
                return Err(zero_area());
            }
            let normal = cross / length;
            let depth = normal.dot(&(centroid - pa));
            if depth.abs() <= tolerance {
                return Err(labels.degenerate(format!(
                    "the plane of {}'s triangle {}-{}-{} passes within τ = {tolerance:e} of \
                     the vertex centroid {}: the mesh is flat or not convex",
                    labels.polygon(j),
                    labels.vertex_number(a),
                    labels.vertex_number(b),
                    labels.vertex_number(c),
                    fmt_point(&centroid)
                )));
            }
            let (v, normal) = if depth > 0.0 {
                ([a, c, b], -normal)
            } else {
                ([a, b, c], normal)
            };
            let offset = normal.dot(&((pa.coords + pb.coords + pc.coords) / 3.0 - centroid.coords));
            triangles.push(Triangle {
                v,
                normal,
                offset,
                polygon: j,
            });
        }
    }
    Ok(triangles)
}

/// One triangle of a triangulated input polygon, oriented outward.
pub(super) struct Triangle {
    pub(super) v: [usize; 3],
    pub(super) normal: Vector3<f64>,
    /// Plane offset measured from the vertex centroid, not the origin: an object far from
    /// the origin would otherwise turn rounding in the normal (1e-16 rad) into offset
    /// differences beyond τ between coplanar triangles.
    pub(super) offset: f64,
    /// The input polygon it comes from.
    pub(super) polygon: usize,
}

impl Triangle {
    /// The directed edges, in the triangle's (outward) order.
    pub(super) fn edges(&self) -> [(usize, usize); 3] {
        let [a, b, c] = self.v;
        [(a, b), (b, c), (c, a)]
    }

    /// Whether the triangle runs from `a` to `b`, in its own (outward) direction.
    pub(super) fn has_directed(&self, a: usize, b: usize) -> bool {
        self.edges().contains(&(a, b))
    }

    /// The corner that is neither `a` nor `b`.
    pub(super) fn opposite(&self, a: usize, b: usize) -> usize {
        self.v
            .iter()
            .copied()
            .find(|&v| v != a && v != b)
            .unwrap_or(a)
    }

    /// Signed distance of `p` outside the plane; `centroid` is the offset's origin.
    pub(super) fn distance(&self, p: &Point3<f64>, centroid: &Point3<f64>) -> f64 {
        self.normal.dot(&(p - centroid)) - self.offset
    }
}

/// Triangulates a planar convex polygon. A plain fan from a fixed vertex would produce
/// zero-area triangles when the polygon has collinear vertices (a vertex in the middle of
/// an edge), so ears are clipped at strict corners, preferring corners next to a collinear
/// vertex; without collinear vertices this is a fan. `None` when the polygon has zero area.
fn triangulate(
    polygon: &[usize],
    vertices: &[Point3<f64>],
    tolerance: f64,
) -> Option<Vec<[usize; 3]>> {
    let normal = newell_normal(polygon.iter().map(|&v| &vertices[v]));
    let length = normal.norm();
    if !length.is_normal() {
        return None;
    }
    let normal = normal / length;
    let mut ring = polygon.to_vec();
    let mut triangles = Vec::with_capacity(polygon.len() - 2);
    loop {
        let k = ring.len();
        let corner: Vec<bool> = (0..k)
            .map(|i| {
                let (p, v, q) = (ring[(i + k - 1) % k], ring[i], ring[(i + 1) % k]);
                turn(&vertices[p], &vertices[v], &vertices[q], &normal) > tolerance
            })
            .collect();
        if k == 3 {
            if !corner[1] {
                return None;
            }
            triangles.push([ring[0], ring[1], ring[2]]);
            return Some(triangles);
        }
        let next_to_collinear =
            |i: usize| corner[i] && (!corner[(i + k - 1) % k] || !corner[(i + 1) % k]);
        let i = (0..k)
            .find(|&i| next_to_collinear(i))
            .or_else(|| (0..k).find(|&i| corner[i]))?;
        triangles.push([ring[(i + k - 1) % k], ring[i], ring[(i + 1) % k]]);
        ring.remove(i);
    }
}
