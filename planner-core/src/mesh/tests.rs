//! The loaders' promises, checked on the sample meshes (here), on broken meshes
//! (`refused`) and on random convex polytopes (`random`).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};

use super::geometry::{newell_normal, turn};
use super::{MeshError, Polyhedron};

mod random;
mod refused;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../assets")
        .join(name)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).expect("test data is readable")
}

/// Loads `text` from a file called `name` in a fresh directory, so that messages can
/// be checked for the file name.
fn load_text(name: &str, text: &str) -> Result<Polyhedron, MeshError> {
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = dir.path().join(name);
    std::fs::write(&path, text).expect("write test mesh");
    Polyhedron::load(&path)
}

/// Every invariant the loader promises, for any successfully loaded polyhedron.
fn check_polyhedron(p: &Polyhedron) {
    let tol = p.tolerance();
    let vertices = p.vertices();
    let center = Point3::from(
        vertices.iter().fold(Vector3::zeros(), |s, v| s + v.coords) / vertices.len() as f64,
    );
    let mut directed = HashSet::new();
    let mut corners = HashSet::new();
    for (f, face) in p.faces().iter().enumerate() {
        assert!(
            (face.normal.norm() - 1.0).abs() < 1e-12,
            "face {f} normal not unit"
        );
        let k = face.loop_.len();
        assert!(k >= 3, "face {f} has {k} corners");
        assert_eq!(
            face.loop_[0],
            *face.loop_.iter().min().unwrap(),
            "face {f} start"
        );
        for &v in &face.loop_ {
            let d = face.normal.dot(&vertices[v].coords) - face.offset;
            assert!(
                d.abs() <= 10.0 * tol,
                "corner {v} off face {f}'s plane by {d}"
            );
        }
        for (v, q) in vertices.iter().enumerate() {
            let d = face.normal.dot(&q.coords) - face.offset;
            assert!(d <= tol, "vertex {v} lies {d} outside face {f}");
        }
        // Outward: the interior lies behind the plane.
        assert!(
            face.normal.dot(&center.coords) - face.offset < -tol,
            "face {f} inward"
        );
        // Counter-clockwise from outside: the loop's own Newell normal agrees.
        let newell = newell_normal(face.loop_.iter().map(|&v| &vertices[v])).normalize();
        assert!(
            (newell - face.normal).norm() < 1e-9,
            "face {f} loop not CCW"
        );
        for i in 0..k {
            let (a, b, c) = (
                face.loop_[(i + k - 1) % k],
                face.loop_[i],
                face.loop_[(i + 1) % k],
            );
            let h = turn(&vertices[a], &vertices[b], &vertices[c], &face.normal);
            assert!(h > tol, "face {f} corner {b} not strictly convex ({h})");
            assert!(directed.insert((b, c)), "directed edge {b}-{c} twice");
            corners.insert(b);
        }
        let c = p.face_centroid(f);
        assert!((face.normal.dot(&c.coords) - face.offset).abs() <= 10.0 * tol);
        for i in 0..k {
            let (a, b) = (vertices[face.loop_[i]], vertices[face.loop_[(i + 1) % k]]);
            assert!(
                turn(&a, &b, &c, &face.normal) > 0.0,
                "centroid of {f} outside"
            );
        }
    }
    for &(a, b) in &directed {
        assert!(directed.contains(&(b, a)), "edge {a}-{b} has one face");
    }
    let (v, e, f) = (corners.len(), directed.len() / 2, p.faces().len());
    assert_eq!(
        v as i64 - e as i64 + f as i64,
        2,
        "Euler: V={v} E={e} F={f}"
    );
    let top = Vector3::new(0.3, -0.2, 0.9);
    let expected = vertices
        .iter()
        .map(|q| top.dot(&q.coords))
        .fold(f64::MIN, f64::max);
    assert_eq!(p.max_along(&top), expected);
}

fn corner_counts(p: &Polyhedron) -> Vec<usize> {
    let mut counts: Vec<usize> = p.faces().iter().map(|f| f.loop_.len()).collect();
    counts.sort_unstable();
    counts
}

#[test]
fn tetrahedron_has_four_faces() {
    for p in [
        Polyhedron::bundled(),
        Polyhedron::load(&asset("tetrahedron.obj")).unwrap(),
    ] {
        check_polyhedron(&p);
        assert_eq!(corner_counts(&p), vec![3, 3, 3, 3]);
        assert!(
            (p.size() - 35.0 * 2f64.sqrt()).abs() < 10.0,
            "size {}",
            p.size()
        );
    }
}

