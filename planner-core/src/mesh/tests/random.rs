//! Random convex polytopes, scrambled the way files differ, keep their faces.

use nalgebra::{Matrix3, Point3, Quaternion, UnitQuaternion, Vector3};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

use super::check_polyhedron;
use super::Polyhedron;

fn proptest_config() -> ProptestConfig {
    ProptestConfig {
        cases: 96,
        rng_seed: RngSeed::Fixed(0x6d65_7368),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// A convex primitive: vertices, its faces as polygons, and how many faces it has.
fn primitive(kind: u32, rng: &mut StdRng) -> (Vec<Point3<f64>>, Vec<Vec<usize>>, usize) {
    match kind % 4 {
        0 => {
            let vertices = (0..8)
                .map(|i| {
                    let c = |bit| if i & bit != 0 { 1.0 } else { 0.0 };
                    Point3::new(c(4), c(2), c(1))
                })
                .collect();
            let polygons = vec![
                vec![0, 1, 3, 2],
                vec![4, 6, 7, 5],
                vec![0, 4, 5, 1],
                vec![2, 3, 7, 6],
                vec![0, 2, 6, 4],
                vec![1, 5, 7, 3],
            ];
            (vertices, polygons, 6)
        }
        1 => {
            let n = rng.gen_range(3..=9);
            let mut vertices = Vec::new();
            for z in [0.0, 1.0] {
                for i in 0..n {
                    let a = std::f64::consts::TAU * i as f64 / n as f64;
                    vertices.push(Point3::new(a.cos(), a.sin(), z));
                }
            }
            let mut polygons = vec![(0..n).collect::<Vec<_>>(), (n..2 * n).collect()];
            for i in 0..n {
                let j = (i + 1) % n;
                polygons.push(vec![i, j, n + j, n + i]);
            }
            (vertices, polygons, n + 2)
        }
        2 => {
            let mut vertices = Vec::new();
            for axis in 0..3 {
                for s in [1.0, -1.0] {
                    let mut v = Vector3::zeros();
                    v[axis] = s;
                    vertices.push(Point3::from(v));
                }
            }
            let polygons = hull_triangles(&vertices);
            (vertices, polygons, 8)
        }
        _ => {
            let phi = (1.0 + 5f64.sqrt()) / 2.0;
            let mut vertices = Vec::new();
            for (a, b) in [(1.0, phi), (1.0, -phi), (-1.0, phi), (-1.0, -phi)] {
                vertices.push(Point3::new(0.0, a, b));
                vertices.push(Point3::new(a, b, 0.0));
                vertices.push(Point3::new(b, 0.0, a));
            }
            let polygons = hull_triangles(&vertices);
            (vertices, polygons, 20)
        }
    }
}

/// The hull of points in general position (no four coplanar), by brute force.
fn hull_triangles(points: &[Point3<f64>]) -> Vec<Vec<usize>> {
    let n = points.len();
    let mut triangles = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let normal = (points[j] - points[i]).cross(&(points[k] - points[i]));
                let sides: Vec<f64> = (0..n)
                    .filter(|&m| m != i && m != j && m != k)
                    .map(|m| normal.dot(&(points[m] - points[i])))
                    .collect();
                if sides.iter().all(|&s| s < 0.0) || sides.iter().all(|&s| s > 0.0) {
                    triangles.push(vec![i, j, k]);
                }
            }
        }
    }
    triangles
}

fn random_rotation(rng: &mut StdRng) -> Matrix3<f64> {
    loop {
        let q = Quaternion::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        if q.norm() > 0.1 {
            return UnitQuaternion::from_quaternion(q)
                .to_rotation_matrix()
                .into_inner();
        }
    }
}

/// Scrambles a polygon soup the way files differ: an affine map (which keeps convexity
/// and the face structure), vertex renumbering, polygon order, orientation, and
/// optionally a fan triangulation.
fn scramble(
    rng: &mut StdRng,
    vertices: Vec<Point3<f64>>,
    polygons: Vec<Vec<usize>>,
) -> (Vec<Point3<f64>>, Vec<Vec<usize>>) {
    let scale = Matrix3::from_diagonal(&Vector3::new(
        10f64.powf(rng.gen_range(-2.0..2.0)),
        10f64.powf(rng.gen_range(-2.0..2.0)),
        10f64.powf(rng.gen_range(-2.0..2.0)),
    ));
    let map = random_rotation(rng) * scale * random_rotation(rng);
    let shift = Vector3::new(
        rng.gen_range(-1e3..1e3),
        rng.gen_range(-1e3..1e3),
        rng.gen_range(-1e3..1e3),
    );
    let mut order: Vec<usize> = (0..vertices.len()).collect();
    order.shuffle(rng);
    let mut moved = vec![Point3::origin(); vertices.len()];
    for (old, &new) in order.iter().enumerate() {
        moved[new] = Point3::from(map * vertices[old].coords + shift);
    }
    let triangulate = rng.gen_bool(0.5);
    let mut out = Vec::new();
    for polygon in polygons {
        let mut polygon: Vec<usize> = polygon.iter().map(|&v| order[v]).collect();
        if rng.gen_bool(0.5) {
            polygon.reverse();
        }
        let k = polygon.len();
        polygon.rotate_left(rng.gen_range(0..k));
        if triangulate {
            for i in 1..k - 1 {
                out.push(vec![polygon[0], polygon[i], polygon[i + 1]]);
            }
        } else {
            out.push(polygon);
        }
    }
    out.shuffle(rng);
    (moved, out)
}

proptest! {
    #![proptest_config(proptest_config())]

    #[test]
    fn random_primitives_keep_their_faces(seed in any::<u64>(), kind in 0u32..4) {
        let mut rng = StdRng::seed_from_u64(seed);
        let (vertices, polygons, faces) = primitive(kind, &mut rng);
        let (vertices, polygons) = scramble(&mut rng, vertices, polygons);
        let first = polygons[0].clone();
        let p = Polyhedron::from_polygons(vertices, polygons, "random").unwrap();
        check_polyhedron(&p);
        prop_assert_eq!(p.faces().len(), faces);
        // Faces are numbered by their first polygon: polygon 0 lies in face 0.
        let face = &p.faces()[0];
        for v in first {
            let d = face.normal.dot(&p.vertices()[v].coords) - face.offset;
            prop_assert!(d.abs() <= 10.0 * p.tolerance());
        }
    }

    #[test]
    fn random_sphere_hulls_are_simplicial(seed in any::<u64>(), n in 5usize..14) {
        let mut rng = StdRng::seed_from_u64(seed);
        let points: Vec<Point3<f64>> = (0..n)
            .map(|_| loop {
                let v = Vector3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                let r = v.norm();
                if r > 0.1 && r <= 1.0 {
                    break Point3::from(50.0 * v / r);
                }
            })
            .collect();
        let triangles = hull_triangles(&points);
        let (points, triangles) = scramble(&mut rng, points, triangles);
        let p = Polyhedron::from_polygons(points, triangles, "sphere").unwrap();
        check_polyhedron(&p);
        prop_assert_eq!(p.faces().len(), 2 * n - 4);
        prop_assert!(p.faces().iter().all(|f| f.loop_.len() == 3));
    }
}
