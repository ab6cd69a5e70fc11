//! The pictures: every SVG parses as XML and holds what it claims (three active pins a
//! configuration, one slice per requested θ, one panel a plan step, the graph's counts),
//! and one fixed configuration matches its golden files in `tests/golden/`.
//!
//! Regenerate the golden files after an intended change of the pictures with
//! `UPDATE_GOLDEN=1 cargo test --release -p planner-render --test render`, and look at
//! them (e.g. `rsvg-convert tests/golden/config.svg -o /tmp/config.png`) before committing.

use std::path::{Path, PathBuf};

use planner_core::graph_file::{write_graph, Graph, GraphData};
use planner_core::mesh::Polyhedron;
use planner_core::pipeline::{build, EdgeMethod, Quiet};
use planner_core::search::far_pair;
use planner_core::search::Searcher;
use planner_core::Gripper;
use planner_render::{self as render, GraphSummary, Scene};
use schemas::ConfigRecord;

fn scene() -> Scene {
    Scene::new(
        Polyhedron::bundled(),
        Gripper::bundled(),
        "bundled tetrahedron",
    )
}

/// Configuration 17625 of the bundled graph, written out so that the golden files depend
/// on the drawing code alone, not on the enumeration's numbering.
fn fixed_config() -> ConfigRecord {
    ConfigRecord {
        base_face: 0,
        faces: [1, 2, 3],
        pins: [[2, 0, 4], [3, 1, 4], [2, 1, 5]],
        layer: 117,
        jaw: 30.697041615344567,
        jaw_critical: 32.91486585064791,
        x: 25.220084679281456,
        y: 4.7799153207185405,
        theta: 0.7853981633974481,
        rotation: [
            [0.9659258262890682, 0.2588190451025209, 0.0],
            [-0.2588190451025209, 0.9659258262890682, 0.0],
            [0.0, 0.0, 1.0],
        ],
        translation: [5.701370925399274, -0.4501082669284351, 0.0],
    }
}

fn parse(svg: &str) -> roxmltree::Document<'_> {
    roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("not XML: {e}\n{svg}"))
}

/// Elements named `tag` whose class list contains `class`.
fn with_class<'a>(
    doc: &'a roxmltree::Document<'a>,
    tag: &str,
    class: &str,
) -> Vec<roxmltree::Node<'a, 'a>> {
    doc.descendants()
        .filter(|n| n.has_tag_name(tag))
        .filter(|n| {
            n.attribute("class")
                .is_some_and(|c| c.split_whitespace().any(|w| w == class))
        })
        .collect()
}

fn golden(name: &str, actual: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name);
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().expect("golden dir")).expect("create golden dir");
        std::fs::write(&path, actual).expect("write golden file");
        return;
    }
    let expected = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; create it with UPDATE_GOLDEN=1", path.display()));
    if expected != actual {
        let line = expected
            .lines()
            .zip(actual.lines())
            .position(|(a, b)| a != b)
            .map_or(expected.lines().count().min(actual.lines().count()), |i| i);
        panic!(
            "{} differs from the rendering, first at line {}:\n  golden: {:?}\n  actual: {:?}\n\
             (if the change is intended: UPDATE_GOLDEN=1 and look at the picture)",
            path.display(),
            line + 1,
            expected.lines().nth(line),
            actual.lines().nth(line)
        );
    }
}

#[test]
fn the_fixed_configuration_is_a_real_one() {
    // The literal above must stay an immobilizing configuration of the bundled inputs,
    // or the golden pictures would show nonsense.
    let sc = scene();
    let en = planner_core::grasp::enumerate(&sc.poly, &sc.gripper);
    let c = fixed_config();
    let found = en
        .configs
        .iter()
        .find(|e| e.base_face == c.base_face && e.faces == c.faces && e.pins == c.pins);
    let e = found.expect("the fixed configuration is enumerated");
    assert_eq!(e.layer, c.layer, "layer");
    assert!((e.jaw - c.jaw).abs() < 1e-9);
    assert!((e.x - c.x).abs() < 1e-9 && (e.y - c.y).abs() < 1e-9);
    assert!((e.theta - c.theta).abs() < 1e-9);
}

