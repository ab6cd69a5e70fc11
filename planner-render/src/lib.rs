//! Pictures of configurations, ICS regions, plans and graphs, as SVG text.
//!
//! Every function here is pure: it takes the object, the gripper and the records to draw
//! and returns an SVG document as a `String`, so that pictures can be tested (parsed,
//! counted, compared with a golden file) without touching the disk. `planner render` and
//! `planner demo` (crate `planner-cli`) write them out.
//!
//! Output is deterministic: coordinates are written with two decimals (trailing zeros
//! trimmed), labels with a fixed number of decimals, elements in a fixed order, and
//! nothing depends on time or hashing.
//!
//! Conventions (`model.md`): gripper frame x right, y up, z up; the pictures seen from
//! above therefore flip y (SVG's y grows downwards). A pose maps mesh to gripper
//! coordinates as `p = R p_mesh + t`; a pin (q, r, k) stands at `(q pitch, r pitch)` with its
//! tip centre at `z = δ0 - k height_step`, and touches its face at the foot
//! `centre - ρ m` (m the face's outward normal in the gripper frame).
//!
//! Colours are the same in every picture: pins 1, 2, 3 (in increasing face order) are
//! vermillion, blue and green (Okabe–Ito, readable with the common colour-vision
//! deficiencies), the base face is purple, the immobilized point is black.

use std::fmt::Write as _;

use nalgebra::{Matrix3, Point3, Vector2, Vector3};
use planner_core::graph_file::{Graph, GraphMeta};
use planner_core::mesh::{MeshError, Polyhedron};
use planner_core::region;
pub use planner_core::region::IcsRegion;
use planner_core::Gripper;
use schemas::ConfigRecord;

/// Number of slices drawn in an ICS picture unless asked otherwise.
pub const DEFAULT_SLICES: usize = 24;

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

// ---------------------------------------------------------------------------------------
// A tiny SVG writer
// ---------------------------------------------------------------------------------------

