//! Convexity, checked twice: locally at every edge of the triangles, then globally against
//! the merged faces; and the merged faces must bound one solid.

use std::collections::{BTreeMap, HashSet};

use super::build::Mesh;
use super::closure::Edge;
use super::error::{fmt_point, keep_worst, Labels, Violation};
use super::triangulate::Triangle;
use super::{Face, MeshError};

/// Guarantees no triangle's far corner lies more than τ outside its neighbour's plane,
/// across any edge. Together with a closed, consistently oriented surface this is what
/// makes it convex, and it names the dent where it is.
pub(super) fn check_locally_convex(
    mesh: &Mesh,
    triangles: &[Triangle],
    edges: &[Edge],
) -> Result<(), MeshError> {
    let Mesh {
        vertices,
        centroid,
        tolerance,
        labels,
    } = *mesh;
    let mut worst = None;
    for edge in edges {
        let (a, b) = edge.ends;
        let [first, second] = edge.triangles;
        for (t, u) in [(first, second), (second, first)] {
            let v = triangles[u].opposite(a, b);
            let distance = triangles[t].distance(&vertices[v], &centroid);
            if distance > tolerance {
                keep_worst(
                    &mut worst,
                    Violation {
                        vertex: v,
                        distance,
                        what: format!(
                            "{} lies {distance} outside the plane of {} (across edge {}-{})",
                            fmt_point(&vertices[v]),
                            labels.polygon(triangles[t].polygon),
                            labels.vertex_number(a),
                            labels.vertex_number(b)
                        ),
                    },
                );
            }
        }
    }
    match worst {
        Some(v) => Err(labels.not_convex(tolerance, v)),
        None => Ok(()),
    }
}

/// Guarantees no vertex lies more than τ outside any merged face's plane: convexity as
/// `model.md` states it, against the planes the rest of the planner uses. `first_polygons`
/// names each face by the polygon it was numbered after.
pub(super) fn check_convex(
    mesh: &Mesh,
    faces: &[Face],
    first_polygons: &[usize],
) -> Result<(), MeshError> {
    let Mesh {
        vertices,
        tolerance,
        labels,
        ..
    } = *mesh;
    let mut worst = None;
    for (f, face) in faces.iter().enumerate() {
        for (v, p) in vertices.iter().enumerate() {
            let distance = face.normal.dot(&p.coords) - face.offset;
            if distance > tolerance {
                keep_worst(
                    &mut worst,
                    Violation {
                        vertex: v,
                        distance,
                        what: format!(
                            "{} lies {distance} outside the plane of {}",
                            fmt_point(p),
                            labels.merged_face(f, first_polygons[f])
                        ),
                    },
                );
            }
        }
    }
    match worst {
        Some(v) => Err(labels.not_convex(tolerance, v)),
        None => Ok(()),
    }
}

/// Guarantees the merged faces tile a sphere: each loop edge is shared by exactly two
/// faces and V - E + F = 2. Anything else (e.g. two separate solids in one file) is
/// refused.
pub(super) fn check_one_solid(faces: &[Face], labels: &Labels) -> Result<(), MeshError> {
    // Ordered, so that the edge named in a refusal is the same on every run.
    let mut loop_edges: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for face in faces {
        let k = face.loop_.len();
        for i in 0..k {
            let (a, b) = (face.loop_[i], face.loop_[(i + 1) % k]);
            *loop_edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    if let Some((&(a, b), _)) = loop_edges.iter().find(|(_, &count)| count != 2) {
        return Err(labels.degenerate(format!(
            "after merging coplanar triangles, edge {}-{} does not join exactly two faces",
            labels.vertex_number(a),
            labels.vertex_number(b)
        )));
    }
    let corners: HashSet<usize> = faces.iter().flat_map(|f| f.loop_.iter().copied()).collect();
    let euler = corners.len() as i64 - loop_edges.len() as i64 + faces.len() as i64;
    if euler != 2 {
        return Err(labels.degenerate(format!(
            "the merged faces do not bound one convex solid (V - E + F = {euler}, not 2)"
        )));
    }
    Ok(())
}
