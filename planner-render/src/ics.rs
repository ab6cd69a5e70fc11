//! A configuration's maximum ICS region: its slices T(δ', θ) stacked in an oblique view of
//! (x, y, θ), beside the contact sinusoid.
//!
//! The region is computed by [`planner_core::region`]; this module only draws it.

use nalgebra::Vector2;
use planner_core::region::{self, IcsRegion};
use schemas::ConfigRecord;

use crate::format::{deg, fixed, label, nice_step, num, tick_label, ticks};
use crate::scene::{RenderError, Scene};
use crate::svg::{mix, Svg};

/// Number of slices drawn in an ICS picture unless asked otherwise.
pub const DEFAULT_SLICES: usize = 24;

/// Samples the maximum ICS region of `c` with `slices` slices (at least 2), evenly spread
/// over the closed range of orientations at δ' (its ends, where T is a single point,
/// included), as [`planner_core::region::ics_region`] does; the record is checked against
/// the scene first, so that a corrupt one is refused with its id like every picture's.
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
