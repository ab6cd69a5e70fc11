//! Wavefront OBJ: `v` and `f` statements, read line by line so that every refusal names
//! its line.

use nalgebra::Point3;

use super::error::Labels;
use super::soup::PolygonSoup;
use super::text::numbers;
use super::MeshError;

/// Reads OBJ text into a polygon soup, vertices and faces numbered from 1 as OBJ numbers
/// them. Guarantees every polygon has at least 3 vertices, all of them existing ones
/// (OBJ lets a face refer to vertices written after it, so the range is checked once the
/// whole file is read); the geometry is left to the pipeline. See
/// [`Polyhedron::from_obj_str`](super::Polyhedron::from_obj_str) for the statements
/// accepted.
pub(super) fn parse(text: &str, source: &str) -> Result<PolygonSoup, MeshError> {
    let parse = |line: usize, what: String| MeshError::Parse {
        file: source.to_string(),
        line,
        what,
    };
    let mut vertices = Vec::new();
    let mut polygons = Vec::new();
    let mut lines = Vec::new();
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut tokens = content.split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        match keyword {
            "v" => {
                let values = numbers(tokens)
                    .map_err(|t| parse(line, format!("vertex coordinate `{t}` is not a number")))?;
                // Beyond x y z, OBJ allows a weight or a colour; neither matters here.
                if !(3..=7).contains(&values.len()) {
                    return Err(parse(
                        line,
                        format!("a vertex needs 3 coordinates, found {}", values.len()),
                    ));
                }
                if !values.iter().all(|c| c.is_finite()) {
                    return Err(parse(line, "non-finite vertex coordinate".to_string()));
                }
                vertices.push(Point3::new(values[0], values[1], values[2]));
            }
            "f" => {
                let mut polygon = Vec::new();
                for token in tokens {
                    let index_text = token.split('/').next().unwrap_or("");
                    let index: i64 = index_text
                        .parse()
                        .map_err(|_| parse(line, format!("`{token}` is not a vertex reference")))?;
                    let resolved = if index > 0 {
                        // Checked against the final vertex count below: OBJ lets a face
                        // refer to vertices written after it.
                        (index - 1) as usize
                    } else if index < 0 {
                        let back = index.unsigned_abs() as usize;
                        if back > vertices.len() {
                            return Err(parse(
                                line,
                                format!(
                                    "relative vertex index {index} is out of range: only {} \
                                     vertices precede it",
                                    vertices.len()
                                ),
                            ));
                        }
                        vertices.len() - back
                    } else {
                        return Err(parse(
                            line,
                            "vertex index 0 is out of range: OBJ indices start at 1".to_string(),
                        ));
                    };
                    polygon.push(resolved);
                }
                if polygon.len() < 3 {
                    return Err(parse(
                        line,
                        format!("a face needs at least 3 vertices, found {}", polygon.len()),
                    ));
                }
                polygons.push(polygon);
                lines.push(line);
            }
            "vn" | "vt" | "vp" | "o" | "g" | "s" | "usemtl" | "mtllib" => {}
            other => return Err(parse(line, format!("unknown OBJ statement `{other}`"))),
        }
    }
    for (polygon, &line) in polygons.iter().zip(&lines) {
        if let Some(&v) = polygon.iter().find(|&&v| v >= vertices.len()) {
            return Err(parse(
                line,
                format!(
                    "vertex index {} is out of range: the file has {} vertices",
                    v + 1,
                    vertices.len()
                ),
            ));
        }
    }
    let labels = Labels {
        file: source.to_string(),
        vertex_base: 1,
        polygon_word: "face",
        polygon_base: 1,
        polygon_lines: Some(lines),
    };
    Ok(PolygonSoup {
        vertices,
        polygons,
        labels,
    })
}
