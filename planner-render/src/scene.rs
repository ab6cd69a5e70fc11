//! What every picture shares: the [`Scene`] drawn and the check of a record against it, a
//! configuration placed in gripper coordinates, the top view, and the drawing of plate,
//! grid, faces, base face and pins.

use nalgebra::{Matrix3, Point3, Vector3};
use planner_core::graph_file::GraphMeta;
use planner_core::mesh::{MeshError, Polyhedron};
use planner_core::Gripper;
use schemas::ConfigRecord;

use crate::svg::{mix, Svg};

/// The pins' colours, by pin index (pins are listed in increasing face number).
pub const PIN_COLOURS: [&str; 3] = ["#d55e00", "#0072b2", "#009e73"];

/// The base face's colour.
pub const BASE_COLOUR: &str = "#7b3294";

/// Why a picture could not be drawn.
#[derive(thiserror::Error, Debug)]
pub enum RenderError {
    /// The graph's object could not be rebuilt as a polyhedron.
    #[error("the graph's object is not a valid polyhedron")]
    Mesh(#[from] MeshError),
    /// A configuration does not fit the object or the gripper (a corrupt or foreign record).
    #[error("configuration {id}: {reason}")]
    Config {
        /// The configuration's id.
        id: u32,
        /// What does not fit.
        reason: String,
    },
}

/// The object and gripper every picture of one graph is drawn with.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The object, in mesh coordinates, faces numbered as in the graph.
    pub poly: Polyhedron,
    /// The gripper.
    pub gripper: Gripper,
    /// A short name of the object for titles (e.g. the graph's object source).
    pub object_name: String,
}

impl Scene {
    /// A scene of `poly` on `gripper`.
    pub fn new(poly: Polyhedron, gripper: Gripper, object_name: &str) -> Scene {
        Scene {
            poly,
            gripper,
            object_name: object_name.to_string(),
        }
    }

    /// The scene stored in a graph file's metadata.
    ///
    /// The faces are rebuilt from the stored loops; they are already maximal and in face
    /// order, so the rebuilt polyhedron numbers them as the graph does.
    pub fn from_meta(meta: &GraphMeta) -> Result<Scene, RenderError> {
        let poly = meta.object.polyhedron()?;
        Ok(Scene::new(poly, meta.gripper.clone(), &meta.object_source))
    }

    /// Checks that `c` names faces of the object and cells of the grid, and that its
    /// numbers are finite, so that drawing it cannot index out of bounds.
    pub fn check(&self, id: u32, c: &ConfigRecord) -> Result<(), RenderError> {
        let nf = self.poly.faces().len();
        let bad = |reason: String| Err(RenderError::Config { id, reason });
        if c.base_face as usize >= nf {
            return bad(format!(
                "base face {} but the object has {nf} faces",
                c.base_face
            ));
        }
        for (i, &f) in c.faces.iter().enumerate() {
            if f as usize >= nf || f == c.base_face {
                return bad(format!(
                    "pin {} touches face {f}, not a side face of the object",
                    i + 1
                ));
            }
        }
        for (i, p) in c.pins.iter().enumerate() {
            if p[0] >= self.gripper.grid[0] || p[1] >= self.gripper.grid[1] {
                return bad(format!(
                    "pin {} at cell ({}, {}) is off the grid",
                    i + 1,
                    p[0],
                    p[1]
                ));
            }
        }
        // δ* may be +∞ in a foreign file (an ICS that never opens); everything else must
        // be a real number for the geometry to mean something.
        let numbers = [c.jaw, c.x, c.y, c.theta];
        let pose = c.rotation.iter().flatten().chain(c.translation.iter());
        if numbers.iter().chain(pose).any(|v| !v.is_finite()) || c.jaw_critical.is_nan() {
            return bad("a number of the record is not finite".to_string());
        }
        Ok(())
    }
}

/// A configuration in gripper coordinates: what the top views draw.
pub(crate) struct Placed {
    /// The object's vertices.
    pub(crate) vertices: Vec<Point3<f64>>,
    /// Each face's outward normal.
    normals: Vec<Vector3<f64>>,
    /// Each pin's tip centre.
    pub(crate) pins: [Point3<f64>; 3],
    /// Each pin's contact point on its face.
    feet: [Point3<f64>; 3],
}

pub(crate) fn place(scene: &Scene, c: &ConfigRecord) -> Placed {
    let r = &c.rotation;
    let rot = Matrix3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    );
    let t = Vector3::new(c.translation[0], c.translation[1], c.translation[2]);
    let vertices = scene
        .poly
        .vertices()
        .iter()
        .map(|v| Point3::from(rot * v.coords + t))
        .collect();
    let normals: Vec<Vector3<f64>> = scene.poly.faces().iter().map(|f| rot * f.normal).collect();
    let g = &scene.gripper;
    let pins = std::array::from_fn(|i| {
        let [q, rr, k] = c.pins[i];
        let (x, y) = g.pin_xy(i64::from(q), i64::from(rr));
        Point3::new(x, y, c.jaw - f64::from(k) * g.height_step)
    });
    let feet = std::array::from_fn(|i| {
        let m = normals[c.faces[i] as usize];
        pins[i] - g.pin_radius * m
    });
    Placed {
        vertices,
        normals,
        pins,
        feet,
    }
}

