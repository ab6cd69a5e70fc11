//! Coplanar neighbouring triangles merge into the groups that become faces.

use std::collections::HashMap;

use super::closure::Edge;
use super::triangulate::Triangle;
use super::ANGLE_TOLERANCE;

/// Groups the triangles that are joined by edges between coplanar neighbours (normals
/// within `ANGLE_TOLERANCE`, offsets within τ). Guarantees every triangle is in exactly
/// one group, each group's triangles ascending, and the groups numbered by their first
/// triangle, so that faces come out in the order of their first polygon in the file.
pub(super) fn coplanar_groups(
    triangles: &[Triangle],
    edges: &[Edge],
    tolerance: f64,
) -> Vec<Vec<usize>> {
    let mut sets = DisjointSets::new(triangles.len());
    for edge in edges {
        let [first, second] = edge.triangles;
        let (t, u) = (&triangles[first], &triangles[second]);
        let angle = t
            .normal
            .cross(&u.normal)
            .norm()
            .atan2(t.normal.dot(&u.normal));
        if angle <= ANGLE_TOLERANCE && (t.offset - u.offset).abs() <= tolerance {
            sets.union(first, second);
        }
    }
    let mut group_of_root: HashMap<usize, usize> = HashMap::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for t in 0..triangles.len() {
        let root = sets.find(t);
        let g = *group_of_root.entry(root).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[g].push(t);
    }
    groups
}

/// Union-find over triangle indices.
struct DisjointSets {
    parent: Vec<usize>,
}

impl DisjointSets {
    fn new(n: usize) -> Self {
        DisjointSets {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
}
