//! The condensation: the DAG of strongly connected components.

use super::Csr;

/// The condensation of the graph `fwd` whose vertices lie in the `k` SCCs `scc`: for
/// each SCC, the distinct other SCCs its edges enter, sorted. With topological SCC ids
/// (as [`super::Components`] numbers them) every list holds larger ids only.
pub(crate) fn condensation(k: usize, scc: &[u32], fwd: &Csr) -> Csr {
    let n = scc.len();
    // The vertices grouped by SCC, so that each SCC's edges are gathered in one go.
    let mut start = vec![0usize; k + 1];
    for &c in scc {
        start[c as usize + 1] += 1;
    }
    for c in 0..k {
        start[c + 1] += start[c];
    }
    let mut members = vec![0u32; n];
    let mut fill = start.clone();
    for (v, &c) in scc.iter().enumerate() {
        members[fill[c as usize]] = v as u32;
        fill[c as usize] += 1;
    }
    let mut off = vec![0u64; k + 1];
    let mut tgt: Vec<u32> = Vec::new();
    // `seen[d] == c`: SCC `c` already lists `d`; saves clearing a set per SCC.
    let mut seen = vec![u32::MAX; k];
    for c in 0..k {
        let first = tgt.len();
        for &u in &members[start[c]..start[c + 1]] {
            for &v in fwd.list(u as usize) {
                let d = scc[v as usize];
                if d as usize != c && seen[d as usize] != c as u32 {
                    seen[d as usize] = c as u32;
                    tgt.push(d);
                }
            }
        }
        tgt[first..].sort_unstable();
        off[c + 1] = tgt.len() as u64;
    }
    Csr { off, tgt }
}