/// The convex hull of `pts` (counter-clockwise), for the object's outline seen from above.
pub(crate) fn hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut h: Vec<(f64, f64)> = Vec::with_capacity(2 * pts.len());
    let forward: Vec<(f64, f64)> = pts.clone();
    let backward: Vec<(f64, f64)> = pts.into_iter().rev().collect();
    for chain in [forward, backward] {
        let start = h.len();
        for p in chain {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], p) <= 0.0 {
                h.pop();
            }
            h.push(p);
        }
        h.pop();
    }
    h
}

/// Maps gripper (x, y) in millimetres into a box of the picture, y flipped.
#[derive(Clone, Copy)]
pub(crate) struct TopView {
    pub(crate) scale: f64,
    x0: f64,
    y0: f64,
    xmin: f64,
    ymax: f64,
}

impl TopView {
    /// Fits the region `[xmin, xmax] × [ymin, ymax]` into the box at (x0, y0) of size
    /// `w × h`, centred, same scale on both axes.
    pub(crate) fn fit(b: [f64; 4], x0: f64, y0: f64, w: f64, h: f64) -> TopView {
        let [xmin, xmax, ymin, ymax] = b;
        let scale = (w / (xmax - xmin)).min(h / (ymax - ymin));
        let x0 = x0 + (w - scale * (xmax - xmin)) / 2.0;
        let y0 = y0 + (h - scale * (ymax - ymin)) / 2.0;
        TopView {
            scale,
            x0,
            y0,
            xmin,
            ymax,
        }
    }

    pub(crate) fn px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.x0 + self.scale * (x - self.xmin),
            self.y0 + self.scale * (self.ymax - y),
        )
    }

    pub(crate) fn p(&self, p: &Point3<f64>) -> (f64, f64) {
        self.px(p.x, p.y)
    }
}

/// The region a top view must show: the pin grid and every placed object.
pub(crate) fn bounds(scene: &Scene, placed: &[&Placed]) -> [f64; 4] {
    let g = &scene.gripper;
    let (gx, gy) = grid_extent(g);
    let pad = g.pitch * 0.5;
    let mut b = [-pad, gx + pad, -pad, gy + pad];
    for p in placed {
        for v in &p.vertices {
            b[0] = b[0].min(v.x);
            b[1] = b[1].max(v.x);
            b[2] = b[2].min(v.y);
            b[3] = b[3].max(v.y);
        }
    }
    let m = 0.04 * (b[1] - b[0]).max(b[3] - b[2]);
    [b[0] - m, b[1] + m, b[2] - m, b[3] + m]
}

/// Gripper (x, y) of the last pin of the grid.
fn grid_extent(g: &Gripper) -> (f64, f64) {
    g.pin_xy(
        i64::from(g.grid[0].max(1)) - 1,
        i64::from(g.grid[1].max(1)) - 1,
    )
}

/// The bottom plate under the pin grid, cells numbered along the bottom (q) and the left
/// (r) when `labels` is set.
pub(crate) fn draw_plate(svg: &mut Svg, scene: &Scene, v: &TopView, labels: bool) {
    let g = &scene.gripper;
    let (gx, gy) = grid_extent(g);
    let pad = g.pitch * 0.5;
    let (ax, ay) = v.px(-pad, gy + pad);
    let (bx, by) = v.px(gx + pad, -pad);
    svg.rect(ax, ay, bx - ax, by - ay, "plate", None);
    if labels {
        for q in 0..g.grid[0] {
            let (x, _) = g.pin_xy(i64::from(q), 0);
            let (px, py) = v.px(x, -pad);
            svg.text(px, py + 13.0, "small", "middle", &format!("q={q}"));
        }
        for rr in 0..g.grid[1] {
            let (_, y) = g.pin_xy(0, i64::from(rr));
            let (px, py) = v.px(-pad, y);
            svg.text(px - 4.0, py + 3.5, "small", "end", &format!("r={rr}"));
        }
    }
}

/// Every cell of the pin grid as a ring. The pins hang from the top plate, above the
/// object, so seen from above they are drawn over it.
pub(crate) fn draw_grid_pins(svg: &mut Svg, scene: &Scene, v: &TopView) {
    let g = &scene.gripper;
    let r = (g.pin_radius * v.scale).max(2.5);
    svg.group("grid", None);
    for q in 0..g.grid[0] {
        for rr in 0..g.grid[1] {
            let (x, y) = g.pin_xy(i64::from(q), i64::from(rr));
            svg.circle(v.px(x, y), r, "grid-pin", None);
        }
    }
    svg.close("g");
}

