//! Broken meshes are refused, naming the file and the line, polygon, vertex or edge.

use nalgebra::Point3;

use super::{asset, data, load_text, read};
use super::{MeshError, Polyhedron};

#[test]
fn open_mesh_is_refused_naming_the_edge() {
    let text = read(&data("cube.obj")).replace("f 1 2 4\n", "");
    let err = load_text("open-cube.obj", &text).unwrap_err();
    let message = err.to_string();
    assert!(
        matches!(
            err,
            MeshError::NotClosed {
                a: 1,
                b: 2,
                count: 1,
                ..
            }
        ),
        "{message}"
    );
    assert!(message.contains("open-cube.obj"), "{message}");
    assert!(message.contains("edge 1-2"), "{message}");
}

#[test]
fn open_polygons_name_zero_based_vertices() {
    let p = Polyhedron::bundled();
    let polygons = vec![vec![2, 1, 0], vec![0, 1, 3], vec![1, 2, 3]];
    let err =
        Polyhedron::from_polygons(p.vertices().to_vec(), polygons, "three-faces").unwrap_err();
    let message = err.to_string();
    assert!(
        matches!(err, MeshError::NotClosed { a: 0, b: 2, .. }),
        "{message}"
    );
    assert!(message.starts_with("three-faces:"), "{message}");
}

#[test]
fn dented_cube_is_refused_as_not_convex() {
    let text = read(&data("cube.obj")).replace("v 30.0 30.0 30.0", "v 20.0 20.0 20.0");
    let err = load_text("dented-cube.obj", &text).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, MeshError::NotConvex { .. }), "{message}");
    assert!(message.contains("dented-cube.obj"), "{message}");
    assert!(message.contains("vertex"), "{message}");
    assert!(message.contains("outside the plane of face"), "{message}");
}

#[test]
fn dimpled_face_is_refused_as_not_convex() {
    let text = read(&data("cube-split-face.obj")).replace("v 15.0 15.0 30.0", "v 15.0 15.0 29.0");
    let err = load_text("dimpled.obj", &text).unwrap_err();
    let message = err.to_string();
    match &err {
        MeshError::NotConvex {
            vertex, distance, ..
        } => {
            assert!([2, 4, 6, 8].contains(vertex), "{message}");
            assert!(*distance > 0.1, "{message}");
        }
        _ => panic!("{message}"),
    }
    assert!(message.contains("dimpled.obj"), "{message}");
}

#[test]
fn coincident_vertices_are_refused() {
    let text = format!("{}v 1e-12 0 0\n", read(&asset("tetrahedron.obj")));
    let err = load_text("twins.obj", &text).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, MeshError::Degenerate { .. }), "{message}");
    assert!(message.contains("twins.obj"), "{message}");
    assert!(
        message.contains("vertex 1 ") && message.contains("vertex 5 "),
        "{message}"
    );
    assert!(message.contains("coincide"), "{message}");
}

#[test]
fn zero_area_face_is_refused_with_its_line() {
    let base = read(&asset("tetrahedron.obj"));
    let line = base.lines().count() + 2;
    let text = format!("{base}v 17.5 0 0\nf 1 5 2\n");
    let err = load_text("sliver.obj", &text).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, MeshError::Degenerate { .. }), "{message}");
    assert!(message.contains("sliver.obj"), "{message}");
    assert!(
        message.contains(&format!("face 5 (line {line})")),
        "{message}"
    );
    assert!(message.contains("zero area"), "{message}");
}

#[test]
fn repeated_vertex_in_a_polygon_is_refused() {
    let text = read(&asset("tetrahedron.obj")).replace("f 1 2 4", "f 1 2 4 2");
    let err = load_text("repeat.obj", &text).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, MeshError::Degenerate { .. }), "{message}");
    assert!(message.contains("repeat.obj"), "{message}");
    assert!(
        message.contains("face 2") && message.contains("vertex 2 "),
        "{message}"
    );
}

#[test]
fn unused_vertex_is_refused() {
    let text = format!("{}v 100 100 100\n", read(&asset("tetrahedron.obj")));
    let err = load_text("stray.obj", &text).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, MeshError::Degenerate { .. }), "{message}");
    assert!(
        message.contains("stray.obj") && message.contains("vertex 5 "),
        "{message}"
    );
}

#[test]
fn too_few_vertices_and_flat_meshes_are_refused() {
    let triangle = vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
    ];
    let err =
        Polyhedron::from_polygons(triangle, vec![vec![0, 1, 2], vec![0, 2, 1]], "tri").unwrap_err();
    assert!(matches!(err, MeshError::Degenerate { .. }), "{err}");
    assert!(err.to_string().contains("only 3 vertices"), "{err}");

    // A double-sided square: closed, but it bounds no volume.
    let square = vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(1.0, 1.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
    ];
    let err = Polyhedron::from_polygons(square, vec![vec![0, 1, 2, 3], vec![3, 2, 1, 0]], "sq")
        .unwrap_err();
    assert!(matches!(err, MeshError::Degenerate { .. }), "{err}");
    assert!(err.to_string().contains("centroid"), "{err}");
}

