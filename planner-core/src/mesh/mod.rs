//! Convex polyhedra read from mesh files (OBJ, STL, OFF), with coplanar faces merged.
//!
//! # What a valid mesh is
//!
//! Every loader turns its format into a polygon soup (vertices, and polygons as lists of
//! vertex indices) and ends in the same pipeline, which [`Polyhedron::from_polygons`]
//! enters directly. The pipeline turns the soup into the model's object (`model.md`,
//! "Object"), and accepts it only when
//!
//! * there are at least 4 vertices, all finite, no two within τ of each other (STL, which
//!   repeats every corner in every facet, has corners within τ welded into one vertex
//!   instead), and every vertex is used by some polygon;
//! * every polygon has at least 3 distinct vertices and non-zero area (polygons are taken
//!   to be planar and convex: they are triangulated, and it is the triangles that are
//!   checked and merged);
//! * the surface is closed (each undirected edge in exactly two triangles of the
//!   triangulated polygons) and, every triangle being oriented away from the vertex
//!   centroid, consistently oriented;
//! * it is convex: no vertex lies more than τ outside any face plane;
//! * coplanar neighbours merge into maximal faces, each a convex polygon with one boundary
//!   loop, that tile a sphere (V − E + F = 2): one solid, not several.
//!
//! The faces' loops run counter-clockwise seen from outside. A mesh that fails is refused
//! with a [`MeshError`] naming the file and the vertex, edge, polygon or line at fault.
//!
//! # Tolerances
//!
//! * τ = 1e-9 × size, size being the diagonal of the bounding box (`model.md`,
//!   "Tolerances"). Mesh units are arbitrary, so a length tolerance only means something
//!   relative to the object.
//! * Neighbouring triangles are coplanar when their normals agree within 1e-9 rad and their
//!   plane offsets within τ, as `model.md` states it.
//! * Triangle plane offsets are measured from the vertex centroid, not the origin: for an
//!   object far from the origin, rounding in a normal would otherwise show up as offset
//!   differences beyond τ between triangles of one face.
//!
//! # The pipeline
//!
//! `build` runs one phase per file, each guaranteeing what the next relies on: `soup`
//! (finite vertices, a size, valid indices), `weld` (distinct vertices), `triangulate`
//! (outward triangles), `closure` (closed, consistently oriented), `checks` (convex at
//! every edge), `merge` (coplanar groups), `loops` (one convex loop per face), `checks`
//! again (convex against the merged planes, one solid). The formats have a file each:
//! `obj`, `off`, `stl`.

use std::path::Path;

use nalgebra::{Point3, Vector3};

mod build;
mod checks;
mod closure;
mod error;
mod geometry;
mod loops;
mod merge;
mod obj;
mod off;
pub mod sample;
mod soup;
mod stl;
mod text;
mod triangulate;
mod weld;

#[cfg(test)]
mod tests;

pub use error::MeshError;

use build::build;
use error::Labels;
use soup::PolygonSoup;

/// τ = `RELATIVE_TOLERANCE` × size (`model.md`, "Tolerances").
const RELATIVE_TOLERANCE: f64 = 1e-9;

