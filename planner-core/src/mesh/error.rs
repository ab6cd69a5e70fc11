//! Why a mesh is refused, and the helpers that word the reason in the file's own terms:
//! its name, its line numbers, and its vertices and polygons numbered as the format
//! numbers them.

use nalgebra::Point3;

/// Why a mesh was refused. Every message starts with the file (or source) name and names
/// the offending line, polygon, vertex or edge, numbered as in the file (1-based for OBJ
/// and STL facets, 0-based for OFF and
/// [`Polyhedron::from_polygons`](super::Polyhedron::from_polygons)).
#[derive(thiserror::Error, Debug)]
pub enum MeshError {
    /// The file could not be read.
    #[error("{file}: cannot read the mesh: {error}")]
    Io {
        /// The file.
        file: String,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A line of the file does not follow its format.
    #[error("{file}:{line}: {what}")]
    Parse {
        /// The file.
        file: String,
        /// The line (1-based).
        line: usize,
        /// What is wrong with it.
        what: String,
    },
    /// The file's extension names no supported format.
    #[error("{file}: unsupported mesh format `{extension}` (expected .obj, .stl or .off)")]
    UnsupportedExtension {
        /// The file.
        file: String,
        /// The extension found (empty when there is none).
        extension: String,
    },
    /// The mesh does not bound a solid: coincident vertices, a zero-area or self-repeating
    /// polygon, too few vertices, an unused vertex, a flat surface.
    #[error("{file}: degenerate mesh: {what}")]
    Degenerate {
        /// The file.
        file: String,
        /// What is degenerate, and where.
        what: String,
    },
    /// An undirected edge is not used by exactly two triangles.
    #[error(
        "{file}: mesh is not closed: edge {a}-{b} {at} is used by {count} triangle(s) \
         ({used_by}); a closed surface uses every edge exactly twice"
    )]
    NotClosed {
        /// The file.
        file: String,
        /// The edge's first vertex, numbered as in the file.
        a: usize,
        /// The edge's second vertex, numbered as in the file.
        b: usize,
        /// How many triangles use the edge.
        count: usize,
        /// The edge's end points.
        at: String,
        /// The polygons whose triangles use it.
        used_by: String,
    },
    /// A vertex lies more than τ outside a face plane (or makes a face a non-convex
    /// polygon).
    #[error("{file}: mesh is not convex: vertex {vertex} {what} (tolerance τ = {tolerance:e})")]
    NotConvex {
        /// The file.
        file: String,
        /// The vertex, numbered as in the file.
        vertex: usize,
        /// How far beyond the face plane (or the polygon's chord) it lies.
        distance: f64,
        /// τ.
        tolerance: f64,
        /// Where the vertex is, and which plane or face it violates.
        what: String,
    },
}

/// How the input names its vertices and polygons, so that messages point into the file.
pub(super) struct Labels {
    pub(super) file: String,
    pub(super) vertex_base: usize,
    pub(super) polygon_word: &'static str,
    pub(super) polygon_base: usize,
    /// The line each polygon starts on, for formats that have lines.
    pub(super) polygon_lines: Option<Vec<usize>>,
}

impl Labels {
    /// Vertex `v` as the file numbers it.
    pub(super) fn vertex_number(&self, v: usize) -> usize {
        v + self.vertex_base
    }

    /// Vertex `v` by number and position, e.g. `vertex 5 (0, 30, 30)`.
    pub(super) fn vertex(&self, v: usize, vertices: &[Point3<f64>]) -> String {
        format!(
            "vertex {} {}",
            self.vertex_number(v),
            fmt_point(&vertices[v])
        )
    }

    /// Polygon `j` by the file's word and number, with its line when the format has lines,
    /// e.g. `face 5 (line 11)`.
    pub(super) fn polygon(&self, j: usize) -> String {
        let name = format!("{} {}", self.polygon_word, j + self.polygon_base);
        match self.polygon_lines.as_ref().and_then(|lines| lines.get(j)) {
            Some(line) => format!("{name} (line {line})"),
            None => name,
        }
    }

    /// Merged face `f`, named by the polygon it was numbered after, since the file has no
    /// name for it.
    pub(super) fn merged_face(&self, f: usize, first_polygon: usize) -> String {
        format!("merged face {f} (from {})", self.polygon(first_polygon))
    }

    pub(super) fn degenerate(&self, what: String) -> MeshError {
        MeshError::Degenerate {
            file: self.file.clone(),
            what,
        }
    }

    pub(super) fn not_convex(&self, tolerance: f64, v: Violation) -> MeshError {
        MeshError::NotConvex {
            file: self.file.clone(),
            vertex: self.vertex_number(v.vertex),
            distance: v.distance,
            tolerance,
            what: v.what,
        }
    }
}

/// The worst violation of a convexity condition found so far: the checks scan everything
/// and report the vertex furthest out, which is where the dent is, rather than the first
/// vertex found beyond τ.
pub(super) struct Violation {
    pub(super) vertex: usize,
    pub(super) distance: f64,
    pub(super) what: String,
}

pub(super) fn keep_worst(worst: &mut Option<Violation>, candidate: Violation) {
    if worst
        .as_ref()
        .is_none_or(|w| candidate.distance > w.distance)
    {
        *worst = Some(candidate);
    }
}

pub(super) fn fmt_point(p: &Point3<f64>) -> String {
    format!("({}, {}, {})", p.x, p.y, p.z)
}
