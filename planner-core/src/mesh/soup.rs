//! The polygon soup every loader hands the pipeline.

use nalgebra::Point3;

use super::error::Labels;

/// Vertices and polygons as a file gives them, with the names its messages use.
pub(super) struct PolygonSoup {
    pub(super) vertices: Vec<Point3<f64>>,
    /// Indices into `vertices`, in either orientation.
    pub(super) polygons: Vec<Vec<usize>>,
    pub(super) labels: Labels,
}
