//! Tests of the graph file: round trips and the writer's guarantees in `write_open`,
//! the validation's refusals in `corruption`. The helpers here poke at raw bytes.

use super::format::{
    header_checksum, Kind, RawEntry, BYTE_ORDER_MARK, ENTRY_LEN, HEADER_CHECKSUM_AT, HEADER_LEN,
    SECTION_COUNT, TABLE_END,
};
use super::test_support::*;
use super::*;
use std::ops::Range;
use std::path::Path;
use xxhash_rust::xxh3::xxh3_64;

mod corruption;
mod write_open;

pub(super) fn small() -> (Vec<ConfigRecord>, Vec<(u32, u32)>) {
    // Two faces, several SCCs and WCCs, every section non-empty.
    random_graph(7, 40, 2, 5, 0.3, 0.05)
}

pub(super) fn entry(bytes: &[u8], kind: Kind) -> (usize, RawEntry) {
    (0..SECTION_COUNT)
        .map(|i| {
            let at = HEADER_LEN + i * ENTRY_LEN;
            (
                at,
                bytemuck::pod_read_unaligned::<RawEntry>(&bytes[at..at + ENTRY_LEN]),
            )
        })
        .find(|(_, e)| e.kind == kind.code())
        .expect("entry present")
}

pub(super) fn section_range(bytes: &[u8], kind: Kind) -> Range<usize> {
    let (_, e) = entry(bytes, kind);
    e.offset as usize..(e.offset + e.length) as usize
}

/// Recomputes the header checksum so that a deliberate change gets past it.
pub(super) fn reseal(bytes: &mut [u8]) {
    let c = header_checksum(bytes);
    bytes[HEADER_CHECKSUM_AT].copy_from_slice(&c.to_ne_bytes());
}

/// Recomputes a section's checksum (and then the header's).
pub(super) fn reseal_section(bytes: &mut [u8], kind: Kind) {
    let (at, _) = entry(bytes, kind);
    let c = xxh3_64(&bytes[section_range(bytes, kind)]);
    bytes[at + 24..at + 32].copy_from_slice(&c.to_ne_bytes());
    reseal(bytes);
}

pub(super) fn put_u32(bytes: &mut [u8], at: usize, v: u32) {
    bytes[at..at + 4].copy_from_slice(&v.to_ne_bytes());
}

pub(super) fn put_u64(bytes: &mut [u8], at: usize, v: u64) {
    bytes[at..at + 8].copy_from_slice(&v.to_ne_bytes());
}

pub(super) fn get_u64(bytes: &[u8], at: usize) -> u64 {
    u64::from_ne_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
}

#[track_caller]
pub(super) fn corrupt_section(r: Result<Graph, GraphFileError>) -> &'static str {
    match r {
        Err(GraphFileError::Corrupt { section, .. }) => section,
        other => panic!("expected Corrupt, got {:?}", other.map(|_| ())),
    }
}

#[track_caller]
pub(super) fn truncated_section(r: Result<Graph, GraphFileError>) -> &'static str {
    match r {
        Err(GraphFileError::Truncated { section, .. }) => section,
        other => panic!("expected Truncated, got {:?}", other.map(|_| ())),
    }
}

/// Everything a graph exposes agrees with its input, and its components with a
/// reachability-closure reference.
pub(super) fn check_round_trip(g: &Graph, configs: &[ConfigRecord], edges: &[(u32, u32)]) {
    let n = configs.len();
    assert_eq!(g.meta(), &meta());
    assert_eq!(g.graph_hash(), source_hash(&meta()));
    assert_eq!(
        (g.len(), g.num_configs(), g.num_edges()),
        (n, n, edges.len())
    );
    assert_eq!(g.is_empty(), n == 0);
    assert_eq!(g.configs(), configs);
    for (i, c) in configs.iter().enumerate() {
        assert_eq!(g.config(i as u32), Some(c));
    }
    assert_eq!(g.config(n as u32), None);
    assert_eq!(g.edges().collect::<Vec<_>>(), edges);
    for u in 0..n as u32 {
        let succ: Vec<u32> = edges.iter().filter(|e| e.0 == u).map(|e| e.1).collect();
        let pred: Vec<u32> = edges.iter().filter(|e| e.1 == u).map(|e| e.0).collect();
        assert_eq!(g.successors(u), succ.as_slice());
        assert_eq!(g.predecessors(u), pred.as_slice());
    }
    assert!(g.successors(n as u32).is_empty() && g.predecessors(u32::MAX).is_empty());
    assert_eq!((g.scc(n as u32), g.wcc(n as u32)), (None, None));

    let reach = reach_matrix(n, edges);
    let weak = weak_matrix(n, edges);
    let mut sizes = std::collections::HashMap::new();
    for u in 0..n {
        let cu = g.scc(u as u32).expect("in range");
        *sizes.entry(cu).or_insert(0usize) += 1;
        for v in 0..n {
            let cv = g.scc(v as u32).expect("in range");
            assert_eq!(cu == cv, reach[u][v] && reach[v][u], "scc of {u}, {v}");
            assert_eq!(
                g.wcc(u as u32) == g.wcc(v as u32),
                weak[u][v],
                "wcc of {u}, {v}"
            );
            if reach[u][v] {
                assert!(cu <= cv, "SCC ids are topological");
            }
            // The index never claims a wrong answer, and decides whenever the
            // component has its closure.
            match g.scc_reaches(cu, cv) {
                Some(r) => assert_eq!(r, reach[u][v], "index on {u} -> {v}"),
                None => assert!(!g.has_closure(g.wcc(u as u32).expect("in range"))),
            }
        }
    }
    assert_eq!(g.num_sccs(), sizes.len());
    assert_eq!(
        g.largest_scc_len(),
        sizes.values().copied().max().unwrap_or(0)
    );
    let mut wccs: Vec<u32> = (0..n as u32).filter_map(|u| g.wcc(u)).collect();
    wccs.sort_unstable();
    wccs.dedup();
    assert_eq!(g.num_wccs(), wccs.len());

    // Distance labels, where present, give every BFS distance.
    if let Some(labels) = g.labels() {
        for s in 0..n as u32 {
            let mut dist = vec![None; n];
            dist[s as usize] = Some(0u32);
            let mut queue = std::collections::VecDeque::from([s]);
            while let Some(u) = queue.pop_front() {
                for &v in g.successors(u) {
                    if dist[v as usize].is_none() {
                        dist[v as usize] = dist[u as usize].map(|d| d + 1);
                        queue.push_back(v);
                    }
                }
            }
            for t in 0..n as u32 {
                let got = labels.distance(s, t).map(|m| m.steps());
                assert_eq!(got, dist[t as usize], "label distance {s} -> {t}");
            }
        }
    }
}