#[test]
fn golden_config_and_ics() {
    let sc = scene();
    let c = fixed_config();
    let config = render::config_svg(&sc, 17625, &c).expect("config picture");
    let ics = render::ics_svg(&sc, 17625, &c, render::DEFAULT_SLICES).expect("ICS picture");
    // Deterministic: the same input draws the same bytes.
    assert_eq!(
        config,
        render::config_svg(&sc, 17625, &c).expect("config picture")
    );
    golden("config.svg", &config);
    golden("ics.svg", &ics);
}

#[test]
fn a_configuration_shows_three_active_pins_on_the_grid() {
    let sc = scene();
    let en = planner_core::grasp::enumerate(&sc.poly, &sc.gripper);
    for (id, c) in en.configs.iter().enumerate().step_by(4099) {
        let svg = render::config_svg(&sc, id as u32, c).expect("config picture");
        let doc = parse(&svg);
        let pins = with_class(&doc, "g", "active-pin");
        assert_eq!(pins.len(), 3, "configuration {id}");
        for (i, p) in pins.iter().enumerate() {
            assert_eq!(p.attribute("data-pin"), Some((i + 1).to_string().as_str()));
            let cell = format!("{},{}", c.pins[i][0], c.pins[i][1]);
            assert_eq!(p.attribute("data-cell"), Some(cell.as_str()));
            assert_eq!(
                p.attribute("data-k"),
                Some(c.pins[i][2].to_string().as_str())
            );
        }
        let grid = with_class(&doc, "g", "grid");
        assert_eq!(grid.len(), 1);
        let cells = grid[0]
            .children()
            .filter(|n| n.has_tag_name("circle"))
            .count();
        assert_eq!(cells, 25, "every cell of the 5x5 grid");
        assert_eq!(with_class(&doc, "polygon", "base-face").len(), 1);
        // A tetrahedron on a face shows its three other faces from above.
        assert_eq!(with_class(&doc, "polygon", "face").len(), 3);
        assert!(svg.contains(&format!("Configuration {id},")));
    }
}

#[test]
fn an_ics_picture_has_the_slices_asked_for() {
    let sc = scene();
    let c = fixed_config();
    for n in [2usize, 7, 24, 60] {
        let svg = render::ics_svg(&sc, 1, &c, n).expect("ICS picture");
        let doc = parse(&svg);
        let slices = with_class(&doc, "polygon", "slice");
        assert_eq!(slices.len(), n);
        let region = render::ics_region(&sc, 1, &c, n).expect("region");
        let thetas: Vec<f64> = slices
            .iter()
            .map(|s| {
                s.attribute("data-theta")
                    .and_then(|t| t.parse().ok())
                    .expect("data-theta")
            })
            .collect();
        // Increasing, from one end of the range to the other.
        assert!(thetas.windows(2).all(|w| w[0] < w[1]));
        let (lo, hi) = (
            (c.theta - region.half_width).to_degrees(),
            (c.theta + region.half_width).to_degrees(),
        );
        assert!((thetas[0] - lo).abs() < 0.01 && (thetas[n - 1] - hi).abs() < 0.01);
        assert_eq!(with_class(&doc, "circle", "immobilized").len(), 2);
    }
    // Every slice's triangle contains the immobilized (x, y) at θ0 (the middle slice of an
    // odd count sits at θ0 exactly).
    let region = render::ics_region(&sc, 1, &c, 25).expect("region");
    let (_, tri) = region.slices[12];
    let p = nalgebra::Vector2::new(c.x, c.y);
    let side = |a: nalgebra::Vector2<f64>, b: nalgebra::Vector2<f64>| (b - a).perp(&(p - a));
    let s = [
        side(tri[0], tri[1]),
        side(tri[1], tri[2]),
        side(tri[2], tri[0]),
    ];
    assert!(
        s.iter().all(|&v| v >= -1e-9) || s.iter().all(|&v| v <= 1e-9),
        "{s:?}"
    );
}

