//! A configuration seen from above, with its pose, jaw separations and pins as text.

use schemas::ConfigRecord;

use crate::format::{deg, fixed, label};
use crate::scene::{
    bounds, draw_base, draw_faces, draw_grid_pins, draw_pins, draw_plate, place, RenderError,
    Scene, TopView, PIN_COLOURS,
};
use crate::svg::Svg;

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
