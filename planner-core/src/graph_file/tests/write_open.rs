//! Round trips through files and bytes, and what the writer promises: refused input
//! writes nothing, a failed write leaves the old file, a live map survives a rewrite.

use super::*;
use crate::progress::Quiet;
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed, TestRunner};
use std::fs;
use std::io;

#[test]
fn round_trip_through_a_file() {
    let (configs, edges) = small();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let meta = meta();
    let summary = write_graph(
        &path,
        &GraphData {
            meta: &meta,
            configs: &configs,
            edges: &edges,
        },
    )
    .expect("write");
    let g = Graph::open(&path).expect("open");
    check_round_trip(&g, &configs, &edges);
    assert_eq!(g.path(), path.as_path());
    assert_eq!(summary.bytes, fs::metadata(&path).expect("stat").len());
    assert_eq!(
        summary.bytes as usize,
        graph_bytes(&configs, &edges, &WriteOptions::default()).len()
    );
    assert_eq!(
        (summary.n, summary.m),
        (configs.len() as u64, edges.len() as u64)
    );
    assert_eq!(summary.num_sccs, g.num_sccs() as u64);
    assert_eq!(summary.largest_scc, g.largest_scc_len() as u64);
    assert_eq!(summary.num_wccs, g.num_wccs() as u64);
    assert_eq!(summary.wccs_without_closure, 0);
    assert!(
        g.num_sccs() > 3 && g.num_wccs() > 2,
        "the test graph should be interesting"
    );
    // Only the graph is left in the directory: no temporary file.
    assert_eq!(fs::read_dir(dir.path()).expect("readdir").count(), 1);
    // Every section starts on a 64-byte boundary.
    let bytes = fs::read(&path).expect("read");
    for kind in Kind::ALL {
        assert_eq!(entry(&bytes, kind).1.offset % 64, 0, "{}", kind.name());
    }
    for (verify_checksums, verify_consistency) in [(false, false), (true, false), (false, true)] {
        let opts = OpenOptions {
            verify_checksums,
            verify_consistency,
        };
        check_round_trip(
            &Graph::open_with(&path, &opts).expect("open"),
            &configs,
            &edges,
        );
    }
}