#[test]
fn garbage_line_is_refused_with_its_number() {
    let mut lines: Vec<String> = read(&asset("tetrahedron.obj"))
        .lines()
        .map(String::from)
        .collect();
    lines[2] = "hello world".to_string();
    let err = load_text("garbage.obj", &lines.join("\n")).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, MeshError::Parse { line: 3, .. }), "{message}");
    assert!(message.contains("garbage.obj:3:"), "{message}");
    assert!(message.contains("hello"), "{message}");
}

#[test]
fn bad_coordinates_and_references_are_refused() {
    let base = read(&asset("tetrahedron.obj"));
    let cases = [
        ("v 1 2 x", "`x`"),
        ("v 1 2", "3 coordinates"),
        ("f 1 2 0", "index 0"),
        ("f 1 2 -9", "-9"),
        ("f 1 2", "at least 3"),
        ("f 1 a 3", "`a`"),
    ];
    for (statement, needle) in cases {
        let text = format!("{base}{statement}\n");
        let err = load_text("bad.obj", &text).unwrap_err();
        let message = err.to_string();
        let line = base.lines().count() + 1;
        assert!(
            matches!(err, MeshError::Parse { line: l, .. } if l == line),
            "{message}"
        );
        assert!(message.contains(needle), "{statement}: {message}");
    }
}

#[test]
fn index_out_of_range_is_refused() {
    let text = read(&asset("tetrahedron.obj")).replace("f 2 3 4", "f 2 3 9");
    let line = text.lines().position(|l| l == "f 2 3 9").unwrap() + 1;
    let err = load_text("range.obj", &text).unwrap_err();
    let message = err.to_string();
    assert!(
        matches!(err, MeshError::Parse { line: l, .. } if l == line),
        "{message}"
    );
    assert!(message.contains(&format!("range.obj:{line}:")), "{message}");
    assert!(message.contains("index 9"), "{message}");

    let off = read(&data("cube.off")).replace("4 0 3 2 1", "4 0 3 2 8");
    let err = load_text("range.off", &off).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, MeshError::Parse { .. }), "{message}");
    assert!(
        message.contains("range.off") && message.contains("index 8"),
        "{message}"
    );
}

#[test]
fn unknown_extension_and_missing_file_are_refused() {
    let err = load_text("cube.ply", &read(&data("cube.obj"))).unwrap_err();
    let message = err.to_string();
    assert!(
        matches!(err, MeshError::UnsupportedExtension { .. }),
        "{message}"
    );
    assert!(
        message.contains("cube.ply") && message.contains("`ply`"),
        "{message}"
    );

    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.obj");
    let err = Polyhedron::load(&missing).unwrap_err();
    assert!(matches!(err, MeshError::Io { .. }), "{err}");
    assert!(err.to_string().contains("missing.obj"), "{err}");
}

#[test]
fn malformed_stl_is_refused() {
    let binary = std::fs::read(data("tetrahedron-binary.stl")).unwrap();
    let err = Polyhedron::from_stl_bytes(&binary[..binary.len() - 1], "cut.stl").unwrap_err();
    // The header starts with "solid", so the cut file is taken for ASCII and fails there.
    assert!(matches!(err, MeshError::Parse { .. }), "{err}");
    assert!(err.to_string().starts_with("cut.stl:"), "{err}");

    let mut headless = binary.clone();
    headless[..5].copy_from_slice(b"HEAD!");
    let err = Polyhedron::from_stl_bytes(&headless[..200], "short.stl").unwrap_err();
    assert!(matches!(err, MeshError::Parse { line: 1, .. }), "{err}");
    assert!(err.to_string().contains("binary STL"), "{err}");

    let text = read(&data("tetrahedron.stl")).replace("endloop", "endlop");
    let err = Polyhedron::from_stl_bytes(text.as_bytes(), "typo.stl").unwrap_err();
    assert!(matches!(err, MeshError::Parse { line: 7, .. }), "{err}");
    assert!(err.to_string().contains("`endlop`"), "{err}");

    let text = read(&data("tetrahedron.stl")).replacen("endfacet", "endfacet\n  facet normal 0 0 1\n    outer loop\n      vertex 0 0 0\n      vertex 35 0 0\n      vertex 35 0 0\n    endloop\n  endfacet", 1);
    let err = Polyhedron::from_stl_bytes(text.as_bytes(), "weld.stl").unwrap_err();
    assert!(matches!(err, MeshError::Degenerate { .. }), "{err}");
    assert!(err.to_string().contains("facet 2 (line 9)"), "{err}");
}