#[test]
fn cube_has_six_square_faces_in_file_order() {
    let p = Polyhedron::load(&data("cube.obj")).unwrap();
    check_polyhedron(&p);
    assert_eq!(corner_counts(&p), vec![4; 6]);
    let normals: Vec<Vector3<f64>> = p.faces().iter().map(|f| f.normal).collect();
    let expected = [
        -Vector3::x(),
        Vector3::x(),
        -Vector3::y(),
        Vector3::y(),
        -Vector3::z(),
        Vector3::z(),
    ];
    for (n, e) in normals.iter().zip(&expected) {
        assert!((n - e).norm() < 1e-12, "{n} vs {e}");
    }
    assert_eq!(p.faces()[0].loop_, vec![0, 1, 3, 2]);
    assert!((p.faces()[5].offset - 30.0).abs() < 1e-12);
    assert!((p.face_centroid(0) - Point3::new(0.0, 15.0, 15.0)).norm() < 1e-12);
    assert!((p.size() - 30.0 * 3f64.sqrt()).abs() < 1e-12);
}

#[test]
fn frustum_has_two_squares_and_four_trapezoids() {
    let p = Polyhedron::load(&data("frustum.obj")).unwrap();
    check_polyhedron(&p);
    assert_eq!(corner_counts(&p), vec![4; 6]);
    let bottom = &p.faces()[0];
    let top = &p.faces()[1];
    assert!((bottom.normal + Vector3::z()).norm() < 1e-12);
    assert_eq!(bottom.loop_, vec![0, 3, 2, 1]);
    assert!((top.normal - Vector3::z()).norm() < 1e-12);
    assert_eq!(top.loop_, vec![4, 5, 6, 7]);
    assert!((top.offset - 20.0).abs() < 1e-12);
    for face in &p.faces()[2..] {
        assert!(
            face.normal.z > 0.0 && face.normal.z < 1.0,
            "trapezoid slopes up"
        );
    }
}

#[test]
fn prism_with_quads_and_mixed_references_has_five_faces() {
    let p = Polyhedron::load(&data("prism.obj")).unwrap();
    check_polyhedron(&p);
    assert_eq!(corner_counts(&p), vec![3, 3, 4, 4, 4]);
}

#[test]
fn split_face_merges_and_drops_the_centre() {
    let p = Polyhedron::load(&data("cube-split-face.obj")).unwrap();
    check_polyhedron(&p);
    assert_eq!(p.vertices().len(), 9);
    assert_eq!(corner_counts(&p), vec![4; 6]);
    assert!(p.faces().iter().all(|f| !f.loop_.contains(&8)));
    assert_eq!(p.faces()[5].loop_, vec![1, 5, 7, 3]);
}

#[test]
fn collinear_vertices_on_an_edge_are_not_corners() {
    // The cube with a vertex in the middle of its edge x = 30, z = 30 (between vertices
    // 5 and 7), named by both faces beside it; a plain fan from each pentagon's first
    // vertex would make a zero-area triangle.
    let mut vertices: Vec<Point3<f64>> = (0..8)
        .map(|i| {
            let c = |bit| if i & bit != 0 { 30.0 } else { 0.0 };
            Point3::new(c(4), c(2), c(1))
        })
        .collect();
    vertices.push(Point3::new(30.0, 15.0, 30.0));
    let polygons = vec![
        vec![0, 1, 3, 2],
        vec![7, 8, 5, 4, 6],
        vec![0, 4, 5, 1],
        vec![2, 3, 7, 6],
        vec![0, 2, 6, 4],
        vec![5, 8, 7, 3, 1],
    ];
    let p = Polyhedron::from_polygons(vertices, polygons, "edge-midpoint").unwrap();
    check_polyhedron(&p);
    assert_eq!(corner_counts(&p), vec![4; 6]);
}

#[test]
fn stl_ascii_and_binary_tetrahedra_have_four_faces() {
    let obj = Polyhedron::bundled();
    for name in ["tetrahedron.stl", "tetrahedron-binary.stl"] {
        let p = Polyhedron::load(&data(name)).unwrap();
        check_polyhedron(&p);
        assert_eq!(corner_counts(&p), vec![3; 4], "{name}");
        assert_eq!(p.vertices().len(), 4, "{name}: corners welded");
        for a in p.vertices() {
            let nearest = obj
                .vertices()
                .iter()
                .map(|b| (a - b).norm())
                .fold(f64::MAX, f64::min);
            assert!(
                nearest < 1e-5,
                "{name}: {a} is no corner of the OBJ tetrahedron"
            );
        }
    }
}

#[test]
fn off_cube_has_six_faces() {
    let p = Polyhedron::load(&data("cube.off")).unwrap();
    check_polyhedron(&p);
    assert_eq!(corner_counts(&p), vec![4; 6]);
    assert!((p.faces()[0].normal + Vector3::z()).norm() < 1e-12);
}

#[test]
fn stl_corners_within_tolerance_are_welded() {
    let mut text = read(&data("tetrahedron.stl"));
    // Nudge one copy of vertex (0, 0, 0) by far less than τ.
    text = text.replacen("vertex 0.0 0.0 0.0", "vertex 1e-12 0.0 0.0", 1);
    let p = Polyhedron::from_stl_bytes(text.as_bytes(), "nudged.stl").unwrap();
    assert_eq!(p.vertices().len(), 4);
    assert_eq!(p.faces().len(), 4);
}
