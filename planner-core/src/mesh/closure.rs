//! The triangles must close up into one consistently oriented surface.

use std::collections::HashMap;

use super::build::Mesh;
use super::error::{fmt_point, keep_worst, Violation};
use super::triangulate::Triangle;
use super::MeshError;

/// An undirected edge of the surface and the two triangles that use it.
pub(super) struct Edge {
    /// The end points, lower index first.
    pub(super) ends: (usize, usize),
    /// The triangles using it, in triangle order.
    pub(super) triangles: [usize; 2],
}

/// Guarantees the surface is closed: every undirected edge is used by exactly two
/// triangles. Returns the edges sorted by their ends, so that every later scan over them,
/// and the error it may report, is the same from run to run.
pub(super) fn closed_edges(mesh: &Mesh, triangles: &[Triangle]) -> Result<Vec<Edge>, MeshError> {
    let Mesh {
        vertices, labels, ..
    } = *mesh;
    let mut edge_triangles: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (t, triangle) in triangles.iter().enumerate() {
        for (a, b) in triangle.edges() {
            edge_triangles
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push(t);
        }
    }
    let mut edges: Vec<((usize, usize), Vec<usize>)> = edge_triangles.into_iter().collect();
    edges.sort_unstable_by_key(|(key, _)| *key);
    if let Some(((a, b), ts)) = edges.iter().find(|(_, ts)| ts.len() != 2) {
        let mut users: Vec<usize> = ts.iter().map(|&t| triangles[t].polygon).collect();
        users.dedup();
        let used_by = if users.is_empty() {
            "none".to_string()
        } else {
            users
                .iter()
                .map(|&j| labels.polygon(j))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(MeshError::NotClosed {
            file: labels.file.clone(),
            a: labels.vertex_number(*a),
            b: labels.vertex_number(*b),
            count: ts.len(),
            at: format!("{}-{}", fmt_point(&vertices[*a]), fmt_point(&vertices[*b])),
            used_by,
        });
    }
    Ok(edges
        .into_iter()
        .map(|(ends, ts)| Edge {
            ends,
            triangles: [ts[0], ts[1]],
        })
        .collect())
}

/// Guarantees the two triangles of every edge traverse it in opposite directions, i.e. the
/// orientation taken from the centroid is consistent over the whole surface.
///
/// Oriented by the centroid, the two triangles of an edge of a convex surface traverse it
/// in opposite directions; when they do not, the centroid lies outside some triangle and
/// some vertex lies outside its plane: that vertex is what is reported.
pub(super) fn check_oriented(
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
    let Some(Edge { ends: (a, b), .. }) = edges.iter().find(|edge| {
        let (a, b) = edge.ends;
        let [t, u] = edge.triangles;
        triangles[t].has_directed(a, b) == triangles[u].has_directed(a, b)
    }) else {
        return Ok(());
    };
    let mut worst = None;
    for triangle in triangles {
        for (v, p) in vertices.iter().enumerate() {
            let distance = triangle.distance(p, &centroid);
            if distance > tolerance {
                keep_worst(
                    &mut worst,
                    Violation {
                        vertex: v,
                        distance,
                        what: format!(
                            "{} lies {distance} outside the plane of {}",
                            fmt_point(p),
                            labels.polygon(triangle.polygon)
                        ),
                    },
                );
            }
        }
    }
    Err(match worst {
        Some(v) => labels.not_convex(tolerance, v),
        None => labels.degenerate(format!(
            "both triangles of edge {}-{} run the same way round it: the surface folds \
             onto itself",
            labels.vertex_number(*a),
            labels.vertex_number(*b)
        )),
    })
}
