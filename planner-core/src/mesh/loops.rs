//! Each group of coplanar triangles becomes a face: its boundary as one loop, without
//! collinear vertices, a convex polygon, and its plane.

use std::collections::{BTreeMap, BTreeSet};

use super::build::Mesh;
use super::error::{fmt_point, Violation};
use super::geometry::{newell_normal, turn};
use super::triangulate::Triangle;
use super::{Face, MeshError};

/// One face per group, in group order. Guarantees each face's loop is a single boundary,
/// counter-clockwise seen from outside, starts at its lowest vertex index, has only strict
/// corners and is convex within τ; its normal is the loop's unit Newell normal and its
/// offset the mean over the corners.
pub(super) fn faces(
    mesh: &Mesh,
    triangles: &[Triangle],
    groups: &[Vec<usize>],
) -> Result<Vec<Face>, MeshError> {
    groups
        .iter()
        .enumerate()
        .map(|(f, group)| face(mesh, triangles, f, group))
        .collect()
}

/// Face `f`, from its group of coplanar triangles.
fn face(mesh: &Mesh, triangles: &[Triangle], f: usize, group: &[usize]) -> Result<Face, MeshError> {
    let Mesh {
        vertices,
        tolerance,
        labels,
        ..
    } = *mesh;
    let name = labels.merged_face(f, triangles[group[0]].polygon);
    let reference = triangles[group[0]].normal;
    let mut loop_ = boundary_loop(group, triangles, mesh)
        .map_err(|what| labels.degenerate(format!("{name} {what}")))?;

    // Collinear vertices are no corners: a face keeps only the points where it turns.
    loop {
        let k = loop_.len();
        if k < 3 {
            return Err(labels.degenerate(format!(
                "{name} has zero area (its boundary is collinear within τ)"
            )));
        }
        let collinear = (0..k).find(|&i| {
            let (p, v, q) = (loop_[(i + k - 1) % k], loop_[i], loop_[(i + 1) % k]);
            turn(&vertices[p], &vertices[v], &vertices[q], &reference).abs() <= tolerance
        });
        match collinear {
            Some(i) => {
                loop_.remove(i);
            }
            None => break,
        }
    }
    let k = loop_.len();
    for i in 0..k {
        let (p, v, q) = (loop_[(i + k - 1) % k], loop_[i], loop_[(i + 1) % k]);
        let height = turn(&vertices[p], &vertices[v], &vertices[q], &reference);
        if height < -tolerance {
            return Err(labels.not_convex(
                tolerance,
                Violation {
                    vertex: v,
                    distance: -height,
                    what: format!(
                        "{} is a reflex corner of {name}: it lies {} inside the chord \
                         between its neighbours {} and {}",
                        fmt_point(&vertices[v]),
                        -height,
                        labels.vertex_number(p),
                        labels.vertex_number(q)
                    ),
                },
            ));
        }
    }
    let start = (0..k).min_by_key(|&i| loop_[i]).unwrap_or(0);
    loop_.rotate_left(start);

    let newell = newell_normal(loop_.iter().map(|&v| &vertices[v]));
    let length = newell.norm();
    if !length.is_normal() || newell.dot(&reference) <= 0.0 {
        return Err(labels.degenerate(format!(
            "{name}'s boundary does not turn counter-clockwise about its outward normal"
        )));
    }
    let normal = newell / length;
    let offset = loop_
        .iter()
        .map(|&v| normal.dot(&vertices[v].coords))
        .sum::<f64>()
        / k as f64;
    Ok(Face {
        loop_,
        normal,
        offset,
    })
}

/// The boundary of a group of coplanar, outward-oriented triangles as one loop, in the
/// triangles' direction (so counter-clockwise seen from outside).
fn boundary_loop(
    group: &[usize],
    triangles: &[Triangle],
    mesh: &Mesh,
) -> Result<Vec<usize>, String> {
    let Mesh {
        vertices, labels, ..
    } = *mesh;
    // Ordered, so that the vertex named in a refusal is the same on every run.
    let directed: BTreeSet<(usize, usize)> =
        group.iter().flat_map(|&t| triangles[t].edges()).collect();
    let mut next: BTreeMap<usize, usize> = BTreeMap::new();
    for &(a, b) in &directed {
        if !directed.contains(&(b, a)) && next.insert(a, b).is_some() {
            return Err(format!("touches itself at {}", labels.vertex(a, vertices)));
        }
    }
    let Some(&start) = next.keys().min() else {
        return Err("has no boundary".to_string());
    };
    let mut loop_ = vec![start];
    let mut current = start;
    loop {
        current = match next.get(&current) {
            Some(&v) => v,
            None => return Err("has a broken boundary".to_string()),
        };
        if current == start {
            break;
        }
        if loop_.len() >= next.len() {
            return Err("has a broken boundary".to_string());
        }
        loop_.push(current);
    }
    if loop_.len() != next.len() {
        return Err("has more than one boundary loop (a hole)".to_string());
    }
    Ok(loop_)
}
