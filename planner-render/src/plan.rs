//! A plan, one panel a step, every panel at the same scale.

use schemas::ConfigRecord;

use crate::format::{deg, fixed, num};
use crate::scene::{
    bounds, draw_faces, draw_grid_pins, draw_pins, draw_plate, hull, place, Placed, RenderError,
    Scene, TopView, PIN_COLOURS,
};
use crate::svg::{mix, Svg};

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

/// b's pins as `face:(q,r,k)`, one per pin, for the line under a panel.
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
