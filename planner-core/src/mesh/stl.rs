//! STL, binary or ASCII: facets, each listing its own corners.

use nalgebra::Point3;

use super::error::Labels;
use super::text::{numbers, utf8};
use super::MeshError;

/// STL facets as the file lists them, each with its own copy of its corners: welding
/// them into shared vertices is the next step (`weld`).
pub(super) struct StlFacets {
    pub(super) facets: Vec<Vec<Point3<f64>>>,
    pub(super) labels: Labels,
}

/// Reads STL data, binary or ASCII (told apart by the binary layout's exact size, since
/// binary headers may also start with `solid`), facets numbered from 1. Guarantees finite
/// corners, and at least 3 corners a facet for ASCII (binary facets have 3).
pub(super) fn parse(bytes: &[u8], source: &str) -> Result<StlFacets, MeshError> {
    let (facets, facet_lines) = if is_binary(bytes) {
        (read_binary(bytes, source)?, None)
    } else if !bytes.trim_ascii_start().starts_with(b"solid") {
        let what = if bytes.len() >= 84 {
            let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]);
            format!(
                "neither ASCII STL (which starts with `solid`) nor binary STL (the file \
                 has {} bytes, a binary STL of {count} facets has {})",
                bytes.len(),
                84 + 50 * u64::from(count)
            )
        } else {
            format!(
                "neither ASCII STL (which starts with `solid`) nor binary STL (the file \
                 has {} bytes, shorter than the 84-byte binary header)",
                bytes.len()
            )
        };
        return Err(MeshError::Parse {
            file: source.to_string(),
            line: 1,
            what,
        });
    } else {
        let text = utf8(bytes, source)?;
        let (facets, lines) = read_ascii(text, source)?;
        (facets, Some(lines))
    };
    Ok(StlFacets {
        facets,
        labels: Labels {
            file: source.to_string(),
            vertex_base: 1,
            polygon_word: "facet",
            polygon_base: 1,
            polygon_lines: facet_lines,
        },
    })
}

/// A binary STL is an 80-byte header, a facet count and 50 bytes per facet; only the exact
/// size tells it apart from ASCII.
fn is_binary(bytes: &[u8]) -> bool {
    if bytes.len() < 84 {
        return false;
    }
    let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    count
        .checked_mul(50)
        .and_then(|b| b.checked_add(84))
        .is_some_and(|expected| expected == bytes.len())
}

/// The facets of a binary STL whose size `is_binary` has checked.
fn read_binary(bytes: &[u8], file: &str) -> Result<Vec<Vec<Point3<f64>>>, MeshError> {
    let f32_at = |chunk: &[u8], o: usize| {
        f64::from(f32::from_le_bytes([
            chunk[o],
            chunk[o + 1],
            chunk[o + 2],
            chunk[o + 3],
        ]))
    };
    let mut facets = Vec::new();
    for (i, chunk) in bytes[84..].chunks_exact(50).enumerate() {
        // Bytes 0..12 hold the facet normal, which is recomputed from the corners anyway.
        let facet: Vec<Point3<f64>> = (0..3)
            .map(|k| {
                let o = 12 + 12 * k;
                Point3::new(f32_at(chunk, o), f32_at(chunk, o + 4), f32_at(chunk, o + 8))
            })
            .collect();
        if !facet.iter().all(|p| p.coords.iter().all(|c| c.is_finite())) {
            return Err(MeshError::Degenerate {
                file: file.to_string(),
                what: format!("facet {} has a non-finite coordinate", i + 1),
            });
        }
        facets.push(facet);
    }
    Ok(facets)
}

/// ASCII facets and the line each starts on.
type FacetsAndLines = (Vec<Vec<Point3<f64>>>, Vec<usize>);

/// The facets of an ASCII STL, walked as a state machine over its keywords so that a
/// misplaced one is named with what was expected instead.
fn read_ascii(text: &str, file: &str) -> Result<FacetsAndLines, MeshError> {
    #[derive(Clone, Copy, PartialEq)]
    enum State {
        Outside,
        Solid,
        Facet,
        Loop,
        EndLoop,
    }
    let parse = |line: usize, what: String| MeshError::Parse {
        file: file.to_string(),
        line,
        what,
    };
    let mut state = State::Outside;
    let mut solids = 0;
    let mut facets = Vec::new();
    let mut lines = Vec::new();
    let mut current: Vec<Point3<f64>> = Vec::new();
    let mut facet_line = 0;
    let mut last_line = 1;
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        last_line = line;
        let mut tokens = raw.split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        let keyword = keyword.to_ascii_lowercase();
        match (state, keyword.as_str()) {
            (State::Outside, "solid") => state = State::Solid,
            (State::Solid, "endsolid") => {
                solids += 1;
                state = State::Outside;
            }
            (State::Solid, "facet") => {
                current.clear();
                facet_line = line;
                state = State::Facet;
            }
            (State::Facet, "outer") => {
                if !tokens
                    .next()
                    .is_some_and(|t| t.eq_ignore_ascii_case("loop"))
                {
                    return Err(parse(line, "expected `outer loop`".to_string()));
                }
                state = State::Loop;
            }
            (State::Loop, "vertex") => {
                let values = numbers(tokens)
                    .map_err(|t| parse(line, format!("vertex coordinate `{t}` is not a number")))?;
                if values.len() != 3 {
                    return Err(parse(
                        line,
                        format!("a vertex needs 3 coordinates, found {}", values.len()),
                    ));
                }
                if !values.iter().all(|c| c.is_finite()) {
                    return Err(parse(line, "non-finite vertex coordinate".to_string()));
                }
                current.push(Point3::new(values[0], values[1], values[2]));
            }
            (State::Loop, "endloop") => {
                if current.len() < 3 {
                    return Err(parse(
                        line,
                        format!("a facet needs at least 3 vertices, found {}", current.len()),
                    ));
                }
                state = State::EndLoop;
            }
            (State::EndLoop, "endfacet") => {
                facets.push(std::mem::take(&mut current));
                lines.push(facet_line);
                state = State::Solid;
            }
            (_, other) => {
                let expected = match state {
                    State::Outside => "`solid`",
                    State::Solid => "`facet` or `endsolid`",
                    State::Facet => "`outer loop`",
                    State::Loop => "`vertex` or `endloop`",
                    State::EndLoop => "`endfacet`",
                };
                return Err(parse(line, format!("expected {expected}, found `{other}`")));
            }
        }
    }
    if state != State::Outside || solids == 0 {
        return Err(parse(
            last_line,
            "unexpected end of file: the solid is not closed by `endsolid`".to_string(),
        ));
    }
    Ok((facets, lines))
}
