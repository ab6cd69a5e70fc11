//! Points within τ are one point. STL repeats every corner in every facet, so its corners
//! are welded into shared vertices; the indexed formats name each vertex once, so two of
//! theirs within τ are a mistake in the file and are refused.

use std::collections::HashMap;

use nalgebra::Point3;

use super::error::{fmt_point, Labels};
use super::geometry::bounding_box;
use super::soup::{Extent, PolygonSoup};
use super::stl::StlFacets;
use super::{MeshError, RELATIVE_TOLERANCE};

/// Welds STL corners within τ of an earlier one into that vertex, numbering the vertices in
/// order of first appearance. Guarantees an indexed soup whose polygons are the facets in
/// file order. τ comes from the corners' bounding box, there being no vertices yet.
pub(super) fn weld_facets(stl: StlFacets) -> Result<PolygonSoup, MeshError> {
    let StlFacets { facets, labels } = stl;
    let corners: Vec<Point3<f64>> = facets.iter().flatten().copied().collect();
    if corners.is_empty() {
        return Err(labels.degenerate("the file has no facets".to_string()));
    }
    let (lo, hi) = bounding_box(&corners);
    let tolerance = RELATIVE_TOLERANCE * (hi - lo).norm();
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(labels.degenerate(format!(
            "the corners span no volume (bounding box {} - {})",
            fmt_point(&lo),
            fmt_point(&hi)
        )));
    }
    let mut vertices: Vec<Point3<f64>> = Vec::new();
    let mut grid = PointGrid::new(lo, tolerance);
    let mut polygons = Vec::with_capacity(facets.len());
    for facet in &facets {
        let mut polygon = Vec::with_capacity(facet.len());
        for p in facet {
            let v = match grid.find(&vertices, p, tolerance) {
                Some(v) => v,
                None => {
                    vertices.push(*p);
                    grid.insert(vertices.len() - 1, p);
                    vertices.len() - 1
                }
            };
            polygon.push(v);
        }
        polygons.push(polygon);
    }
    Ok(PolygonSoup {
        vertices,
        polygons,
        labels,
    })
}

/// Guarantees no two vertices lie within τ of each other, so that every later phase may
/// tell vertices apart by index alone.
pub(super) fn refuse_coincident(
    vertices: &[Point3<f64>],
    extent: &Extent,
    tolerance: f64,
    labels: &Labels,
) -> Result<(), MeshError> {
    let mut grid = PointGrid::new(extent.lo, tolerance);
    for (i, p) in vertices.iter().enumerate() {
        if let Some(j) = grid.find(vertices, p, tolerance) {
            return Err(labels.degenerate(format!(
                "{} and {} coincide (distance {}, τ = {tolerance:e})",
                labels.vertex(j, vertices),
                labels.vertex(i, vertices),
                (vertices[i] - vertices[j]).norm()
            )));
        }
        grid.insert(i, p);
    }
    Ok(())
}

/// A hash grid of cell size τ: any point within τ of a query lies in one of the 27 cells
/// around it, so welding and the coincidence check stay linear.
struct PointGrid {
    origin: Point3<f64>,
    cell: f64,
    cells: HashMap<[i64; 3], Vec<usize>>,
}

impl PointGrid {
    fn new(origin: Point3<f64>, cell: f64) -> Self {
        PointGrid {
            origin,
            cell,
            cells: HashMap::new(),
        }
    }

    fn key(&self, p: &Point3<f64>) -> [i64; 3] {
        // Measured from the bounding box corner, so keys stay below size / τ = 1e9.
        let r = (p - self.origin) / self.cell;
        [r.x.floor() as i64, r.y.floor() as i64, r.z.floor() as i64]
    }

    fn insert(&mut self, index: usize, p: &Point3<f64>) {
        self.cells.entry(self.key(p)).or_default().push(index);
    }

    /// The first inserted point within `tolerance` of `p`.
    fn find(&self, points: &[Point3<f64>], p: &Point3<f64>, tolerance: f64) -> Option<usize> {
        let [x, y, z] = self.key(p);
        let mut best: Option<usize> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(cell) = self.cells.get(&[x + dx, y + dy, z + dz]) else {
                        continue;
                    };
                    for &i in cell {
                        if (points[i] - p).norm() <= tolerance && best.is_none_or(|b| i < b) {
                            best = Some(i);
                        }
                    }
                }
            }
        }
        best
    }
}