/// A coordinate as written into the SVG: two decimals, trailing zeros trimmed, never "-0".
/// Fixed decimals keep the output identical across runs and platforms for a golden file.
fn num(v: f64) -> String {
    if !v.is_finite() {
        return "0".to_string();
    }
    let mut s = format!("{v:.2}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" {
        s = "0".to_string();
    }
    s
}

/// A number in a label with `decimals` decimals, never "-0.00", ∞ spelt out.
fn fixed(v: f64, decimals: usize) -> String {
    if v.is_infinite() {
        return if v > 0.0 { "∞" } else { "-∞" }.to_string();
    }
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// A length in a label: three decimals.
fn label(v: f64) -> String {
    fixed(v, 3)
}

/// An angle in radians as degrees with one decimal.
fn deg(rad: f64) -> String {
    fixed(rad.to_degrees(), 1)
}

fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "
text { font-family: 'DejaVu Sans', Helvetica, Arial, sans-serif; font-size: 12px; fill: #222; }
.title { font-size: 17px; font-weight: bold; }
.subtitle { font-size: 13px; fill: #444; }
.small { font-size: 10px; fill: #666; }
.mono { font-family: 'DejaVu Sans Mono', Menlo, Consolas, monospace; font-size: 11.5px; }
.bg { fill: #ffffff; }
.panel { fill: #fbfbfa; stroke: #d6d6d2; stroke-width: 1; }
.plate { fill: #f2f2ef; stroke: #c9c9c4; stroke-width: 1; }
.grid-pin { fill: none; stroke: #9a9a94; stroke-width: 1; }
.face { stroke: #3c3c3c; stroke-width: 1.2; stroke-linejoin: round; }
.ghost { fill: none; stroke: #7a7a7a; stroke-width: 1.3; stroke-dasharray: 4 3; }
.base-face { fill: none; stroke: #7b3294; stroke-width: 2.2; stroke-dasharray: 7 4; }
.edge-arrow { stroke: #7b3294; fill: #7b3294; stroke-width: 2; }
.pin { stroke: #1e1e1e; stroke-width: 1.2; }
.pin-old { fill: none; stroke-width: 1.6; stroke-dasharray: 3 2; }
.reach { stroke-width: 1.6; }
.foot { stroke: #ffffff; stroke-width: 1; }
.centroid { stroke: #111; stroke-width: 1.6; fill: none; }
.move { stroke: #111; fill: #111; stroke-width: 1.4; }
.axis { stroke: #444; stroke-width: 1; fill: none; }
.tick { stroke-width: 1.5; }
.gridline { stroke: #e2e2de; stroke-width: 0.8; }
.slice { stroke-width: 0.8; stroke-linejoin: round; }
.shadow { fill: #d9d9d4; stroke: none; }
.immobilized { fill: #111; stroke: #fff; stroke-width: 1.5; }
.sinusoid { fill: none; stroke: #333; stroke-width: 1.8; }
.jaw-line { stroke: #0072b2; stroke-width: 1.4; }
.jaw-critical { stroke: #d55e00; stroke-width: 1.2; stroke-dasharray: 5 3; }
.range { stroke: #e69f00; stroke-width: 5; stroke-linecap: round; opacity: 0.8; }
.bar { stroke: none; }
.halo { paint-order: stroke; stroke: #ffffff; stroke-width: 3.5px; stroke-linejoin: round; }
";

/// An SVG document being written.
struct Svg {
    out: String,
}

impl Svg {
    fn new(width: f64, height: f64, title: &str) -> Svg {
        let mut out = String::with_capacity(64 * 1024);
        let _ = write!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
             viewBox=\"0 0 {w} {h}\">\n<title>{t}</title>\n<style>{STYLE}</style>\n\
             <rect class=\"bg\" x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\"/>\n",
            w = num(width),
            h = num(height),
            t = escape(title)
        );
        Svg { out }
    }

    /// `<tag a="v" ...>`, or `<tag .../>` when `close` is set. Attribute values are
    /// escaped here, so callers pass plain text.
    fn tag(&mut self, name: &str, attrs: &[(&str, String)], close: bool) {
        self.out.push('<');
        self.out.push_str(name);
        for (k, v) in attrs {
            let _ = write!(self.out, " {k}=\"{}\"", escape(v));
        }
        self.out.push_str(if close { "/>\n" } else { ">\n" });
    }

    fn open(&mut self, name: &str, attrs: &[(&str, String)]) {
        self.tag(name, attrs, false);
    }

    fn close(&mut self, name: &str) {
        let _ = writeln!(self.out, "</{name}>");
    }

    fn group(&mut self, class: &str, id: Option<&str>) {
        let mut attrs = vec![("class", class.to_string())];
        if let Some(id) = id {
            attrs.push(("id", id.to_string()));
        }
        self.open("g", &attrs);
    }

    fn text(&mut self, x: f64, y: f64, class: &str, anchor: &str, content: &str) {
        let _ = writeln!(
            self.out,
            "<text x=\"{}\" y=\"{}\" class=\"{class}\" text-anchor=\"{anchor}\">{}</text>",
            num(x),
            num(y),
            escape(content)
        );
    }

    fn line(&mut self, a: (f64, f64), b: (f64, f64), class: &str, stroke: Option<&str>) {
        let mut attrs = vec![
            ("x1", num(a.0)),
            ("y1", num(a.1)),
            ("x2", num(b.0)),
            ("y2", num(b.1)),
            ("class", class.to_string()),
        ];
        if let Some(s) = stroke {
            attrs.push(("stroke", s.to_string()));
        }
        self.tag("line", &attrs, true);
    }

    fn circle(&mut self, c: (f64, f64), r: f64, class: &str, fill: Option<&str>) {
        let mut attrs = vec![
            ("cx", num(c.0)),
            ("cy", num(c.1)),
            ("r", num(r)),
            ("class", class.to_string()),
        ];
        if let Some(f) = fill {
            attrs.push(("fill", f.to_string()));
        }
        self.tag("circle", &attrs, true);
    }

    fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, class: &str, fill: Option<&str>) {
        let mut attrs = vec![
            ("x", num(x)),
            ("y", num(y)),
            ("width", num(w.max(0.0))),
            ("height", num(h.max(0.0))),
            ("class", class.to_string()),
        ];
        if let Some(f) = fill {
            attrs.push(("fill", f.to_string()));
        }
        self.tag("rect", &attrs, true);
    }

    /// A closed polygon; `extra` adds attributes (fill, data-*).
    fn polygon(&mut self, pts: &[(f64, f64)], class: &str, extra: &[(&str, String)]) {
        let mut attrs = vec![("points", points(pts)), ("class", class.to_string())];
        attrs.extend(extra.iter().cloned());
        self.tag("polygon", &attrs, true);
    }

    fn polyline(&mut self, pts: &[(f64, f64)], class: &str, extra: &[(&str, String)]) {
        let mut attrs = vec![("points", points(pts)), ("class", class.to_string())];
        attrs.extend(extra.iter().cloned());
        self.tag("polyline", &attrs, true);
    }

    /// A line from `a` to `b` with a filled triangular head at `b`, drawn as plain shapes
    /// so that every renderer shows the same head (markers differ between renderers).
    fn arrow(&mut self, a: (f64, f64), b: (f64, f64), class: &str, head: f64) {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        if len < 1e-9 {
            return;
        }
        let (ux, uy) = (dx / len, dy / len);
        let h = head.min(len * 0.6);
        let base = (b.0 - ux * h, b.1 - uy * h);
        self.line(a, base, class, None);
        let w = h * 0.45;
        let left = (base.0 - uy * w, base.1 + ux * w);
        let right = (base.0 + uy * w, base.1 - ux * w);
        self.polygon(&[b, left, right], class, &[]);
    }

    fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

fn points(pts: &[(f64, f64)]) -> String {
    let mut s = String::with_capacity(pts.len() * 14);
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{},{}", num(p.0), num(p.1));
    }
    s
}

/// `a` blended towards `b` by `t` (0 = a, 1 = b), both `#rrggbb`.
fn mix(a: &str, b: &str, t: f64) -> String {
    let parse = |h: &str| {
        let v = u32::from_str_radix(h.trim_start_matches('#'), 16).unwrap_or(0);
        [(v >> 16) & 255, (v >> 8) & 255, v & 255].map(f64::from)
    };
    let (ca, cb) = (parse(a), parse(b));
    let t = t.clamp(0.0, 1.0);
    let c: Vec<u32> = (0..3)
        .map(|i| (ca[i] + (cb[i] - ca[i]) * t).round() as u32)
        .collect();
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// The smallest 1-2-5 step (times a power of ten) at least `raw`.
fn nice_step(raw: f64) -> f64 {
    if raw <= 0.0 || !raw.is_finite() {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw * (1.0 - 1e-12))
        .unwrap_or(10.0 * mag)
}

/// Tick positions covering `[lo, hi]` at a 1-2-5 step giving about `target` ticks, and the
/// step.
fn ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64) {
    if hi <= lo || !lo.is_finite() || !hi.is_finite() {
        return (vec![lo], 1.0);
    }
    let step = nice_step((hi - lo) / target.max(1) as f64);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    ((first..=last).map(|i| i as f64 * step).collect(), step)
}

/// A tick label: as few decimals as the step needs.
fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    fixed(v, decimals)
}

// ---------------------------------------------------------------------------------------
// Placing a configuration
// ---------------------------------------------------------------------------------------

/// A configuration in gripper coordinates: what the top views draw.
struct Placed {
    /// The object's vertices.
    vertices: Vec<Point3<f64>>,
    /// Each face's outward normal.
    normals: Vec<Vector3<f64>>,
    /// Each pin's tip centre.
    pins: [Point3<f64>; 3],
    /// Each pin's contact point on its face.
    feet: [Point3<f64>; 3],
}

fn place(scene: &Scene, c: &ConfigRecord) -> Placed {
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
fn hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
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
struct TopView {
    scale: f64,
    x0: f64,
    y0: f64,
    xmin: f64,
    ymax: f64,
}

impl TopView {
    /// Fits the region `[xmin, xmax] × [ymin, ymax]` into the box at (x0, y0) of size
    /// `w × h`, centred, same scale on both axes.
    fn fit(b: [f64; 4], x0: f64, y0: f64, w: f64, h: f64) -> TopView {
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

    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.x0 + self.scale * (x - self.xmin),
            self.y0 + self.scale * (self.ymax - y),
        )
    }

    fn p(&self, p: &Point3<f64>) -> (f64, f64) {
        self.px(p.x, p.y)
    }
}

/// The region a top view must show: the pin grid and every placed object.
fn bounds(scene: &Scene, placed: &[&Placed]) -> [f64; 4] {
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
fn draw_plate(svg: &mut Svg, scene: &Scene, v: &TopView, labels: bool) {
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
fn draw_grid_pins(svg: &mut Svg, scene: &Scene, v: &TopView) {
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
fn draw_faces(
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
fn draw_base(svg: &mut Svg, scene: &Scene, c: &ConfigRecord, pl: &Placed, v: &TopView) {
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
fn draw_pins(svg: &mut Svg, scene: &Scene, c: &ConfigRecord, pl: &Placed, v: &TopView, tags: bool) {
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

fn pins_text(c: &ConfigRecord) -> String {
    (0..3)
        .map(|i| {
            format!(
                "{}:({},{},{})",
                c.faces[i], c.pins[i][0], c.pins[i][1], c.pins[i][2]
            )
        })
        .collect::<Vec<_>>()
        .join(" ")
}

// ---------------------------------------------------------------------------------------
// A configuration
// ---------------------------------------------------------------------------------------

/// A configuration seen from above: the pin grid, the object's upward faces (those touched
/// by pins tinted in the pin's colour), the base face's outline with an arrow along its
/// first edge, the three active pins with their contact points, and the pose and jaw
/// separations as text.
pub fn config_svg(scene: &Scene, id: u32, c: &ConfigRecord) -> Result<String, RenderError> {
    scene.check(id, c)?;
    let pl = place(scene, c);
    let (w, h) = (920.0, 620.0);
    let mut svg = Svg::new(w, h, &format!("configuration {id}"));
    svg.text(
        24.0,
        32.0,
        "title",
        "start",
        &format!("Configuration {id}, seen from above"),
    );
    svg.text(
        24.0,
        52.0,
        "subtitle",
        "start",
        &format!(
            "{} on the {}×{} gripper (pitch {} mm)",
            scene.object_name,
            scene.gripper.grid[0],
            scene.gripper.grid[1],
            fixed(scene.gripper.pitch, 1)
        ),
    );
    svg.rect(16.0, 64.0, 560.0, 540.0, "panel", None);
    let v = TopView::fit(bounds(scene, &[&pl]), 46.0, 76.0, 516.0, 504.0);
    svg.group("configuration", Some(&format!("config-{id}")));
    draw_plate(&mut svg, scene, &v, true);
    draw_faces(&mut svg, scene, c, &pl, &v, true);
    draw_base(&mut svg, scene, c, &pl, &v);
    draw_grid_pins(&mut svg, scene, &v);
    draw_pins(&mut svg, scene, c, &pl, &v, true);
    svg.close("g");

    let jaw_max = scene.gripper.jaw_max;
    let x = 600.0;
    let mut y = 92.0;
    let mut row = |svg: &mut Svg, class: &str, s: &str, dy: f64| {
        svg.text(x, y, class, "start", s);
        y += dy;
    };
    row(
        &mut svg,
        "subtitle",
        "Pose (base face's centroid and first edge)",
        20.0,
    );
    row(&mut svg, "mono", &format!("x  = {} mm", label(c.x)), 17.0);
    row(&mut svg, "mono", &format!("y  = {} mm", label(c.y)), 17.0);
    row(
        &mut svg,
        "mono",
        &format!("θ  = {}° ({} rad)", deg(c.theta), label(c.theta)),
        28.0,
    );
    row(&mut svg, "subtitle", "Jaw separation", 20.0);
    row(
        &mut svg,
        "mono",
        &format!("δ0 = {} mm (immobilized)", label(c.jaw)),
        17.0,
    );
    row(
        &mut svg,
        "mono",
        &format!("δ' = {} mm (usable)", label(c.jaw_usable(jaw_max))),
        17.0,
    );
    row(
        &mut svg,
        "mono",
        &format!("δ* = {} mm (critical)", label(c.jaw_critical)),
        28.0,
    );
    row(
        &mut svg,
        "subtitle",
        &format!("Base face {}, layer {}", c.base_face, c.layer),
        20.0,
    );
    row(&mut svg, "subtitle", "Pins (face: q, r, extension k)", 20.0);
    for (i, col) in PIN_COLOURS.iter().enumerate() {
        svg.circle((x + 6.0, y - 4.0), 5.5, "pin", Some(col));
        svg.text(
            x + 18.0,
            y,
            "mono",
            "start",
            &format!(
                "pin {}  face {}: ({}, {}, k={})",
                i + 1,
                c.faces[i],
                c.pins[i][0],
                c.pins[i][1],
                c.pins[i][2]
            ),
        );
        y += 18.0;
    }
    y += 16.0;
    svg.text(x, y, "subtitle", "start", "Legend");
    y += 20.0;
    svg.circle((x + 6.0, y - 4.0), 4.0, "grid-pin", None);
    svg.text(x + 18.0, y, "", "start", "retracted pin (grid cell)");
    y += 18.0;
    svg.circle((x + 6.0, y - 4.0), 3.2, "foot", Some("#555555"));
    svg.text(x + 18.0, y, "", "start", "contact point on the face");
    y += 18.0;
    svg.line((x, y - 4.0), (x + 14.0, y - 4.0), "base-face", None);
    svg.text(x + 18.0, y, "", "start", "base face (on the plate)");
    y += 18.0;
    svg.arrow((x, y - 4.0), (x + 14.0, y - 4.0), "edge-arrow", 7.0);
    svg.text(x + 18.0, y, "", "start", "base face's first edge (θ)");
    y += 18.0;
    svg.line((x + 2.0, y - 8.0), (x + 10.0, y), "centroid", None);
    svg.line((x + 2.0, y), (x + 10.0, y - 8.0), "centroid", None);
    svg.text(x + 18.0, y, "", "start", "base face's centroid (x, y)");
    y += 18.0;
    svg.rect(x, y - 11.0, 12.0, 12.0, "face", Some("#e3e6ea"));
    svg.text(x + 18.0, y, "", "start", "upward face (tinted: touched)");
    Ok(svg.finish())
}

// ---------------------------------------------------------------------------------------
// An ICS region
// ---------------------------------------------------------------------------------------

/// Samples the maximum ICS region of `c` with `slices` slices (at least 2), evenly spread
/// over the closed range of orientations at δ' (its ends, where T is a single point,
/// included); see [`planner_core::region::ics_region`].
pub fn ics_region(
    scene: &Scene,
    id: u32,
    c: &ConfigRecord,
    slices: usize,
) -> Result<IcsRegion, RenderError> {
    scene.check(id, c)?;
    region::ics_region(&scene.poly, &scene.gripper, c, slices).map_err(|e| RenderError::Config {
        id,
        reason: e.to_string(),
    })
}

/// An oblique (axonometric) view of (x, y, θ) space, θ vertical.
struct Oblique {
    centre: (f64, f64, f64),
    zscale: f64,
    cos_az: f64,
    sin_az: f64,
    cos_el: f64,
    sin_el: f64,
    scale: f64,
    origin: (f64, f64),
}

impl Oblique {
    /// Screen coordinates before fitting (x right, y up).
    fn raw(&self, x: f64, y: f64, theta: f64) -> (f64, f64) {
        let (dx, dy, dz) = (
            x - self.centre.0,
            y - self.centre.1,
            (theta - self.centre.2) * self.zscale,
        );
        let xr = dx * self.cos_az - dy * self.sin_az;
        let yr = dx * self.sin_az + dy * self.cos_az;
        (xr, dz * self.cos_el + yr * self.sin_el)
    }

    fn px(&self, x: f64, y: f64, theta: f64) -> (f64, f64) {
        let (u, w) = self.raw(x, y, theta);
        (
            self.origin.0 + self.scale * u,
            self.origin.1 - self.scale * w,
        )
    }

    /// The (x, y) direction that runs straight across the screen.
    fn across(&self) -> (f64, f64) {
        (self.cos_az, -self.sin_az)
    }
}

/// A configuration's maximum ICS region like the paper's Figure 11(c): the slices
/// T(δ', θ) stacked over the range of orientations in an oblique view of (x, y, θ), the
/// immobilized point marked; beside it the contact sinusoid in (θ, δ) with δ', δ* and the
/// range of orientations.
///
/// Each slice is a `<polygon class="slice">` with its θ in degrees as `data-theta`.
pub fn ics_svg(
    scene: &Scene,
    id: u32,
    c: &ConfigRecord,
    slices: usize,
) -> Result<String, RenderError> {
    let region = ics_region(scene, id, c, slices)?;
    let (w, h) = (1080.0, 660.0);
    let mut svg = Svg::new(w, h, &format!("ICS region of configuration {id}"));
    svg.text(
        24.0,
        32.0,
        "title",
        "start",
        &format!("Maximum ICS region of configuration {id}"),
    );
    svg.text(
        24.0,
        52.0,
        "subtitle",
        "start",
        &format!(
            "{} slices T(δ', θ) at δ' = {} mm across θ0 ± {}°: from anywhere inside, \
             closing the jaws brings the object to the immobilized pose",
            region.slices.len(),
            label(region.jaw_usable),
            deg(region.half_width)
        ),
    );
    svg.rect(16.0, 66.0, 640.0, 578.0, "panel", None);
    svg.rect(672.0, 66.0, 392.0, 578.0, "panel", None);
    draw_oblique(&mut svg, &region, (16.0, 66.0, 640.0, 578.0));
    draw_sinusoid(&mut svg, &region, (672.0, 66.0, 392.0, 578.0));
    Ok(svg.finish())
}

/// Slice colour: blue at the low end of the range, orange at the high end.
fn slice_colour(t: f64) -> String {
    if t < 0.5 {
        mix("#0072b2", "#7fb8a8", t * 2.0)
    } else {
        mix("#7fb8a8", "#e69f00", t * 2.0 - 1.0)
    }
}

fn draw_oblique(svg: &mut Svg, r: &IcsRegion, frame: (f64, f64, f64, f64)) {
    let (fx, fy, fw, fh) = frame;
    let (x0, y0, t0) = r.immobilized;
    let hw = r.half_width;
    let (tlo, thi) = (t0 - hw, t0 + hw);
    let mut b = [x0, x0, y0, y0];
    let mut widest: f64 = 0.0;
    for (_, tri) in &r.slices {
        for (i, p) in tri.iter().enumerate() {
            b = [b[0].min(p.x), b[1].max(p.x), b[2].min(p.y), b[3].max(p.y)];
            widest = widest.max((p - tri[(i + 1) % 3]).norm());
        }
    }
    let extent = (b[1] - b[0]).max(b[3] - b[2]).max(1e-3);
    // The stack drifts across (x, y) as θ turns (the object turns about its base centroid,
    // the pins stay put): look at it from the side of the drift, a little turned, so that
    // the slices spread across the picture instead of hiding one another.
    let drift = match (r.slices.first(), r.slices.last()) {
        (Some(a), Some(z)) => {
            let ca = (a.1[0] + a.1[1] + a.1[2]) / 3.0;
            let cz = (z.1[0] + z.1[1] + z.1[2]) / 3.0;
            cz - ca
        }
        _ => Vector2::zeros(),
    };
    let mut az = if drift.norm() > 0.05 * extent {
        -drift.y.atan2(drift.x) + 0.45
    } else {
        -0.6
    };
    // Of the two sides, the one from which x points to the right.
    if az.cos() < 0.0 {
        az += std::f64::consts::PI;
    }
    let el: f64 = 0.62;
    // θ gets room comparable to the region's size, whatever its range in radians.
    let height = extent.max(1.6 * widest);
    let zscale = if hw > 1e-9 { height / (2.0 * hw) } else { 1.0 };
    let mut view = Oblique {
        centre: ((b[0] + b[1]) / 2.0, (b[2] + b[3]) / 2.0, t0),
        zscale,
        cos_az: az.cos(),
        sin_az: az.sin(),
        cos_el: el.cos(),
        sin_el: el.sin(),
        scale: 1.0,
        origin: (0.0, 0.0),
    };
    let mut sb = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut grow = |(u, w): (f64, f64)| {
        sb = [sb[0].min(u), sb[1].max(u), sb[2].min(w), sb[3].max(w)];
    };
    for (theta, tri) in &r.slices {
        for p in tri {
            grow(view.raw(p.x, p.y, *theta));
            grow(view.raw(p.x, p.y, tlo));
        }
    }
    grow(view.raw(x0, y0, tlo));
    grow(view.raw(x0, y0, thi));
    // Room for the θ axis on the left and the key below.
    let (left, right, top, bottom) = (110.0, 40.0, 50.0, 120.0);
    view.scale = ((fw - left - right) / (sb[1] - sb[0]).max(1e-9))
        .min((fh - top - bottom) / (sb[3] - sb[2]).max(1e-9));
    let cx = fx + left + (fw - left - right) / 2.0;
    let cy = fy + top + (fh - top - bottom) / 2.0;
    view.origin = (
        cx - view.scale * (sb[0] + sb[1]) / 2.0,
        cy + view.scale * (sb[2] + sb[3]) / 2.0,
    );

    // Shadows of the slices on the plane θ = θ0 - half width: the region's footprint.
    svg.group("shadows", None);
    for (_, tri) in &r.slices {
        let pts: Vec<(f64, f64)> = tri.iter().map(|p| view.px(p.x, p.y, tlo)).collect();
        svg.polygon(&pts, "shadow", &[]);
    }
    svg.close("g");

    // The θ axis: vertical on the screen, left of the region, at the same depth as the
    // immobilized point so that its ticks read true there.
    let (ax, ay) = view.across();
    let u0 = view.raw(x0, y0, t0).0;
    let off = sb[0] - u0 - 28.0 / view.scale;
    let (xa, ya) = (x0 + ax * off, y0 + ay * off);
    svg.group("axes", None);
    svg.line(view.px(xa, ya, tlo), view.px(xa, ya, thi), "axis", None);
    let (tt, tstep) = ticks(tlo.to_degrees(), thi.to_degrees(), 6);
    for &td in &tt {
        let p = view.px(xa, ya, td.to_radians());
        svg.line((p.0 - 4.0, p.1), (p.0, p.1), "axis", None);
        svg.text(
            p.0 - 7.0,
            p.1 + 4.0,
            "small",
            "end",
            &format!("{}°", tick_label(td, tstep)),
        );
    }
    let top_axis = view.px(xa, ya, thi);
    svg.text(top_axis.0, top_axis.1 - 10.0, "", "middle", "θ");
    svg.close("g");

    // The θ line through the immobilized point, under the slices.
    svg.line(view.px(x0, y0, tlo), view.px(x0, y0, thi), "ghost", None);

    // Slices bottom to top: the view looks down, so higher slices are nearer and cover
    // lower ones.
    svg.group("slices", None);
    let n = r.slices.len();
    for (j, (theta, tri)) in r.slices.iter().enumerate() {
        let t = if n > 1 {
            j as f64 / (n - 1) as f64
        } else {
            0.5
        };
        let col = slice_colour(t);
        let pts: Vec<(f64, f64)> = tri.iter().map(|p| view.px(p.x, p.y, *theta)).collect();
        svg.polygon(
            &pts,
            "slice",
            &[
                ("fill", col.clone()),
                ("fill-opacity", "0.6".to_string()),
                ("stroke", mix(&col, "#000000", 0.4)),
                ("data-theta", num(theta.to_degrees())),
            ],
        );
    }
    svg.close("g");
    let p = view.px(x0, y0, t0);
    svg.circle(p, 5.0, "immobilized", None);
    svg.text(
        p.0 + 10.0,
        p.1 + 4.0,
        "halo",
        "start",
        &format!(
            "immobilized ({}, {}, {}°)",
            fixed(x0, 2),
            fixed(y0, 2),
            deg(t0)
        ),
    );

    // Key: true-length arrows along x and y (a round length of 40 to 100 pixels), and
    // the slice colours.
    let o = view.px(xa, ya, tlo);
    let step = |dx: f64, dy: f64| {
        let q = view.px(xa + dx, ya + dy, tlo);
        (q.0 - o.0, q.1 - o.1)
    };
    let unit = step(1.0, 0.0);
    let per_mm = unit.0.hypot(unit.1).max(1e-9);
    let len = nice_step(40.0 / per_mm);
    let (ex, ey) = (step(len, 0.0), step(0.0, len));
    let ox = fx + 30.0 + (-ex.0.min(ey.0).min(0.0));
    let oy = fy + fh - 26.0 - ex.1.max(ey.1).max(0.0);
    for (e, name) in [(ex, "x"), (ey, "y")] {
        svg.arrow((ox, oy), (ox + e.0, oy + e.1), "axis", 7.0);
        let l = e.0.hypot(e.1).max(1e-9);
        svg.text(
            ox + e.0 + 9.0 * e.0 / l,
            oy + e.1 + 9.0 * e.1 / l + 4.0,
            "small",
            "middle",
            name,
        );
    }
    let tx = ox + ex.0.max(ey.0).max(0.0) + 28.0;
    let ty = fy + fh - 44.0;
    svg.text(
        tx,
        ty,
        "small",
        "start",
        &format!(
            "arrows: {} mm along x and y; grey: the footprint in (x, y)",
            tick_label(len, len)
        ),
    );
    let sw = 14.0;
    for j in 0..8 {
        let t = f64::from(j) / 7.0;
        svg.rect(
            tx + sw * f64::from(j),
            ty + 10.0,
            sw,
            9.0,
            "bar",
            Some(&slice_colour(t)),
        );
    }
    svg.text(
        tx + sw * 8.0 + 8.0,
        ty + 19.0,
        "small",
        "start",
        &format!("slice colour: θ from {}° to {}°", deg(tlo), deg(thi)),
    );
}

fn draw_sinusoid(svg: &mut Svg, r: &IcsRegion, frame: (f64, f64, f64, f64)) {
    let (fx, fy, fw, fh) = frame;
    let (_, _, t0) = r.immobilized;
    let a = r.amplitude.max(1e-12);
    // Zoom on the bottom of the sinusoid: the range of orientations lives there, and at
    // full height (2A) a δ' a fraction of a millimetre above δ0 would not show.
    let s = (r.jaw_usable - r.jaw).max(1e-6 * (1.0 + a));
    let mut top = r.jaw + 1.6 * s;
    let crit_shown = r.jaw_critical.is_finite()
        && r.jaw_critical > r.jaw_usable + 1e-9
        && r.jaw_critical < r.jaw + 3.0 * s;
    if crit_shown {
        top = top.max(r.jaw + 1.25 * (r.jaw_critical - r.jaw));
    }
    let dlo = r.jaw - 0.25 * s;
    let rise = (top - r.jaw) / a;
    let half = if rise >= 2.0 {
        180.0
    } else {
        ((1.0 - rise).clamp(-1.0, 1.0).acos().to_degrees() * 1.25).clamp(2.0, 180.0)
    };
    let (px0, py0, pw, ph) = (fx + 62.0, fy + 50.0, fw - 84.0, fh - 200.0);
    let sx = |d: f64| px0 + pw * (d + half) / (2.0 * half);
    let sy = |delta: f64| py0 + ph * (top - delta) / (top - dlo);
    svg.text(
        fx + 16.0,
        fy + 26.0,
        "subtitle",
        "start",
        "Contact sinusoid: T(δ, θ) is not empty above it",
    );
    svg.group("sinusoid-plot", None);
    svg.open("clipPath", &[("id", "sinusoid-clip".to_string())]);
    svg.rect(px0, py0, pw, ph, "bg", None);
    svg.close("clipPath");
    svg.rect(px0, py0, pw, ph, "bg", None);
    let (dt, dstep) = ticks(dlo, top, 6);
    for &d in &dt {
        svg.line((px0, sy(d)), (px0 + pw, sy(d)), "gridline", None);
        svg.text(
            px0 - 6.0,
            sy(d) + 4.0,
            "small",
            "end",
            &tick_label(d, dstep),
        );
    }
    let (tt, tstep) = ticks(-half, half, 6);
    for &off in &tt {
        svg.line((sx(off), py0), (sx(off), py0 + ph), "gridline", None);
        svg.text(
            sx(off),
            py0 + ph + 15.0,
            "small",
            "middle",
            &format!("{}°", tick_label(off, tstep)),
        );
    }
    svg.text(px0 + pw / 2.0, py0 + ph + 34.0, "", "middle", "θ − θ0");
    svg.text(px0 - 44.0, py0 + ph / 2.0, "", "middle", "δ (mm)");
    let curve: Vec<(f64, f64)> = (0..=240)
        .map(|i| {
            let off = -half + 2.0 * half * f64::from(i) / 240.0;
            (sx(off), sy(r.jaw + a * (1.0 - off.to_radians().cos())))
        })
        .collect();
    svg.polyline(
        &curve,
        "sinusoid",
        &[("clip-path", "url(#sinusoid-clip)".to_string())],
    );
    svg.line(
        (px0, sy(r.jaw_usable)),
        (px0 + pw, sy(r.jaw_usable)),
        "jaw-line",
        None,
    );
    svg.text(px0 + pw - 4.0, sy(r.jaw_usable) - 10.0, "", "end", "δ'");
    if crit_shown {
        svg.line(
            (px0, sy(r.jaw_critical)),
            (px0 + pw, sy(r.jaw_critical)),
            "jaw-critical",
            None,
        );
        svg.text(px0 + pw - 4.0, sy(r.jaw_critical) - 6.0, "", "end", "δ*");
    }
    let hw = r.half_width.to_degrees().min(half);
    svg.line(
        (sx(-hw), sy(r.jaw_usable)),
        (sx(hw), sy(r.jaw_usable)),
        "range",
        None,
    );
    let n = r.slices.len();
    for (j, (theta, _)) in r.slices.iter().enumerate() {
        let t = if n > 1 {
            j as f64 / (n - 1) as f64
        } else {
            0.5
        };
        let x = sx((theta - t0).to_degrees());
        let y = sy(r.jaw_usable);
        svg.line((x, y - 7.0), (x, y + 7.0), "tick", Some(&slice_colour(t)));
    }
    svg.circle((sx(0.0), sy(r.jaw)), 5.0, "immobilized", None);
    svg.text(
        sx(0.0),
        sy(r.jaw) + 20.0,
        "small",
        "middle",
        &format!("(θ0, δ0) = ({}°, {})", deg(t0), label(r.jaw)),
    );
    svg.rect(px0, py0, pw, ph, "axis", None);
    svg.close("g");

    let mut y = py0 + ph + 64.0;
    let x = fx + 16.0;
    for s in [
        format!("δ0 = {} mm, A = {} mm", label(r.jaw), label(a)),
        format!("δ* = {} mm", label(r.jaw_critical)),
        format!("δ' = min(δ*, jaw_max) = {} mm", label(r.jaw_usable)),
        format!("range at δ': θ0 ± {}°", deg(r.half_width)),
        "orange bar: the range; ticks: the slices".to_string(),
    ] {
        svg.text(x, y, "mono", "start", &s);
        y += 17.0;
    }
}

// ---------------------------------------------------------------------------------------
// A plan
// ---------------------------------------------------------------------------------------

/// A plan like the paper's Figure 12: one panel per step a → b, each showing the grid, the
/// object at a's pose (dashed outline) and at b's pose (faces), a's pins (dashed rings)
/// and b's pins (filled), the base-face centroid's move, and the jaw separations
/// δ0(a) → δ_hi = max(δ0(a), δ'(b)) → δ0(b). `path` lists the configurations, start first;
/// `columns` panels go in a row.
///
/// Each panel is a `<g class="step" id="step-N">` (N from 1), so tools and tests can find
/// them.
pub fn plan_svg(
    scene: &Scene,
    path: &[(u32, ConfigRecord)],
    columns: usize,
) -> Result<String, RenderError> {
    for (id, c) in path {
        scene.check(*id, c)?;
    }
    let placed: Vec<Placed> = path.iter().map(|(_, c)| place(scene, c)).collect();
    let steps = path.len().saturating_sub(1);
    let cols = columns.clamp(1, 8).min(steps.max(1));
    let rows = steps.div_ceil(cols).max(1);
    let (pw, ph, text_h, gap) = (300.0, 290.0, 92.0, 14.0);
    let (left, top) = (16.0, 96.0);
    let w = (left * 2.0 + cols as f64 * pw + (cols as f64 - 1.0) * gap).max(900.0);
    let h = top + rows as f64 * (ph + text_h + gap) + 10.0;
    let (from, to) = match (path.first(), path.last()) {
        (Some(a), Some(b)) => (a.0, b.0),
        _ => (0, 0),
    };
    let mut svg = Svg::new(w, h, &format!("plan {from} to {to}"));
    svg.text(
        24.0,
        32.0,
        "title",
        "start",
        &format!(
            "Plan {from} → {to}: {steps} step{}",
            if steps == 1 { "" } else { "s" }
        ),
    );
    svg.text(
        24.0,
        52.0,
        "subtitle",
        "start",
        &format!(
            "{}; a step a → b opens the jaw to δ_hi, retracts a's pins, sets b's pins and closes to δ0(b)",
            scene.object_name
        ),
    );
    // Legend.
    let ly = 78.0;
    let mut lx = 24.0;
    svg.line((lx, ly - 4.0), (lx + 18.0, ly - 4.0), "ghost", None);
    svg.text(lx + 24.0, ly, "", "start", "object before (a)");
    lx += 150.0;
    svg.rect(lx, ly - 11.0, 14.0, 12.0, "face", Some("#e3e6ea"));
    svg.text(lx + 20.0, ly, "", "start", "object after (b)");
    lx += 140.0;
    svg.tag(
        "circle",
        &[
            ("cx", num(lx + 6.0)),
            ("cy", num(ly - 4.0)),
            ("r", "5.5".into()),
            ("class", "pin-old".into()),
            ("stroke", "#555555".into()),
        ],
        true,
    );
    svg.text(lx + 18.0, ly, "", "start", "a's pins");
    lx += 90.0;
    for (i, col) in PIN_COLOURS.iter().enumerate() {
        svg.circle(
            (lx + 6.0 + 13.0 * i as f64, ly - 4.0),
            5.5,
            "pin",
            Some(col),
        );
    }
    svg.text(lx + 44.0, ly, "", "start", "b's pins 1, 2, 3");
    lx += 160.0;
    svg.arrow((lx, ly - 4.0), (lx + 20.0, ly - 4.0), "move", 7.0);
    svg.text(lx + 26.0, ly, "", "start", "base centroid moves");

    if steps == 0 {
        svg.text(
            24.0,
            top + 30.0,
            "subtitle",
            "start",
            "start and goal are the same configuration: nothing to do",
        );
        return Ok(svg.finish());
    }
    let all: Vec<&Placed> = placed.iter().collect();
    let b = bounds(scene, &all);
    let jaw_max = scene.gripper.jaw_max;
    for s in 0..steps {
        let (ida, a) = &path[s];
        let (idb, bc) = &path[s + 1];
        let (pa, pb) = (&placed[s], &placed[s + 1]);
        let x = left + (s % cols) as f64 * (pw + gap);
        let y = top + (s / cols) as f64 * (ph + text_h + gap);
        svg.open(
            "g",
            &[
                ("class", "step".to_string()),
                ("id", format!("step-{}", s + 1)),
                ("data-from", ida.to_string()),
                ("data-to", idb.to_string()),
            ],
        );
        svg.rect(x, y, pw, ph + text_h, "panel", None);
        svg.text(
            x + 10.0,
            y + 20.0,
            "subtitle",
            "start",
            &format!("step {}: {ida} → {idb}", s + 1),
        );
        let v = TopView::fit(b, x + 8.0, y + 28.0, pw - 16.0, ph - 34.0);
        draw_plate(&mut svg, scene, &v, false);
        draw_faces(&mut svg, scene, bc, pb, &v, false);
        let outline: Vec<(f64, f64)> = hull(pa.vertices.iter().map(|p| v.p(p)).collect());
        svg.polygon(&outline, "ghost", &[]);
        draw_grid_pins(&mut svg, scene, &v);
        let r = (scene.gripper.pin_radius * v.scale).max(4.0);
        for (i, pin) in pa.pins.iter().enumerate() {
            let p = v.p(pin);
            svg.tag(
                "circle",
                &[
                    ("cx", num(p.0)),
                    ("cy", num(p.1)),
                    ("r", num(r + 2.5)),
                    ("class", "pin-old".into()),
                    ("stroke", mix(PIN_COLOURS[i], "#555555", 0.5)),
                ],
                true,
            );
        }
        draw_pins(&mut svg, scene, bc, pb, &v, false);
        let (ca, cb) = (v.px(a.x, a.y), v.px(bc.x, bc.y));
        if (ca.0 - cb.0).hypot(ca.1 - cb.1) > 3.0 {
            svg.arrow(ca, cb, "move", 8.0);
        } else {
            svg.circle(cb, 2.5, "move", None);
        }
        let hi = a.jaw.max(bc.jaw_usable(jaw_max));
        let ty = y + ph + 8.0;
        let lines = [
            format!("pins {}", pins_text(bc)),
            format!(
                "δ0 {} → δ_hi {} → δ0 {}",
                fixed(a.jaw, 2),
                fixed(hi, 2),
                fixed(bc.jaw, 2)
            ),
            format!(
                "δ'(b) {}  θ {}° → {}°",
                fixed(bc.jaw_usable(jaw_max), 2),
                deg(a.theta),
                deg(bc.theta)
            ),
            format!(
                "(x, y) ({}, {}) → ({}, {})",
                fixed(a.x, 2),
                fixed(a.y, 2),
                fixed(bc.x, 2),
                fixed(bc.y, 2)
            ),
        ];
        for (i, l) in lines.iter().enumerate() {
            svg.text(x + 10.0, ty + 18.0 * i as f64 + 6.0, "mono", "start", l);
        }
        svg.close("g");
    }
    Ok(svg.finish())
}

// ---------------------------------------------------------------------------------------
// The graph at a glance
// ---------------------------------------------------------------------------------------

/// The counts a graph picture shows, computed once from a mapped graph.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphSummary {
    /// Where the object came from.
    pub object: String,
    /// Edge method.
    pub method: String,
    /// Number of configurations.
    pub configs: usize,
    /// Number of edges.
    pub edges: usize,
    /// For each layer (by id): its base face and its number of configurations.
    pub layers: Vec<(u32, usize)>,
    /// Out-degree of every configuration, by id.
    pub out_degree: Vec<usize>,
    /// In-degree of every configuration, by id.
    pub in_degree: Vec<usize>,
    /// Sizes of the strongly connected components, largest first.
    pub scc_sizes: Vec<usize>,
    /// Sizes of the weakly connected components, largest first.
    pub wcc_sizes: Vec<usize>,
}

impl GraphSummary {
    /// Counts everything the picture needs; O(configurations + edges).
    pub fn of(g: &Graph) -> GraphSummary {
        let configs = g.configs();
        let nlayers = configs
            .iter()
            .map(|c| c.layer as usize + 1)
            .max()
            .unwrap_or(0);
        let mut layers = vec![(0u32, 0usize); nlayers];
        for c in configs {
            let l = &mut layers[c.layer as usize];
            l.0 = c.base_face;
            l.1 += 1;
        }
        let n = configs.len() as u32;
        let out_degree = (0..n).map(|i| g.successors(i).len()).collect();
        let in_degree = (0..n).map(|i| g.predecessors(i).len()).collect();
        let sizes = |ids: Vec<u32>| {
            let mut count = std::collections::BTreeMap::<u32, usize>::new();
            for i in ids {
                *count.entry(i).or_default() += 1;
            }
            let mut v: Vec<usize> = count.into_values().collect();
            v.sort_unstable_by(|a, b| b.cmp(a));
            v
        };
        let scc_sizes = sizes((0..n).filter_map(|i| g.scc(i)).collect());
        let wcc_sizes = sizes((0..n).filter_map(|i| g.wcc(i)).collect());
        GraphSummary {
            object: g.meta().object_source.clone(),
            method: g.meta().method.clone(),
            configs: configs.len(),
            edges: g.num_edges(),
            layers,
            out_degree,
            in_degree,
            scc_sizes,
            wcc_sizes,
        }
    }
}

/// Base-face colours of the layer chart (cycled).
const FACE_COLOURS: [&str; 8] = [
    "#0072b2", "#e69f00", "#009e73", "#cc79a7", "#56b4e9", "#d55e00", "#f0e442", "#000000",
];

/// What one bar chart shows.
struct Chart<'a> {
    class: &'a str,
    title: String,
    note: String,
    xlabel: &'a str,
    /// (value, fill) per bar.
    bars: Vec<Bar>,
    /// (bar index, label) of the x ticks.
    xticks: Vec<XTick>,
    /// Values on a log scale (the axis starts at ½, so that bars of 1 show).
    log: bool,
}

fn bar_chart(svg: &mut Svg, area: (f64, f64, f64, f64), c: &Chart) {
    let (x, y, w, h) = area;
    svg.group(&format!("chart {}", c.class), None);
    svg.rect(x, y, w, h, "panel", None);
    svg.text(x + 12.0, y + 22.0, "subtitle", "start", &c.title);
    if !c.note.is_empty() {
        svg.text(x + 12.0, y + 38.0, "small", "start", &c.note);
    }
    let (px, py, pw, ph) = (x + 58.0, y + 50.0, w - 76.0, h - 94.0);
    let vmax = c.bars.iter().map(|b| b.0).fold(0.0, f64::max).max(1.0);
    let floor = 0.5f64.log10();
    let tr = |v: f64| {
        if c.log {
            if v > 0.0 {
                v.log10() - floor
            } else {
                0.0
            }
        } else {
            v
        }
    };
    let (yt, ystep, top) = if c.log {
        let e = vmax.log10().ceil().max(1.0);
        let t: Vec<f64> = (0..=e as i32).map(|k| 10f64.powi(k)).collect();
        (t, 1.0, e - floor)
    } else {
        let (t, s) = ticks(0.0, vmax * 1.05, 5);
        (t, s, vmax * 1.05)
    };
    let sy = |v: f64| py + ph - ph * (tr(v).max(0.0) / top);
    for &v in &yt {
        svg.line((px, sy(v)), (px + pw, sy(v)), "gridline", None);
        svg.text(px - 6.0, sy(v) + 4.0, "small", "end", &tick_label(v, ystep));
    }
    let n = c.bars.len().max(1) as f64;
    let bw = pw / n;
    let inset = if bw > 4.0 { bw * 0.12 } else { 0.0 };
    for (i, (v, fill)) in c.bars.iter().enumerate() {
        if *v <= 0.0 {
            continue;
        }
        let bx = px + bw * i as f64 + inset;
        let top_y = sy(*v);
        svg.tag(
            "rect",
            &[
                ("x", num(bx)),
                ("y", num(top_y)),
                ("width", num((bw - 2.0 * inset).max(0.3))),
                ("height", num((py + ph - top_y).max(0.0))),
                ("class", "bar".to_string()),
                ("fill", fill.clone()),
                ("data-value", num(*v)),
            ],
            true,
        );
    }
    svg.line((px, py + ph), (px + pw, py + ph), "axis", None);
    svg.line((px, py), (px, py + ph), "axis", None);
    for (i, l) in &c.xticks {
        let tx = px + bw * (*i as f64 + 0.5);
        svg.line((tx, py + ph), (tx, py + ph + 4.0), "axis", None);
        svg.text(tx, py + ph + 16.0, "small", "middle", l);
    }
    svg.text(px + pw / 2.0, py + ph + 34.0, "", "middle", c.xlabel);
    svg.close("g");
}

/// A bar of a chart: its value and fill.
type Bar = (f64, String);

/// An x tick of a chart: the bar it stands under and its label.
type XTick = (usize, String);

/// A histogram of `values` in at most about `max_bins` bins of a 1-2-5 width: (bars, tick
/// labels, bin width).
fn histogram(values: &[usize], max_bins: usize, fill: &str) -> (Vec<Bar>, Vec<XTick>, usize) {
    let max = values.iter().copied().max().unwrap_or(0);
    let width = nice_step((max + 1) as f64 / max_bins.max(1) as f64).max(1.0) as usize;
    let bins = max / width + 1;
    let mut counts = vec![0usize; bins];
    for &v in values {
        counts[v / width] += 1;
    }
    let bars = counts
        .iter()
        .map(|&c| (c as f64, fill.to_string()))
        .collect();
    let every = nice_step(bins as f64 / 8.0).max(1.0) as usize;
    let xt = (0..bins)
        .step_by(every)
        .map(|b| (b, (b * width).to_string()))
        .collect();
    (bars, xt, width)
}

/// The first few sizes and how many components of size 1 there are, as a note.
fn sizes_note(sizes: &[usize]) -> String {
    let first: Vec<String> = sizes.iter().take(6).map(usize::to_string).collect();
    let singles = sizes.iter().filter(|&&n| n == 1).count();
    format!(
        "largest: {}{}; {} of a single configuration",
        first.join(", "),
        if sizes.len() > 6 { ", …" } else { "" },
        singles
    )
}

/// The graph at a glance: configurations per layer (coloured by base face), the out- and
/// in-degree distributions, and the sizes of the strongly and weakly connected components.
pub fn graph_svg(s: &GraphSummary) -> String {
    let (w, h) = (1100.0, 1090.0);
    let mut svg = Svg::new(w, h, "transition graph");
    svg.text(
        24.0,
        32.0,
        "title",
        "start",
        "The transition graph at a glance",
    );
    let largest = s.scc_sizes.first().copied().unwrap_or(0);
    let share = if s.configs > 0 {
        100.0 * largest as f64 / s.configs as f64
    } else {
        0.0
    };
    svg.text(
        24.0,
        54.0,
        "subtitle",
        "start",
        &format!(
            "{}: {} configurations in {} layers, {} edges ({})",
            s.object,
            s.configs,
            s.layers.len(),
            s.edges,
            s.method
        ),
    );
    svg.text(
        24.0,
        72.0,
        "subtitle",
        "start",
        &format!(
            "{} strongly connected components, the largest of {} configurations ({}%); {} weakly connected",
            s.scc_sizes.len(),
            largest,
            fixed(share, 1),
            s.wcc_sizes.len()
        ),
    );

    let bars: Vec<Bar> = s
        .layers
        .iter()
        .map(|(f, n)| {
            (
                *n as f64,
                FACE_COLOURS[*f as usize % FACE_COLOURS.len()].to_string(),
            )
        })
        .collect();
    let every = nice_step(s.layers.len() as f64 / 12.0).max(1.0) as usize;
    let xticks = (0..s.layers.len())
        .step_by(every)
        .map(|i| (i, i.to_string()))
        .collect();
    let mut faces: Vec<u32> = s.layers.iter().map(|l| l.0).collect();
    faces.sort_unstable();
    faces.dedup();
    let sizes: Vec<usize> = s.layers.iter().map(|l| l.1).collect();
    let layer_chart = Chart {
        class: "layers",
        title: "Configurations per layer (a layer: one position prototype, all its shifts and extensions)"
            .to_string(),
        note: format!(
            "colour: base face; mean {} per layer, largest {}",
            fixed(
                s.configs as f64 / s.layers.len().max(1) as f64,
                1
            ),
            sizes.iter().max().copied().unwrap_or(0)
        ),
        xlabel: "layer",
        bars,
        xticks,
        log: false,
    };
    bar_chart(&mut svg, (16.0, 86.0, 1068.0, 300.0), &layer_chart);
    let mut lx = 1084.0 - 12.0 - 96.0 * faces.len().min(8) as f64;
    for f in faces.iter().take(8) {
        svg.rect(
            lx,
            98.0,
            11.0,
            11.0,
            "bar",
            Some(FACE_COLOURS[*f as usize % FACE_COLOURS.len()]),
        );
        svg.text(
            lx + 15.0,
            108.0,
            "small",
            "start",
            &format!("base face {f}"),
        );
        lx += 96.0;
    }

    let mean = |v: &[usize]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<usize>() as f64 / v.len() as f64
        }
    };
    for (i, (name, values, fill, xlabel)) in [
        (
            "out-degree",
            &s.out_degree,
            "#0072b2",
            "successors of a configuration",
        ),
        (
            "in-degree",
            &s.in_degree,
            "#009e73",
            "predecessors of a configuration",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let (bars, xticks, bw) = histogram(values, 60, fill);
        let chart = Chart {
            class: name,
            title: format!("{}{} distribution", name[..1].to_uppercase(), &name[1..]),
            note: format!(
                "configurations per bin of {bw}; mean {}, max {}",
                fixed(mean(values), 1),
                values.iter().max().copied().unwrap_or(0)
            ),
            xlabel,
            bars,
            xticks,
            log: false,
        };
        bar_chart(
            &mut svg,
            (16.0 + 542.0 * i as f64, 402.0, 526.0, 320.0),
            &chart,
        );
    }

    for (i, (name, sizes, fill, title)) in [
        (
            "scc",
            &s.scc_sizes,
            "#cc79a7",
            "Strongly connected components",
        ),
        (
            "wcc",
            &s.wcc_sizes,
            "#e69f00",
            "Weakly connected components",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let shown = sizes.len().min(40);
        let bars = sizes[..shown]
            .iter()
            .map(|&n| (n as f64, fill.to_string()))
            .collect();
        // Ranks 1, then every multiple of a round step.
        let every = nice_step(shown as f64 / 8.0).max(1.0) as usize;
        let xticks = (0..shown)
            .filter(|k| *k == 0 || (k + 1) % every == 0)
            .map(|k| (k, (k + 1).to_string()))
            .collect();
        let chart = Chart {
            class: name,
            title: format!("{title}: {} (the {} largest)", sizes.len(), shown),
            note: sizes_note(sizes),
            xlabel: "rank (configurations, log scale)",
            bars,
            xticks,
            log: true,
        };
        bar_chart(
            &mut svg,
            (16.0 + 542.0 * i as f64, 738.0, 526.0, 336.0),
            &chart,
        );
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene::new(
            Polyhedron::bundled(),
            Gripper::bundled(),
            "bundled tetrahedron",
        )
    }

    #[test]
    fn numbers_are_fixed_and_trimmed() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(1.256), "1.26");
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(12.5), "12.5");
        assert_eq!(num(f64::NAN), "0");
        assert_eq!(label(-0.0001), "0.000");
        assert_eq!(fixed(f64::INFINITY, 2), "∞");
        assert_eq!(tick_label(-0.0, 1.0), "0");
        assert_eq!(tick_label(2.5, 0.5), "2.5");
    }

    #[test]
    fn ticks_cover_the_range() {
        let (t, step) = ticks(0.0, 97.0, 5);
        assert_eq!(t, vec![0.0, 20.0, 40.0, 60.0, 80.0]);
        assert_eq!(step, 20.0);
        assert_eq!(ticks(1.0, 1.0, 5).0.len(), 1);
        assert_eq!(nice_step(3.0), 5.0);
        assert_eq!(nice_step(0.013), 0.02);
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
    fn escape_text() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }

    #[test]
    fn histogram_bins_are_nice() {
        let (bars, _, width) = histogram(&[0, 1, 2, 150], 60, "#000000");
        assert_eq!(width, 5);
        assert_eq!(bars.len(), 31);
        assert_eq!(bars[0].0, 3.0);
        assert_eq!(bars[30].0, 1.0);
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
