//! The pipeline every loader ends in: a polygon soup in, a checked convex polyhedron out.

use nalgebra::{Point3, Vector3};

use super::error::Labels;
use super::soup::PolygonSoup;
use super::{checks, closure, loops, merge, soup, triangulate, weld};
use super::{MeshError, Polyhedron, RELATIVE_TOLERANCE};

/// The checked input every geometric phase reads.
#[derive(Clone, Copy)]
pub(super) struct Mesh<'a> {
    pub(super) vertices: &'a [Point3<f64>],
    /// The vertex centroid, strictly inside a convex solid: it tells every triangle which
    /// side is out, and triangle plane offsets are measured from it.
    pub(super) centroid: Point3<f64>,
    /// τ.
    pub(super) tolerance: f64,
    pub(super) labels: &'a Labels,
}

/// Runs the phases in order; the first to fail names the fault. The order is part of the
/// behaviour: a mesh with several faults is refused for the first one checked.
pub(super) fn build(soup: PolygonSoup) -> Result<Polyhedron, MeshError> {
    let PolygonSoup {
        vertices,
        polygons,
        labels,
    } = soup;
    let extent = soup::measure(&vertices, &labels)?;
    let tolerance = RELATIVE_TOLERANCE * extent.size;
    weld::refuse_coincident(&vertices, &extent, tolerance, &labels)?;
    soup::check_polygons(&vertices, &polygons, &labels)?;

    let mesh = Mesh {
        vertices: &vertices,
        centroid: centroid(&vertices),
        tolerance,
        labels: &labels,
    };
    let triangles = triangulate::outward_triangles(&mesh, &polygons)?;
    let edges = closure::closed_edges(&mesh, &triangles)?;
    closure::check_oriented(&mesh, &triangles, &edges)?;
    checks::check_locally_convex(&mesh, &triangles, &edges)?;

    let groups = merge::coplanar_groups(&triangles, &edges, tolerance);
    let faces = loops::faces(&mesh, &triangles, &groups)?;
    let first_polygons: Vec<usize> = groups.iter().map(|g| triangles[g[0]].polygon).collect();
    checks::check_convex(&mesh, &faces, &first_polygons)?;
    checks::check_one_solid(&faces, &labels)?;

    Ok(Polyhedron {
        vertices,
        faces,
        size: extent.size,
    })
}

fn centroid(vertices: &[Point3<f64>]) -> Point3<f64> {
    Point3::from(
        vertices.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / vertices.len() as f64,
    )
}
