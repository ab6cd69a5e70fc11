//! Convex polyhedra read from mesh files (OBJ, STL, OFF), with coplanar faces merged.

use nalgebra::{Point3, Vector3};

/// A face of a polyhedron: a maximal planar convex polygon of its surface.
#[derive(Clone, Debug, PartialEq)]
pub struct Face {
    /// Vertex loop into [`Polyhedron::vertices`], counter-clockwise seen from outside,
    /// starting at its lowest vertex index, without collinear (non-corner) vertices.
    pub loop_: Vec<usize>,
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Plane offset: `normal · p == offset` for every point `p` of the face.
    pub offset: f64,
}

/// A closed convex polyhedron in mesh coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Polyhedron {
    vertices: Vec<Point3<f64>>,
    faces: Vec<Face>,
    size: f64,
}

impl Polyhedron {
    /// The mesh's vertices (as read; a vertex interior to a merged face is kept but is no
    /// face's corner).
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// The faces, numbered in the order of their first polygon in the file.
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// The diagonal of the bounding box: the scale of every tolerance.
    pub fn size(&self) -> f64 {
        self.size
    }

    /// τ = 1e-9 × size, the length tolerance of `model.md`.
    pub fn tolerance(&self) -> f64 {
        1e-9 * self.size
    }

    /// The corners of face `f`, in loop order.
    pub fn face_points(&self, f: usize) -> impl Iterator<Item = Point3<f64>> + '_ {
        self.faces[f].loop_.iter().map(|&v| self.vertices[v])
    }
}