/// Builds the bundled graph into `dir`.
fn bundled_graph(dir: &Path) -> PathBuf {
    let built = build(
        &Polyhedron::bundled(),
        &Gripper::bundled(),
        ("bundled tetrahedron", "bundled 5x5 gripper"),
        EdgeMethod::Dominance,
        &Quiet,
    );
    let path = dir.join("default.graph");
    let data = GraphData {
        meta: &built.meta,
        configs: &built.enumeration.configs,
        edges: &built.edges,
    };
    write_graph(&path, &data).expect("write graph");
    path
}

/// The pictures of a real graph: one panel per plan step, and the graph's counts.
#[test]
fn pictures_of_the_bundled_graph() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = bundled_graph(dir.path());
    let g = Graph::open(&path).expect("open graph");
    let sc = Scene::from_meta(g.meta()).expect("scene from the graph");
    assert_eq!(sc.poly.faces().len(), 4);

    // A plan of several steps, by the demo's own rule.
    let (from, to, steps) = far_pair(&g, 5).expect("a pair");
    assert!(steps >= 2, "the demo's pair is several steps apart");
    let plan = Searcher::new(&g).plan(from, to, None).expect("plan");
    assert_eq!(plan.steps() as u32, steps);
    let records: Vec<(u32, ConfigRecord)> = plan
        .path
        .iter()
        .map(|&id| (id, *g.config(id).expect("config")))
        .collect();
    let svg = render::plan_svg(&sc, &records, 3).expect("plan picture");
    let doc = parse(&svg);
    let panels = with_class(&doc, "g", "step");
    assert_eq!(panels.len(), plan.steps());
    for (i, p) in panels.iter().enumerate() {
        assert_eq!(p.attribute("id"), Some(format!("step-{}", i + 1).as_str()));
        assert_eq!(
            p.attribute("data-from"),
            Some(plan.path[i].to_string().as_str())
        );
        assert_eq!(
            p.attribute("data-to"),
            Some(plan.path[i + 1].to_string().as_str())
        );
        let pins = p
            .descendants()
            .filter(|n| n.attribute("class") == Some("active-pin"))
            .count();
        assert_eq!(pins, 3, "panel {} shows b's three pins", i + 1);
    }
    // A plan of no step draws no panel, and says so.
    let single = render::plan_svg(&sc, &records[..1], 3).expect("plan picture");
    assert!(with_class(&parse(&single), "g", "step").is_empty());

    // The graph's counts add up.
    let s = GraphSummary::of(&g);
    assert_eq!(s.configs, g.num_configs());
    assert_eq!(s.layers.iter().map(|l| l.1).sum::<usize>(), g.num_configs());
    assert_eq!(s.scc_sizes.len(), g.num_sccs());
    assert_eq!(s.scc_sizes.first().copied(), Some(g.largest_scc_len()));
    assert_eq!(s.wcc_sizes.iter().sum::<usize>(), g.num_configs());
    assert_eq!(s.out_degree.iter().sum::<usize>(), g.num_edges());
    let gsvg = render::graph_svg(&s);
    let gdoc = parse(&gsvg);
    for chart in ["layers", "out-degree", "in-degree", "scc", "wcc"] {
        assert_eq!(with_class(&gdoc, "g", chart).len(), 1, "chart {chart}");
    }
    let layer_bars = with_class(&gdoc, "g", "layers")[0]
        .descendants()
        .filter(|n| n.attribute("class") == Some("bar"))
        .count();
    assert_eq!(layer_bars, s.layers.iter().filter(|l| l.1 > 0).count());
}
