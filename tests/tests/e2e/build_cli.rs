//! `planner build` as a user runs it: the distance-label options, checked through the
//! JSON summary and the file it writes.
//!
//! Needs the `planner` binary of the tests' profile (see the crate docs), or `PLANNER_BIN`.

use planner_core::graph_file::Graph;
use std::path::Path;
use std::process::Command;

/// Runs `planner build` on a small 3x3 gripper with `extra` arguments; the JSON summary.
fn build(dir: &Path, name: &str, extra: &[&str]) -> serde_json::Value {
    build_saying(dir, name, extra).0
}

/// [`build`], with what the build said on standard error.
fn build_saying(dir: &Path, name: &str, extra: &[&str]) -> (serde_json::Value, String) {
    let gripper = dir.join("g3.toml");
    std::fs::write(
        &gripper,
        "grid = [3, 3]\npitch = 10.0\npin_radius = 1.0\nheight_step = 4.0\n\
         max_extension = 20\njaw_min = 0.0\njaw_max = 100.0\njaw_speed = 20.0\n\
         pin_speed = 10.0\napproach_speed = 2.0\n",
    )
    .expect("write gripper");
    let out = dir.join(name);
    let mut args = vec![
        "build".to_string(),
        "--gripper".into(),
        gripper.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--json".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let run = Command::new(e2e_tests::workspace_bin("planner", "PLANNER_BIN"))
        .args(&args)
        .output()
        .expect("run planner build");
    assert!(
        run.status.success(),
        "planner build {args:?} failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    (
        serde_json::from_slice(&run.stdout).expect("JSON summary"),
        String::from_utf8_lossy(&run.stderr).into_owned(),
    )
}

#[test]
fn labels_by_default_none_on_request_and_never_part_of_them() {
    let _serial = e2e_tests::serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let with = build(dir.path(), "with.graph", &[]);
    let entries = with["label_entries"].as_u64().expect("label_entries");
    assert!(entries > 0, "{with}");
    assert!(with["labels_skipped"].is_null(), "{with}");
    assert!(
        with["search_plan_us"].is_null(),
        "labels answer plans: {with}"
    );
    let g = Graph::open(&dir.path().join("with.graph")).expect("open");
    assert!(g.has_labels());
    assert_eq!(g.num_label_entries() as u64, entries);

    for (name, extra) in [
        ("none.graph", &["--no-labels"][..]),
        ("zero.graph", &["--label-budget-mib", "0"][..]),
    ] {
        let without = build(dir.path(), name, extra);
        assert_eq!(without["label_entries"].as_u64(), Some(0), "{without}");
        let why = without["labels_skipped"].as_str().expect("a reason");
        assert!(why.contains("not asked for"), "{why}");
        // What a plan costs instead, timed on this graph.
        let us = without["search_plan_us"]
            .as_f64()
            .expect("a plan's cost by search");
        assert!(us > 0.0 && us < 1e6, "{without}");
        let g = Graph::open(&dir.path().join(name)).expect("open");
        assert!(!g.has_labels());
        // The same graph otherwise: the labels are only an index.
        assert_eq!(without["edges"], with["edges"]);
        assert_eq!(without["configurations"], with["configurations"]);
    }

    // A budget below what the labels need: none at all, with the reason, not a part.
    let need_mib = with["label_bytes"].as_u64().expect("label_bytes") >> 20;
    assert!(
        need_mib >= 2,
        "the test graph's labels should need more than 1 MiB: {with}"
    );
    let (small, said) = build_saying(dir.path(), "small.graph", &["--label-budget-mib", "1"]);
    assert_eq!(small["label_entries"].as_u64(), Some(0), "{small}");
    let why = small["labels_skipped"].as_str().expect("a reason");
    assert!(why.contains("budget"), "{why}");
    // Far below the need, the labels are refused by their estimate, before any is built,
    // and the build says so when it decides, not only in its summary.
    assert!(why.contains("estimated from"), "{why}");
    assert!(
        said.lines()
            .any(|l| l.starts_with(why) && l.contains("plans will be searched")),
        "the refusal on standard error as it is decided: {said}"
    );
    assert!(!Graph::open(&dir.path().join("small.graph"))
        .expect("open")
        .has_labels());
}

/// The bottom-plate rule as a user sees it: the stage table has its line, the JSON its
/// count, and no configuration in the export puts a tip centre below ρ.
#[test]
fn the_build_reports_and_applies_the_bottom_plate_rule() {
    let _serial = e2e_tests::serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let summary = build(dir.path(), "plate.graph", &["--no-labels"]);
    let dropped = summary["below_plate"].as_u64().expect("below_plate");
    assert!(
        dropped > 0,
        "the 3x3 test gripper reaches the plate: {summary}"
    );
    let bin = e2e_tests::workspace_bin("planner", "PLANNER_BIN");
    let table = Command::new(&bin)
        .args(["build", "--gripper"])
        .arg(dir.path().join("g3.toml"))
        .arg("--out")
        .arg(dir.path().join("plate2.graph"))
        .arg("--no-labels")
        .output()
        .expect("run planner build");
    let text = String::from_utf8_lossy(&table.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("below the plate"))
        .unwrap_or_else(|| panic!("no stage line for the rule:\n{text}"));
    assert!(line.contains(&dropped.to_string()), "{line}");

    let export = dir.path().join("export");
    let run = Command::new(&bin)
        .args(["export", "--graph"])
        .arg(dir.path().join("plate.graph"))
        .arg("--out")
        .arg(&export)
        .output()
        .expect("run planner export");
    assert!(run.status.success());
    let doc: serde_json::Value = serde_json::from_slice(
        &std::fs::read(export.join("configurations.json")).expect("configurations.json"),
    )
    .expect("JSON");
    let g = &doc["gripper"];
    let (rho, step) = (
        g["pin_radius"].as_f64().expect("pin_radius"),
        g["height_step"].as_f64().expect("height_step"),
    );
    let configs = doc["configurations"].as_array().expect("configurations");
    assert!(
        !configs.is_empty(),
        "the 3x3 test gripper holds the tetrahedron"
    );
    assert_eq!(
        configs.len() as u64,
        summary["configurations"].as_u64().expect("count")
    );
    let tau = 1e-9 * 54.41;
    for c in configs {
        let jaw = c["jaw"].as_f64().expect("jaw");
        for p in c["pins"].as_array().expect("pins") {
            let k = p[2].as_f64().expect("k");
            assert!(jaw - k * step >= rho - tau, "tip below ρ in {c}");
        }
    }
}
