//! A capture: the observed pose box drawn inside the capturing configuration's ICS
//! slices T(δ', θ), one panel per orientation at the box's ends and centre.
//!
//! Seen from above in the coordinates of the base centroid (x right, y up), each panel
//! shows the slice of the region at one θ — the placements from which closing the jaws
//! brings the object to the configuration's pose — and the box's (x, y) rectangle at that
//! θ. The configuration captures the box when every rectangle lies inside its slice
//! (`model.md`, "Capture and robustness"); the margin printed is the box's.

use planner_core::pose::wrap_angle;
use planner_core::region::{self, contact_lines, triangle};
use schemas::ipc::PoseBox;
use schemas::ConfigRecord;

use crate::format::{deg, fixed, nice_step, tick_label};
use crate::scene::{RenderError, Scene};
use crate::svg::Svg;

/// A slice's vertices (x, y).
type Triangle = [(f64, f64); 3];

/// Fill of the slices (the ICS region's blue-green) and of the box (vermillion).
const SLICE_FILL: &str = "#7fb8a8";
const BOX_FILL: &str = "#d55e00";

/// The capture of `observed` by configuration `id` (record `c`), whose margin for the
/// box is `margin` (mm; negative when `c` does not capture it — the picture then shows
/// where the box leaves the region). Three panels, at θ − dθ, θ and θ + dθ (one when
/// dθ = 0). Each slice is a `<polygon class="slice">` and each rectangle a
/// `<polygon class="box">`, both with their θ in degrees as `data-theta`.
pub fn capture_svg(
    scene: &Scene,
    id: u32,
    c: &ConfigRecord,
    observed: &PoseBox,
    margin: f64,
) -> Result<String, RenderError> {
    scene.check(id, c)?;
    if observed.pose.base_face != c.base_face {
        return Err(RenderError::Config {
            id,
            reason: format!(
                "it rests on base face {}, the box on {}",
                c.base_face, observed.pose.base_face
            ),
        });
    }
    let lines = contact_lines(&scene.poly, &scene.gripper, c)
        .map_err(|e| RenderError::Config {
            id,
            reason: e.to_string(),
        })?
        .lines;
    let jaw_usable = c.jaw_usable(scene.gripper.jaw_max);
    let p = observed.pose;
    let thetas: Vec<f64> = if observed.dtheta > 0.0 {
        vec![
            p.theta - observed.dtheta,
            p.theta,
            p.theta + observed.dtheta,
        ]
    } else {
        vec![p.theta]
    };
    let rect = [
        (p.x - observed.dx, p.y - observed.dy),
        (p.x + observed.dx, p.y - observed.dy),
        (p.x + observed.dx, p.y + observed.dy),
        (p.x - observed.dx, p.y + observed.dy),
    ];
    // Each panel: θ and its slice (None where the lines are parallel or the slice empty).
    // Past the range of orientations the three lines still meet in pairs, but the
    // triangle they bound is the empty slice turned inside out (a point reflection of
    // a triangle, same orientation): only the range says whether a slice exists.
    let half_width = region::ics_region(&scene.poly, &scene.gripper, c, 2)
        .map_err(|e| RenderError::Config {
            id,
            reason: e.to_string(),
        })?
        .half_width;
    let panels: Vec<(f64, Option<Triangle>)> = thetas
        .iter()
        .map(|&t| {
            let inside = wrap_angle(t - c.theta).abs() <= half_width;
            let tri = triangle(&lines, t, jaw_usable)
                .filter(|_| inside)
                .map(|v| v.map(|q| (q.x, q.y)));
            (t, tri)
        })
        .collect();
    // One scale for every panel, fitted to the largest extent of slices and box.
    let mut b = [p.x, p.x, p.y, p.y];
    for (x, y) in rect
        .iter()
        .copied()
        .chain(panels.iter().filter_map(|(_, t)| *t).flatten())
        .chain(std::iter::once((c.x, c.y)))
    {
        b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
    }
    let extent = (b[1] - b[0]).max(b[3] - b[2]).max(1e-3) * 1.15;
    let (cx, cy) = ((b[0] + b[1]) / 2.0, (b[2] + b[3]) / 2.0);
    let (pw, ph, top) = (340.0, 340.0, 78.0);
    let w = 24.0 + panels.len() as f64 * (pw + 16.0) + 8.0;
    let h = top + ph + 96.0;
    let mut svg = Svg::new(w, h, &format!("capture by configuration {id}"));
    svg.text(
        24.0,
        32.0,
        "title",
        "start",
        &format!(
            "Capture by configuration {id}: margin {} mm",
            fixed(margin, 4)
        ),
    );
    svg.text(
        24.0,
        52.0,
        "subtitle",
        "start",
        &format!(
            "observed box ({}, {}, {}°) ± ({} mm, {} mm, {}°) inside the slices T(δ', θ) at \
             δ' = {} mm: wherever the object lies in it, closing brings it to ({}, {}, {}°)",
            fixed(p.x, 2),
            fixed(p.y, 2),
            deg(p.theta),
            fixed(observed.dx, 3),
            fixed(observed.dy, 3),
            deg(observed.dtheta),
            fixed(jaw_usable, 3),
            fixed(c.x, 2),
            fixed(c.y, 2),
            deg(c.theta)
        ),
    );
    let scale = (pw - 40.0) / extent;
    for (k, (theta, tri)) in panels.iter().enumerate() {
        let fx = 24.0 + k as f64 * (pw + 16.0);
        svg.rect(fx, top, pw, ph, "panel", None);
        let to_px = |(x, y): (f64, f64)| {
            (
                fx + pw / 2.0 + scale * (x - cx),
                top + ph / 2.0 - scale * (y - cy),
            )
        };
        let d = num_deg(*theta);
        match tri {
            Some(t) => {
                let pts: Vec<(f64, f64)> = t.iter().copied().map(to_px).collect();
                svg.polygon(
                    &pts,
                    "slice",
                    &[
                        ("fill", SLICE_FILL.to_string()),
                        ("fill-opacity", "0.6".to_string()),
                        ("stroke", "#2f6f5f".to_string()),
                        ("data-theta", d.clone()),
                    ],
                );
            }
            None => svg.text(
                fx + pw / 2.0,
                top + 24.0,
                "small",
                "middle",
                "no slice at this θ: outside the range of orientations",
            ),
        }
        let pts: Vec<(f64, f64)> = rect.iter().copied().map(to_px).collect();
        svg.polygon(
            &pts,
            "box",
            &[
                ("fill", BOX_FILL.to_string()),
                ("fill-opacity", "0.35".to_string()),
                ("stroke", BOX_FILL.to_string()),
                ("stroke-width", "1.6".to_string()),
                ("data-theta", d),
            ],
        );
        svg.circle(to_px((p.x, p.y)), 2.5, "immobilized", Some(BOX_FILL));
        svg.circle(to_px((c.x, c.y)), 4.0, "immobilized", None);
        svg.text(
            fx + 10.0,
            top + ph - 12.0,
            "mono",
            "start",
            &format!("θ = {}°", deg(*theta)),
        );
    }
    // Key: a round length of the scale, and what the marks are.
    let len = nice_step(60.0 / scale);
    let (kx, ky) = (24.0, top + ph + 30.0);
    svg.arrow((kx, ky), (kx + len * scale, ky), "axis", 6.0);
    svg.text(
        kx + len * scale + 8.0,
        ky + 4.0,
        "small",
        "start",
        &format!("{} mm", tick_label(len, len)),
    );
    svg.text(
        kx,
        ky + 26.0,
        "small",
        "start",
        "blue-green: the slice of the ICS region at that θ (base centroid positions); \
         vermillion: the observed box at that θ, its centre dotted; black: the \
         configuration's immobilized position",
    );
    svg.text(
        kx,
        ky + 44.0,
        "small",
        "start",
        "margin: the least, over the box and the three pins, of the pin's distance from \
         its face's plane less the pin radius",
    );
    Ok(svg.finish())
}

