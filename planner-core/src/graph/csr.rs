//! Adjacency in compressed sparse rows, built from a sorted edge list.
//!
//! The graph file stores these arrays as they are (`docs/graph-format.md`, sections 3–6),
//! and every other algorithm of [`crate::graph`] walks them.

/// One direction of a graph's adjacency: the list of vertex `u` is
/// `tgt[off[u]..off[u + 1]]`, so `off` has one entry more than there are vertices and
/// ends at `tgt.len()`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct Csr {
    /// Where each vertex's list starts; the last entry is where the last list ends.
    pub(crate) off: Vec<u64>,
    /// The lists, one after the other.
    pub(crate) tgt: Vec<u32>,
}

impl Csr {
    /// The successor lists of `n` vertices joined by `edges`, which must be sorted and
    /// name vertices below `n`; each list comes out increasing.
    pub(crate) fn forward(n: usize, edges: &[(u32, u32)]) -> Csr {
        Csr {
            off: offsets(n, edges.iter().map(|&(u, _)| u)),
            tgt: edges.iter().map(|&(_, v)| v).collect(),
        }
    }

    /// The predecessor lists of the same graph (the transpose of [`Csr::forward`]).
    /// They come out increasing too, because the edges are visited in increasing source
    /// order.
    pub(crate) fn reverse(n: usize, edges: &[(u32, u32)]) -> Csr {
        let off = offsets(n, edges.iter().map(|&(_, v)| v));
        let mut tgt = vec![0u32; edges.len()];
        let mut cursor: Vec<u64> = off[..n].to_vec();
        for &(u, v) in edges {
            let c = &mut cursor[v as usize];
            tgt[*c as usize] = u;
            *c += 1;
        }
        Csr { off, tgt }
    }

    /// Number of vertices.
    pub(crate) fn len(&self) -> usize {
        self.off.len().saturating_sub(1)
    }

    /// The list of vertex `u`, which must be below [`Csr::len`].
    pub(crate) fn list(&self, u: usize) -> &[u32] {
        &self.tgt[self.off[u] as usize..self.off[u + 1] as usize]
    }
}

/// Offsets of `n` lists from the vertex each list element belongs to.
fn offsets(n: usize, owners: impl Iterator<Item = u32>) -> Vec<u64> {
    let mut off = vec![0u64; n + 1];
    for u in owners {
        off[u as usize + 1] += 1;
    }
    for i in 0..n {
        off[i + 1] += off[i];
    }
    off
}
