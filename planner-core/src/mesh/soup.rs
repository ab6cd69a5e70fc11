//! The polygon soup every loader hands the pipeline, and the checks it must pass before
//! any geometry is done with it.

use std::collections::HashSet;

use nalgebra::Point3;

use super::error::{fmt_point, Labels};
use super::geometry::bounding_box;
use super::MeshError;

/// Vertices and polygons as a file gives them, with the names its messages use.
pub(super) struct PolygonSoup {
    pub(super) vertices: Vec<Point3<f64>>,
    /// Indices into `vertices`, in either orientation.
    pub(super) polygons: Vec<Vec<usize>>,
    pub(super) labels: Labels,
}

/// How far the vertices reach.
pub(super) struct Extent {
    /// The low corner of the bounding box: the point grid measures from it.
    pub(super) lo: Point3<f64>,
    /// The diagonal of the bounding box, which scales τ.
    pub(super) size: f64,
}

/// Guarantees finite coordinates, at least 4 vertices and a finite positive size, so that
/// τ is a usable length.
pub(super) fn measure(vertices: &[Point3<f64>], labels: &Labels) -> Result<Extent, MeshError> {
    let n = vertices.len();
    if let Some(i) = vertices
        .iter()
        .position(|p| !p.coords.iter().all(|c| c.is_finite()))
    {
        return Err(labels.degenerate(format!(
            "{} has a non-finite coordinate",
            labels.vertex(i, vertices)
        )));
    }
    if n < 4 {
        return Err(labels.degenerate(format!("only {n} vertices; a solid needs at least 4")));
    }
    let (lo, hi) = bounding_box(vertices);
    let size = (hi - lo).norm();
    if !(size > 0.0 && size.is_finite()) {
        return Err(labels.degenerate(format!(
            "the vertices span no finite volume (bounding box {} - {})",
            fmt_point(&lo),
            fmt_point(&hi)
        )));
    }
    Ok(Extent { lo, size })
}

/// Guarantees every polygon has at least 3 vertices, all existing and none twice (indexing
/// is safe from here on), and every vertex is used by some polygon: a stray point is no
/// part of the surface, yet it would move the centroid and be listed among the vertices.
pub(super) fn check_polygons(
    vertices: &[Point3<f64>],
    polygons: &[Vec<usize>],
    labels: &Labels,
) -> Result<(), MeshError> {
    let n = vertices.len();
    let mut used = vec![false; n];
    for (j, polygon) in polygons.iter().enumerate() {
        if polygon.len() < 3 {
            return Err(labels.degenerate(format!(
                "{} has {} vertices; a polygon needs at least 3",
                labels.polygon(j),
                polygon.len()
            )));
        }
        let mut seen = HashSet::with_capacity(polygon.len());
        for &v in polygon {
            if v >= n {
                return Err(labels.degenerate(format!(
                    "{} refers to vertex {}, but there are only {n} vertices",
                    labels.polygon(j),
                    labels.vertex_number(v)
                )));
            }
            if !seen.insert(v) {
                return Err(labels.degenerate(format!(
                    "{} uses {} more than once",
                    labels.polygon(j),
                    labels.vertex(v, vertices)
                )));
            }
            used[v] = true;
        }
    }
    if let Some(v) = used.iter().position(|&u| !u) {
        return Err(labels.degenerate(format!(
            "{} is not used by any face",
            labels.vertex(v, vertices)
        )));
    }
    Ok(())
}