/// θ in degrees, as a `data-theta` attribute (two decimals).
fn num_deg(theta: f64) -> String {
    crate::format::num(theta.to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;
    use planner_core::capture::{CaptureIndex, PoseBox as LibBox};
    use planner_core::graph_file::{write_graph_with, Graph, GraphData, WriteOptions};
    use planner_core::pipeline::{build, EdgeMethod, Quiet};
    use planner_core::{Gripper, Polyhedron};

    /// Points of a polygon's `points` attribute.
    fn polygons(svg: &str, class: &str) -> Vec<Vec<(f64, f64)>> {
        svg.split("<polygon")
            .skip(1)
            .filter(|p| p.contains(&format!("class=\"{class}\"")))
            .map(|p| {
                let a = p.find("points=\"").expect("points") + 8;
                let e = a + p[a..].find('"').expect("end");
                p[a..e]
                    .split_whitespace()
                    .map(|xy| {
                        let (x, y) = xy.split_once(',').expect("x,y");
                        (x.parse().expect("x"), y.parse().expect("y"))
                    })
                    .collect()
            })
            .collect()
    }

    /// Whether `q` lies in the convex polygon `poly` (either orientation), within `eps`.
    fn inside(poly: &[(f64, f64)], q: (f64, f64), eps: f64) -> bool {
        let n = poly.len();
        let cross = |i: usize| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let (ex, ey) = (b.0 - a.0, b.1 - a.1);
            (ex * (q.1 - a.1) - ey * (q.0 - a.0)) / ex.hypot(ey).max(1e-12)
        };
        (0..n).all(|i| cross(i) >= -eps) || (0..n).all(|i| cross(i) <= eps)
    }

    /// The picture agrees with the capture index: for a box the configuration captures,
    /// every drawn rectangle corner lies inside the slice of its panel; for a box it does
    /// not capture (its margin negative), some corner lies outside. Drawn twice, the
    /// document is the same.
    #[test]
    fn the_box_lies_inside_the_slices_exactly_when_the_configuration_captures_it() {
        let (poly, gripper) = (Polyhedron::bundled(), Gripper::bundled());
        let built = build(&poly, &gripper, ("b", "b"), EdgeMethod::Dominance, &Quiet);
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("g.graph");
        let data = GraphData {
            meta: &built.meta,
            configs: &built.enumeration.configs,
            edges: &built.edges,
        };
        // Without distance labels: the index needs the configurations only.
        let opts = WriteOptions {
            label_budget_bytes: 0,
            ..WriteOptions::default()
        };
        write_graph_with(&path, &data, &opts).expect("write");
        let graph = Graph::open(&path).expect("open");
        let index = CaptureIndex::new(&graph).expect("index");
        let scene = Scene::new(poly, gripper, "tetrahedron");
        let (mut yes, mut no, mut beyond) = (0, 0, 0);
        for id in (0..graph.num_configs() as u32).step_by(4099) {
            let c = *graph.config(id).expect("config");
            for (d, dt) in [(0.05, 0.0), (0.2, 0.01), (1.5, 0.05), (0.05, 1.5)] {
                let pose = schemas::ipc::Pose {
                    base_face: c.base_face,
                    x: c.x + 0.05,
                    y: c.y,
                    theta: c.theta + 0.002,
                };
                let wire = PoseBox {
                    pose,
                    dx: d,
                    dy: d,
                    dtheta: dt,
                };
                let lib = LibBox::new(pose, d, d, dt).expect("box");
                let margin = index.box_margin(&lib, id).expect("margin");
                let svg = capture_svg(&scene, id, &c, &wire, margin).expect("svg");
                assert_eq!(
                    svg,
                    capture_svg(&scene, id, &c, &wire, margin).expect("svg")
                );
                let slices = polygons(&svg, "slice");
                let boxes = polygons(&svg, "box");
                assert_eq!(boxes.len(), if dt > 0.0 { 3 } else { 1 });
                if slices.len() < boxes.len() {
                    // A panel without a slice: the box leaves the range of orientations.
                    assert!(margin < 0.0, "{id}: a missing slice but margin {margin}");
                    no += 1;
                    beyond += 1;
                    continue;
                }
                // Coordinates are written to 0.01 px: allow that much.
                let all_in = slices
                    .iter()
                    .zip(&boxes)
                    .all(|(s, b)| b.iter().all(|&q| inside(s, q, 0.02)));
                let clearly = margin.abs() > 1e-3;
                if clearly {
                    assert_eq!(all_in, margin >= 0.0, "{id} ±{d}: margin {margin}");
                }
                if margin >= 0.0 {
                    yes += 1;
                } else {
                    no += 1;
                }
            }
        }
        assert!(yes > 0 && no > 0, "captured {yes}, not {no}");
        assert!(beyond > 0, "no box reached past a range of orientations");
    }
}