/// Coplanar neighbours merge when their normals agree within this angle (radians).
const ANGLE_TOLERANCE: f64 = 1e-9;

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
        RELATIVE_TOLERANCE * self.size
    }

    /// The corners of face `f`, in loop order.
    pub fn face_points(&self, f: usize) -> impl Iterator<Item = Point3<f64>> + '_ {
        self.faces[f].loop_.iter().map(|&v| self.vertices[v])
    }

    /// The area centroid of face `f`'s polygon (not the mean of its corners, which shifts
    /// towards wherever the corners crowd).
    pub fn face_centroid(&self, f: usize) -> Point3<f64> {
        let face = &self.faces[f];
        let points: Vec<Point3<f64>> = self.face_points(f).collect();
        let origin = points[0];
        let mut weighted = Vector3::zeros();
        let mut area = 0.0;
        for pair in points[1..].windows(2) {
            let (b, c) = (pair[0] - origin, pair[1] - origin);
            let a = b.cross(&c).dot(&face.normal);
            weighted += a * (b + c) / 3.0;
            area += a;
        }
        if area > 0.0 {
            origin + weighted / area
        } else {
            // Unreachable for a loaded polyhedron (faces have area > τ²); the corner mean
            // is the only sensible answer left.
            let sum = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords);
            Point3::from(sum / points.len() as f64)
        }
    }

    /// The largest `dir · v` over the vertices: the support function, e.g. the height of
    /// the object's top above a plane with normal `dir` through the origin.
    pub fn max_along(&self, dir: &Vector3<f64>) -> f64 {
        self.vertices
            .iter()
            .map(|v| dir.dot(&v.coords))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The bundled example object: the regular tetrahedron of edge 35 mm
    /// (`assets/tetrahedron.obj`).
    pub fn bundled() -> Polyhedron {
        Polyhedron::from_obj_str(
            include_str!("../../../assets/tetrahedron.obj"),
            "assets/tetrahedron.obj",
        )
        .expect("the bundled tetrahedron is a valid convex mesh (checked by the tests)")
    }

    /// Loads a mesh file, the format chosen by its extension (`.obj`, `.stl` ASCII or
    /// binary, `.off`; case-insensitive).
    pub fn load(path: &Path) -> Result<Polyhedron, MeshError> {
        let file = path.display().to_string();
        let extension = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if !matches!(extension.as_str(), "obj" | "stl" | "off") {
            return Err(MeshError::UnsupportedExtension { file, extension });
        }
        let bytes = std::fs::read(path).map_err(|error| MeshError::Io {
            file: file.clone(),
            error,
        })?;
        if extension == "stl" {
            return Polyhedron::from_stl_bytes(&bytes, &file);
        }
        let text = text::utf8(&bytes, &file)?;
        if extension == "obj" {
            Polyhedron::from_obj_str(text, &file)
        } else {
            Polyhedron::from_off_str(text, &file)
        }
    }

    /// Builds the polyhedron from Wavefront OBJ text: `v` and `f` statements (`f` entries
    /// `3`, `3/1`, `3/1/2`, `3//2`, negative indices relative to the vertices so far);
    /// `vn`, `vt`, `vp`, `o`, `g`, `s`, `usemtl`, `mtllib` and comments are ignored, any
    /// other statement is refused. `source` names the text in error messages.
    pub fn from_obj_str(text: &str, source: &str) -> Result<Polyhedron, MeshError> {
        build(obj::parse(text, source)?)
    }

    /// Builds the polyhedron from OFF text (`OFF` header, counts, vertex lines, face lines
    /// `k i1 .. ik` with 0-based indices; `#` comments). `source` names the text in error
    /// messages.
    pub fn from_off_str(text: &str, source: &str) -> Result<Polyhedron, MeshError> {
        build(off::parse(text, source)?)
    }

    /// Builds the polyhedron from STL data, binary or ASCII (told apart by the binary
    /// layout's exact size, since binary headers may also start with `solid`). STL repeats
    /// each corner in every facet: corners equal within τ are welded into one vertex,
    /// numbered from 1 in order of first appearance. `source` names the data in error
    /// messages.
    pub fn from_stl_bytes(bytes: &[u8], source: &str) -> Result<Polyhedron, MeshError> {
        build(weld::weld_facets(stl::parse(bytes, source)?)?)
    }

    /// Builds the polyhedron from vertices and polygons (0-based indices into `vertices`,
    /// either orientation, any planar convex polygon), checking and merging as described in
    /// the module documentation. `source` names the data in error messages; vertices and
    /// polygons are numbered from 0 there.
    pub fn from_polygons(
        vertices: Vec<Point3<f64>>,
        polygons: Vec<Vec<usize>>,
        source: &str,
    ) -> Result<Polyhedron, MeshError> {
        build(PolygonSoup {
            vertices,
            polygons,
            labels: Labels {
                file: source.to_string(),
                vertex_base: 0,
                polygon_word: "polygon",
                polygon_base: 0,
                polygon_lines: None,
            },
        })
    }
}
