//! Plans on a real graph (the tetrahedron, edges by brute force) against a plain BFS.

mod common;

use planner_core::graph_file::{write_graph, Graph, GraphData};
use planner_core::pipeline::{build, EdgeMethod, Quiet};
use planner_core::search::{plan_bfs_reference, PlanError, Searcher};
use planner_core::Polyhedron;
use rand::{Rng, SeedableRng};

#[test]
fn plans_on_the_brute_force_graph_are_shortest_and_valid() {
    let g = common::gripper(3, 10.0, 20);
    let built = build(
        &Polyhedron::bundled(),
        &g,
        ("bundled", "test"),
        EdgeMethod::Brute,
        &Quiet,
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("brute.graph");
    let data = GraphData {
        meta: &built.meta,
        configs: &built.enumeration.configs,
        edges: &built.edges,
    };
    write_graph(&path, &data).expect("write");
    let graph = Graph::open(&path).expect("open");
    assert_eq!(graph.num_edges(), built.edges.len());
    let n = graph.num_configs() as u32;
    let mut searcher = Searcher::new(&graph);
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let (mut found, mut longest) = (0, 0);
    for i in 0..4000 {
        // Half the pairs from one weak component, so reachable ones are common.
        let a = rng.gen_range(0..n);
        let b = if i % 2 == 0 {
            let succ = graph.successors(a);
            if succ.is_empty() {
                rng.gen_range(0..n)
            } else {
                plan_walk(&graph, a, &mut rng)
            }
        } else {
            rng.gen_range(0..n)
        };
        let reference = plan_bfs_reference(&graph, a, b);
        match (searcher.plan(a, b, None), reference) {
            (Ok(plan), Some(want)) => {
                assert_eq!(plan.path.len(), want.len(), "{a}->{b}: not shortest");
                assert_eq!((plan.path[0], *plan.path.last().unwrap()), (a, b));
                for w in plan.path.windows(2) {
                    assert!(
                        built.edges.binary_search(&(w[0], w[1])).is_ok(),
                        "{a}->{b}: {w:?} is no edge"
                    );
                }
                found += 1;
                longest = longest.max(plan.steps());
            }
            (Err(PlanError::Unreachable(_)), None) => {}
            (got, want) => panic!("{a}->{b}: search {got:?}, reference {want:?}"),
        }
    }
    assert!(
        found > 1000 && longest >= 3,
        "only {found} reachable pairs, longest {longest}"
    );
}

/// A configuration a few random edges downstream of `a`.
fn plan_walk(graph: &Graph, a: u32, rng: &mut rand::rngs::StdRng) -> u32 {
    let mut v = a;
    for _ in 0..rng.gen_range(1..8) {
        let s = graph.successors(v);
        if s.is_empty() {
            break;
        }
        v = s[rng.gen_range(0..s.len())];
    }
    v
}