/// The object's faces that look up, shaded by slope; faces touched by pins tinted with the
/// pin's colour. Seen from above, a convex body's upward faces tile its outline, so they
/// need no depth sort.
pub(crate) fn draw_faces(
    svg: &mut Svg,
    scene: &Scene,
    c: &ConfigRecord,
    pl: &Placed,
    v: &TopView,
    numbers: bool,
) {
    svg.group("object", None);
    for (f, face) in scene.poly.faces().iter().enumerate() {
        let n = pl.normals[f];
        if n.z <= 1e-9 {
            continue;
        }
        let pts: Vec<(f64, f64)> = face.loop_.iter().map(|&i| v.p(&pl.vertices[i])).collect();
        let base = mix("#c3c9d2", "#eef0f3", n.z);
        let fill = match c.faces.iter().position(|&cf| cf as usize == f) {
            Some(i) => mix(PIN_COLOURS[i], &base, 0.72),
            None => base,
        };
        svg.polygon(
            &pts,
            "face",
            &[("fill", fill), ("data-face", f.to_string())],
        );
    }
    if numbers {
        for (f, face) in scene.poly.faces().iter().enumerate() {
            if pl.normals[f].z <= 1e-9 {
                continue;
            }
            let n = face.loop_.len() as f64;
            let (sx, sy) = face.loop_.iter().fold((0.0, 0.0), |(sx, sy), &i| {
                let p = v.p(&pl.vertices[i]);
                (sx + p.0, sy + p.1)
            });
            let (lx, mut ly) = (sx / n, sy / n + 4.0);
            // Step aside from a pin drawn over the label's spot.
            if pl.pins.iter().any(|p| {
                let q = v.p(p);
                (q.0 - lx).abs() < 26.0 && (q.1 - ly + 4.0).abs() < 12.0
            }) {
                ly += 16.0;
            }
            svg.text(lx, ly, "small", "middle", &format!("face {f}"));
        }
    }
    svg.close("g");
}

/// The base face's outline (dashed: it lies on the plate, under the object), an arrow
/// along its first edge, whose direction is the pose's θ, and its centroid, the pose's
/// (x, y).
pub(crate) fn draw_base(svg: &mut Svg, scene: &Scene, c: &ConfigRecord, pl: &Placed, v: &TopView) {
    let face = &scene.poly.faces()[c.base_face as usize];
    let pts: Vec<(f64, f64)> = face.loop_.iter().map(|&i| v.p(&pl.vertices[i])).collect();
    svg.group("base", None);
    svg.polygon(&pts, "base-face", &[]);
    if face.loop_.len() >= 2 {
        let a = pl.vertices[face.loop_[0]];
        let b = pl.vertices[face.loop_[1]];
        // Two thirds of the edge, so that the head does not hide the next corner.
        let tip = a + (b - a) * 0.66;
        svg.arrow(v.p(&a), v.p(&tip), "edge-arrow", 12.0);
    }
    let (cx, cy) = v.px(c.x, c.y);
    let s = 5.0;
    svg.line((cx - s, cy - s), (cx + s, cy + s), "centroid", None);
    svg.line((cx - s, cy + s), (cx + s, cy - s), "centroid", None);
    svg.close("g");
}

/// The three active pins: filled in their colours, each with the segment to its contact
/// point (the foot on its face) and the foot itself. Each is a `<g class="active-pin">`.
pub(crate) fn draw_pins(
    svg: &mut Svg,
    scene: &Scene,
    c: &ConfigRecord,
    pl: &Placed,
    v: &TopView,
    tags: bool,
) {
    let r = (scene.gripper.pin_radius * v.scale).max(4.5);
    for (i, col) in PIN_COLOURS.iter().enumerate() {
        let centre = v.p(&pl.pins[i]);
        let foot = v.p(&pl.feet[i]);
        svg.open(
            "g",
            &[
                ("class", "active-pin".to_string()),
                ("data-pin", (i + 1).to_string()),
                ("data-cell", format!("{},{}", c.pins[i][0], c.pins[i][1])),
                ("data-k", c.pins[i][2].to_string()),
            ],
        );
        svg.line(centre, foot, "reach", Some(col));
        svg.circle(centre, r, "pin", Some(col));
        svg.circle(foot, 3.2, "foot", Some(col));
        if tags {
            svg.text(
                centre.0 + r + 2.0,
                centre.1 - r - 1.0,
                "small",
                "start",
                &format!("{} k={}", i + 1, c.pins[i][2]),
            );
        }
        svg.close("g");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{config_svg, ics_svg};

    fn scene() -> Scene {
        Scene::new(
            Polyhedron::bundled(),
            Gripper::bundled(),
            "bundled tetrahedron",
        )
    }

    #[test]
    fn hull_of_a_square_with_an_inner_point() {
        let h = hull(vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
        ]);
        assert_eq!(h.len(), 4);
    }

    #[test]
    fn a_record_off_the_grid_is_refused() {
        let sc = scene();
        let en = planner_core::grasp::enumerate(&sc.poly, &sc.gripper);
        let mut c = en.configs[0];
        c.pins[1][0] = 99;
        assert!(matches!(
            config_svg(&sc, 7, &c),
            Err(RenderError::Config { id: 7, .. })
        ));
        let mut c = en.configs[0];
        c.base_face = 4;
        assert!(ics_svg(&sc, 7, &c, 4).is_err());
    }
}
