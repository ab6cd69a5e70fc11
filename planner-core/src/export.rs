//! The export that outside checks read: `configurations.json` and `edges.csv`, exactly as
//! `model.md` gives them.
//!
//! Numbers go through `serde_json`, which writes every `f64` in its shortest round-trip
//! form, so contacts can be re-checked to τ from the file.

use crate::graph_file::Graph;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Writing a file failed.
    #[error("cannot write {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// JSON encoding failed.
    #[error("cannot encode {path}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
}

#[derive(Serialize)]
struct ObjectOut<'a> {
    vertices: &'a [[f64; 3]],
    faces: &'a [Vec<u32>],
}

#[derive(Serialize)]
struct GripperOut {
    grid: [u32; 2],
    pitch: f64,
    pin_radius: f64,
    height_step: f64,
    max_extension: u32,
    jaw_min: f64,
    jaw_max: f64,
}

#[derive(Serialize)]
struct ConfigOut {
    id: u32,
    base_face: u32,
    faces: [u32; 3],
    pins: [[u32; 3]; 3],
    jaw: f64,
    jaw_critical: f64,
    x: f64,
    y: f64,
    theta: f64,
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
}

#[derive(Serialize)]
struct ExportOut<'a> {
    object: ObjectOut<'a>,
    gripper: GripperOut,
    configurations: Vec<ConfigOut>,
}

/// Write `dir/configurations.json` and `dir/edges.csv` for `graph`. Each file is written
/// to a temporary name and renamed, so a failed export leaves no half-written file.
pub fn export(graph: &Graph, dir: &Path) -> Result<(), ExportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let meta = graph.meta();
    let g = &meta.gripper;
    let out = ExportOut {
        object: ObjectOut {
            vertices: &meta.object.vertices,
            faces: &meta.object.faces,
        },
        gripper: GripperOut {
            grid: g.grid,
            pitch: g.pitch,
            pin_radius: g.pin_radius,
            height_step: g.height_step,
            max_extension: g.max_extension,
            jaw_min: g.jaw_min,
            jaw_max: g.jaw_max,
        },
        configurations: graph
            .configs()
            .iter()
            .enumerate()
            .map(|(id, c)| ConfigOut {
                id: id as u32,
                base_face: c.base_face,
                faces: c.faces,
                pins: c.pins,
                jaw: c.jaw,
                jaw_critical: c.jaw_critical,
                x: c.x,
                y: c.y,
                theta: c.theta,
                rotation: c.rotation,
                translation: c.translation,
            })
            .collect(),
    };
    let json_path = dir.join("configurations.json");
    write_atomic(&json_path, |w| {
        serde_json::to_writer(&mut *w, &out).map_err(|source| ExportError::Json {
            path: json_path.clone(),
            source,
        })?;
        w.write_all(b"\n").map_err(io(&json_path))
    })?;
    let csv_path = dir.join("edges.csv");
    write_atomic(&csv_path, |w| {
        w.write_all(b"from,to\n").map_err(io(&csv_path))?;
        for a in 0..graph.num_configs() as u32 {
            for &b in graph.successors(a) {
                writeln!(w, "{a},{b}").map_err(io(&csv_path))?;
            }
        }
        Ok(())
    })
}

/// Write through a buffered temporary file next to `path`, then rename it into place.
fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), ExportError>,
) -> Result<(), ExportError> {
    let io = |source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = path.with_extension("tmp");
    let file = std::fs::File::create(&tmp).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    let result = body(&mut w).and_then(|()| {
        let file = w.into_inner().map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)
    });
    match result {
        Ok(()) => std::fs::rename(&tmp, path).map_err(io),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}
