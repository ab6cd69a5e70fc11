//! Sample meshes written as files are: what the tests and the size surveys feed the
//! loaders, so that they exercise the same path a user's file does.

use std::f64::consts::PI;
use std::fmt::Write;

/// A UV sphere of radius `radius` as OBJ text: `segments` around, `rings` from pole to
/// pole, so `segments × rings` faces (triangles at the poles, planar trapezoids between):
/// exactly convex, with no two faces coplanar — what a tessellated round part looks like.
/// `segments >= 3` and `rings >= 2`.
pub fn uv_sphere_obj(segments: usize, rings: usize, radius: f64) -> String {
    let mut obj = String::new();
    // Writing to a String cannot fail.
    let _ = writeln!(obj, "v 0 0 {}", -radius);
    for i in 1..rings {
        let phi = -PI / 2.0 + PI * i as f64 / rings as f64;
        for j in 0..segments {
            let th = 2.0 * PI * j as f64 / segments as f64;
            let _ = writeln!(
                obj,
                "v {:.12} {:.12} {:.12}",
                radius * phi.cos() * th.cos(),
                radius * phi.cos() * th.sin(),
                radius * phi.sin()
            );
        }
    }
    let _ = writeln!(obj, "v 0 0 {radius}");
    // OBJ indices from 1; ring i (1..rings) vertex j at 2 + (i - 1) * segments + j.
    let at = |i: usize, j: usize| 2 + (i - 1) * segments + j % segments;
    let top = 2 + (rings - 1) * segments;
    for j in 0..segments {
        let _ = writeln!(obj, "f 1 {} {}", at(1, j + 1), at(1, j));
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let _ = writeln!(
                obj,
                "f {} {} {} {}",
                at(i, j),
                at(i, j + 1),
                at(i + 1, j + 1),
                at(i + 1, j)
            );
        }
    }
    for j in 0..segments {
        let _ = writeln!(obj, "f {top} {} {}", at(rings - 1, j), at(rings - 1, j + 1));
    }
    obj
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Polyhedron;

    #[test]
    fn a_uv_sphere_has_one_face_per_cell() {
        for (s, r) in [(3, 2), (6, 4), (8, 6)] {
            let p = Polyhedron::from_obj_str(&uv_sphere_obj(s, r, 20.0), "sphere").unwrap();
            assert_eq!(p.faces().len(), s * r);
        }
    }
}