#[test]
fn round_trip_random_graphs_against_closure_reference() {
    let pt_config = ProptestConfig {
        cases: 64,
        rng_seed: RngSeed::Fixed(0x1d_6a_57),
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    let strategy = (0usize..36, 1u32..4, 0u64..200).prop_flat_map(|(n, faces, budget)| {
        let pairs = proptest::collection::vec((0..n.max(1) as u32, 0..n.max(1) as u32), 0..=3 * n);
        (
            Just(n),
            proptest::collection::vec(0..faces, n),
            pairs,
            Just(budget),
        )
    });
    let mut runner = TestRunner::new(pt_config);
    runner
        .run(&strategy, |(n, faces, pairs, budget)| {
            let mut rng = rand::rngs::mock::StepRng::new(1, 7);
            let configs: Vec<ConfigRecord> = faces.iter().map(|&f| config(&mut rng, f)).collect();
            let mut edges: Vec<(u32, u32)> = pairs
                .into_iter()
                .filter(|&(u, v)| {
                    (u as usize) < n
                        && (v as usize) < n
                        && u != v
                        && configs[u as usize].base_face == configs[v as usize].base_face
                })
                .collect();
            edges.sort_unstable();
            edges.dedup();
            // Budgets from "nothing" through "some components" to "all".
            let opts = WriteOptions {
                closure_budget_bytes: budget * 8,
                label_budget_bytes: if budget % 3 == 0 {
                    0
                } else {
                    DEFAULT_LABEL_BUDGET
                },
            };
            let g = open_bytes(&graph_bytes(&configs, &edges, &opts)).expect("valid file");
            check_round_trip(&g, &configs, &edges);
            Ok(())
        })
        .expect("round trip");
}

#[test]
fn empty_graph_round_trips() {
    let g = open_bytes(&graph_bytes(&[], &[], &WriteOptions::default())).expect("open");
    check_round_trip(&g, &[], &[]);
    assert_eq!((g.num_sccs(), g.num_wccs(), g.largest_scc_len()), (0, 0, 0));
}

#[test]
fn big_graph_with_long_paths_builds_without_recursion() {
    // A 300 000-vertex cycle plus a tail: recursive Tarjan would overflow the stack.
    let n = 300_000u32;
    let mut rng = rand::rngs::mock::StepRng::new(3, 5);
    let configs: Vec<ConfigRecord> = (0..n + 10).map(|_| config(&mut rng, 0)).collect();
    let mut edges: Vec<(u32, u32)> = (0..n).map(|i| (i, (i + 1) % n)).collect();
    edges.extend((n..n + 9).map(|i| (i, i + 1)));
    edges.push((n + 9, 0));
    edges.sort_unstable();
    let g = open_bytes(&graph_bytes(&configs, &edges, &WriteOptions::default())).expect("open");
    assert_eq!(g.num_sccs(), 11);
    assert_eq!(g.largest_scc_len(), n as usize);
    assert_eq!(g.num_wccs(), 1);
    assert!(g.scc(n).expect("in range") < g.scc(0).expect("in range"));
}

#[test]
fn invalid_input_is_refused_before_writing() {
    let (configs, _) = random_graph(1, 6, 2, 1, 0.0, 0.0);
    let same_face: Vec<u32> = (0..6)
        .filter(|&i| configs[i as usize].base_face == configs[0].base_face)
        .collect();
    let other = (0..6u32)
        .find(|&i| configs[i as usize].base_face != configs[0].base_face)
        .expect("two faces");
    let a = same_face[0];
    let b = *same_face.get(1).expect("two configs on one face");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let meta = meta();
    for (edges, what) in [
        (vec![(b, a), (a, b)], "not sorted"),
        (vec![(a, b), (a, b)], "not sorted"),
        (vec![(a, a)], "self-loop"),
        (vec![(a, 6)], "names a configuration"),
        (vec![(a, other)], "base faces"),
    ] {
        let mut edges = edges;
        if what == "base faces" {
            edges.sort_unstable();
        }
        let err = write_graph(
            &path,
            &GraphData {
                meta: &meta,
                configs: &configs,
                edges: &edges,
            },
        )
        .expect_err(what);
        assert!(matches!(err, GraphFileError::InvalidInput { .. }), "{err}");
        assert!(
            err.to_string().contains(what) && err.to_string().contains("g.graph"),
            "{err}"
        );
        assert_eq!(
            fs::read_dir(dir.path()).expect("readdir").count(),
            0,
            "nothing written"
        );
    }
}

#[test]
fn failed_write_leaves_the_old_file_and_no_temporary() {
    let (configs, edges) = small();
    let (configs2, edges2) = random_graph(99, 25, 3, 2, 0.2, 0.1);
    let meta = meta();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    write_graph(
        &path,
        &GraphData {
            meta: &meta,
            configs: &configs,
            edges: &edges,
        },
    )
    .expect("first write");
    let old = fs::read(&path).expect("read");
    let mapped = Graph::open(&path).expect("open");

    // Failing half-way through the sections.
    for fail_at in [0, 4, SECTION_COUNT - 1] {
        let err = build::build_and_write(
            &path,
            &GraphData {
                meta: &meta,
                configs: &configs2,
                edges: &edges2,
            },
            &WriteOptions::default(),
            &Quiet,
            &mut |i| {
                if i == fail_at {
                    Err(io::Error::other("disk full (simulated)"))
                } else {
                    Ok(())
                }
            },
        )
        .expect_err("simulated failure");
        assert!(
            matches!(err, GraphFileError::Io { .. }) && err.to_string().contains("simulated"),
            "{err}"
        );
        assert_eq!(fs::read(&path).expect("read"), old);
        assert_eq!(
            fs::read_dir(dir.path()).expect("readdir").count(),
            1,
            "temporary removed"
        );
    }
    // The live map still answers from the old file.
    check_round_trip(&mapped, &configs, &edges);

    // A destination that is a directory: the rename fails, the directory stays.
    let sub = dir.path().join("sub.graph");
    fs::create_dir(&sub).expect("mkdir");
    fs::write(sub.join("keep"), b"x").expect("write");
    let err = write_graph(
        &sub,
        &GraphData {
            meta: &meta,
            configs: &configs2,
            edges: &edges2,
        },
    )
    .expect_err("rename onto a directory");
    assert!(matches!(err, GraphFileError::Io { .. }), "{err}");
    assert!(sub.is_dir() && sub.join("keep").is_file());
    assert_eq!(
        fs::read_dir(dir.path()).expect("readdir").count(),
        2,
        "temporary removed"
    );

    // A destination in a missing directory.
    let err = write_graph(
        &dir.path().join("no/such/dir.graph"),
        &GraphData {
            meta: &meta,
            configs: &configs2,
            edges: &edges2,
        },
    )
    .expect_err("missing directory");
    assert!(matches!(err, GraphFileError::Io { .. }), "{err}");

    // A read-only directory (only meaningful when permissions bind, i.e. not root).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o555)).expect("chmod");
        let probe = fs::File::create(dir.path().join("probe"));
        if probe.is_err() {
            let err = write_graph(
                &path,
                &GraphData {
                    meta: &meta,
                    configs: &configs2,
                    edges: &edges2,
                },
            )
            .expect_err("read-only directory");
            assert!(matches!(err, GraphFileError::Io { .. }), "{err}");
            assert_eq!(fs::read(&path).expect("read"), old);
        } else {
            let _ = fs::remove_file(dir.path().join("probe"));
        }
        fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o755)).expect("chmod");
    }

    // And a successful rewrite replaces the file while the old map stays valid.
    write_graph(
        &path,
        &GraphData {
            meta: &meta,
            configs: &configs2,
            edges: &edges2,
        },
    )
    .expect("rewrite");
    check_round_trip(&Graph::open(&path).expect("open"), &configs2, &edges2);
    check_round_trip(&mapped, &configs, &edges);
}

#[test]
fn a_file_larger_than_the_memory_available_is_not_loaded() {
    let (configs, edges) = small();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let data = GraphData {
        meta: &meta(),
        configs: &configs,
        edges: &edges,
    };
    write_graph(&path, &data).expect("write");
    let need = super::super::open::load_bytes(fs::metadata(&path).expect("stat").len());
    let opts = OpenOptions::default();
    let Err(e) = Graph::load_within(&path, &opts, Some(need - 1)) else {
        panic!("loaded with a byte too few");
    };
    assert!(
        matches!(e, GraphFileError::TooLargeToLoad { need: n, available: a, .. }
            if n == need && a == need - 1),
        "{e}"
    );
    assert!(
        e.to_string().starts_with(&path.display().to_string()),
        "{e}"
    );
    check_round_trip(
        &Graph::load_within(&path, &opts, Some(need)).expect("exactly enough"),
        &configs,
        &edges,
    );
    Graph::load_within(&path, &opts, None).expect("unknown memory is not checked");
}
