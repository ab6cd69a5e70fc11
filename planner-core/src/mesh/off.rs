//! OFF: a header, counts, vertex lines and face lines `k i1 .. ik`, read line by line so
//! that every refusal names its line.

use nalgebra::Point3;

use super::error::Labels;
use super::soup::PolygonSoup;
use super::text::numbers;
use super::MeshError;

/// Reads OFF text into a polygon soup, vertices and faces numbered from 0 as OFF numbers
/// them. Guarantees the counts are honoured, nothing follows the last face, and every
/// polygon has at least 3 vertices, all of them existing ones; the geometry is left to
/// the pipeline.
pub(super) fn parse(text: &str, source: &str) -> Result<PolygonSoup, MeshError> {
    let parse = |line: usize, what: String| MeshError::Parse {
        file: source.to_string(),
        line,
        what,
    };
    let last_line = text.lines().count().max(1);
    let eof = |what: String| parse(last_line, format!("unexpected end of file: {what}"));
    let mut lines = text.lines().enumerate().filter_map(|(k, raw)| {
        let content = raw.split('#').next().unwrap_or("").trim();
        (!content.is_empty()).then_some((k + 1, content))
    });

    let (line, header) = lines
        .next()
        .ok_or_else(|| eof("expected the `OFF` header".to_string()))?;
    let mut tokens = header.split_whitespace();
    match tokens.next() {
        Some("OFF") => {}
        Some(other) => {
            return Err(parse(
                line,
                format!("expected the `OFF` header, found `{other}`"),
            ))
        }
        None => return Err(parse(line, "expected the `OFF` header".to_string())),
    }
    let rest: Vec<&str> = tokens.collect();
    let (count_line, counts) = if rest.is_empty() {
        let (l, c) = lines
            .next()
            .ok_or_else(|| eof("expected the vertex, face and edge counts".to_string()))?;
        (l, c.split_whitespace().collect())
    } else {
        (line, rest)
    };
    let counts: Vec<usize> = counts
        .iter()
        .map(|t| t.parse::<usize>())
        .collect::<Result<_, _>>()
        .ok()
        .filter(|c: &Vec<usize>| (2..=3).contains(&c.len()))
        .ok_or_else(|| {
            parse(
                count_line,
                format!(
                    "expected the counts `vertices faces edges`, found `{}`",
                    counts.join(" ")
                ),
            )
        })?;
    let (vertex_count, face_count) = (counts[0], counts[1]);

    let mut vertices = Vec::new();
    for i in 0..vertex_count {
        let (l, content) = lines
            .next()
            .ok_or_else(|| eof(format!("expected {vertex_count} vertices, found {i}")))?;
        let values = numbers(content.split_whitespace())
            .map_err(|t| parse(l, format!("vertex coordinate `{t}` is not a number")))?;
        if values.len() < 3 {
            return Err(parse(
                l,
                format!("a vertex needs 3 coordinates, found {}", values.len()),
            ));
        }
        if !values[..3].iter().all(|c| c.is_finite()) {
            return Err(parse(l, "non-finite vertex coordinate".to_string()));
        }
        vertices.push(Point3::new(values[0], values[1], values[2]));
    }

    let mut polygons = Vec::new();
    let mut polygon_lines = Vec::new();
    for j in 0..face_count {
        let (l, content) = lines
            .next()
            .ok_or_else(|| eof(format!("expected {face_count} faces, found {j}")))?;
        let tokens: Vec<&str> = content.split_whitespace().collect();
        let k: usize = tokens[0]
            .parse()
            .map_err(|_| parse(l, format!("`{}` is not a vertex count", tokens[0])))?;
        if k < 3 {
            return Err(parse(
                l,
                format!("a face needs at least 3 vertices, found {k}"),
            ));
        }
        if tokens.len() < 1 + k {
            return Err(parse(
                l,
                format!("the face lists {} of its {k} vertices", tokens.len() - 1),
            ));
        }
        // Tokens after the k indices are an optional colour.
        let mut polygon = Vec::with_capacity(k);
        for t in &tokens[1..=k] {
            let v: usize = t
                .parse()
                .map_err(|_| parse(l, format!("`{t}` is not a vertex index")))?;
            if v >= vertex_count {
                return Err(parse(
                    l,
                    format!(
                        "vertex index {v} is out of range: the file has {vertex_count} \
                         vertices (numbered from 0)"
                    ),
                ));
            }
            polygon.push(v);
        }
        polygons.push(polygon);
        polygon_lines.push(l);
    }
    if let Some((l, content)) = lines.next() {
        return Err(parse(
            l,
            format!("unexpected `{content}` after the last face"),
        ));
    }
    let labels = Labels {
        file: source.to_string(),
        vertex_base: 0,
        polygon_word: "face",
        polygon_base: 0,
        polygon_lines: Some(polygon_lines),
    };
    Ok(PolygonSoup {
        vertices,
        polygons,
        labels,
    })
}
