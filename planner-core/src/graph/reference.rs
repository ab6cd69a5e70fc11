//! Brute-force references the tests compare the algorithms against.

/// `reach[u][v]`: a directed path (possibly empty) leads from u to v.
pub(crate) fn reach_matrix(n: usize, edges: &[(u32, u32)]) -> Vec<Vec<bool>> {
    let mut adj = vec![Vec::new(); n];
    for &(u, v) in edges {
        adj[u as usize].push(v as usize);
    }
    (0..n)
        .map(|s| {
            let mut seen = vec![false; n];
            seen[s] = true;
            let mut stack = vec![s];
            while let Some(u) = stack.pop() {
                for &v in &adj[u] {
                    if !seen[v] {
                        seen[v] = true;
                        stack.push(v);
                    }
                }
            }
            seen
        })
        .collect()
}

/// `weak[u][v]`: u and v are connected ignoring edge directions.
pub(crate) fn weak_matrix(n: usize, edges: &[(u32, u32)]) -> Vec<Vec<bool>> {
    let mut both: Vec<(u32, u32)> = edges.iter().flat_map(|&(u, v)| [(u, v), (v, u)]).collect();
    both.sort_unstable();
    reach_matrix(n, &both)
}
