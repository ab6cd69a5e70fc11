//! What the validation refuses: foreign, truncated and damaged files, with or without a
//! valid checksum, each named by the file and the section that holds the damage.

use super::*;
use std::fs;

#[test]
fn foreign_missing_and_non_regular_files_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("missing.graph");
    let err = Graph::open(&missing).expect_err("missing");
    assert!(matches!(err, GraphFileError::Io { .. }) && err.to_string().contains("missing.graph"));
    let err = Graph::open(dir.path()).expect_err("a directory");
    assert!(matches!(err, GraphFileError::Io { .. }), "{err}");
    let text = dir.path().join("edges.csv");
    fs::write(&text, "from,to\n0,1\n").expect("write");
    let err = Graph::open(&text).expect_err("csv");
    assert!(matches!(err, GraphFileError::NotAGraphFile { .. }), "{err}");
    assert!(err.to_string().contains("edges.csv"), "{err}");
    fs::write(&text, "hi").expect("write");
    assert!(matches!(
        Graph::open(&text),
        Err(GraphFileError::NotAGraphFile { .. })
    ));
}

#[test]
fn every_header_field_is_checked() {
    let (configs, edges) = small();
    let good = graph_bytes(&configs, &edges, &WriteOptions::default());
    assert!(open_bytes(&good).is_ok());
    let mutate = |f: &dyn Fn(&mut Vec<u8>)| {
        let mut b = good.clone();
        f(&mut b);
        open_bytes(&b)
    };

    assert!(matches!(
        mutate(&|b| b[3] ^= 0x20),
        Err(GraphFileError::NotAGraphFile { .. })
    ));
    match mutate(&|b| put_u32(b, 8, BYTE_ORDER_MARK.swap_bytes())) {
        Err(e @ GraphFileError::ByteOrder { .. }) => {
            assert!(e.to_string().contains("other byte order"))
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
    match mutate(&|b| put_u32(b, 8, 0xdead_beef)) {
        Err(e @ GraphFileError::ByteOrder { .. }) => assert!(e.to_string().contains("damaged")),
        other => panic!("{:?}", other.map(|_| ())),
    }
    // A version-3 file (configurations below the plate allowed) is refused by name,
    // with the way out.
    match mutate(&|b| put_u32(b, 12, 3)) {
        Err(
            e @ GraphFileError::UnsupportedVersion {
                found: 3,
                expected: 5,
                ..
            },
        ) => {
            let text = e.to_string();
            assert!(
                text.contains("version 5")
                    && text.contains("version 3")
                    && text.contains("rebuild"),
                "{e}"
            )
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
    assert_eq!(corrupt_section(mutate(&|b| put_u32(b, 16, 256))), "header");
    assert_eq!(corrupt_section(mutate(&|b| put_u32(b, 20, 12))), "header");
    assert_eq!(corrupt_section(mutate(&|b| b[25] ^= 1)), "header");

    // Fields after the version are covered by the header checksum; resealed, each
    // is still caught by what it describes.
    let resealed = |f: &dyn Fn(&mut Vec<u8>)| {
        mutate(&|b| {
            f(b);
            reseal(b);
        })
    };
    for (at, width) in [
        (32, 8),
        (40, 8),
        (48, 8),
        (56, 8),
        (64, 8),
        (72, 4),
        (76, 4),
        (80, 8),
        (120, 8),
    ] {
        assert_eq!(
            corrupt_section(mutate(&|b| b[at + width - 1] ^= 0x40)),
            "header",
            "field at {at}"
        );
    }
    assert!(matches!(
        resealed(&|b| b[32] ^= 1),
        Err(GraphFileError::GraphHashMismatch { .. })
    ));
    let n = configs.len() as u64;
    assert_eq!(
        corrupt_section(resealed(&|b| put_u64(b, 40, n + 1))),
        "configs"
    );
    assert_eq!(
        corrupt_section(resealed(&|b| put_u64(b, 40, n - 1))),
        "configs"
    );
    assert_eq!(
        corrupt_section(resealed(&|b| put_u64(b, 40, u64::MAX))),
        "header"
    );
    assert_eq!(
        corrupt_section(resealed(&|b| put_u64(b, 48, edges.len() as u64 + 1))),
        "fwd_targets"
    );
    let k = get_u64(&good, 56);
    assert!(k > 1 && k < n);
    assert_eq!(
        corrupt_section(resealed(&|b| put_u64(b, 56, k + 1))),
        "scc_info"
    );
    assert_eq!(
        corrupt_section(resealed(&|b| put_u64(b, 56, k - 1))),
        "scc_info"
    );
    let w = get_u64(&good, 64);
    assert_eq!(
        corrupt_section(resealed(&|b| put_u64(b, 64, w + 1))),
        "wcc_info"
    );
    assert_eq!(corrupt_section(resealed(&|b| put_u64(b, 64, 0))), "header");
    assert_eq!(
        corrupt_section(resealed(&|b| put_u32(b, 72, 184))),
        "header"
    );
    assert_eq!(corrupt_section(resealed(&|b| put_u32(b, 76, 1))), "header");
    assert_eq!(corrupt_section(resealed(&|b| b[100] = 1)), "header");
}

#[test]
fn every_section_table_field_is_checked() {
    let (configs, edges) = small();
    let good = graph_bytes(&configs, &edges, &WriteOptions::default());
    let have = good.len() as u64;
    for kind in Kind::ALL {
        let (at, e) = entry(&good, kind);
        let try_with = |f: &dyn Fn(&mut Vec<u8>), seal: bool| {
            let mut b = good.clone();
            f(&mut b);
            if seal {
                reseal(&mut b);
            }
            open_bytes(&b)
        };
        let name = kind.name();
        // Unsealed, any change is a header checksum failure.
        for field in [0, 4, 8, 16, 24] {
            assert_eq!(
                corrupt_section(try_with(&|b| b[at + field] ^= 2, false)),
                "header",
                "{name}"
            );
        }
        // Kind: unknown, or a duplicate of another.
        assert_eq!(
            corrupt_section(try_with(&|b| put_u32(b, at, 99), true)),
            "section table"
        );
        assert_eq!(
            corrupt_section(try_with(&|b| put_u32(b, at, 0), true)),
            "section table"
        );
        let other = Kind::ALL[(kind.index() + 1) % SECTION_COUNT].code();
        assert_eq!(
            corrupt_section(try_with(&|b| put_u32(b, at, other), true)),
            "section table"
        );
        // Flags.
        assert_eq!(
            corrupt_section(try_with(&|b| put_u32(b, at + 4, 1), true)),
            name
        );
        // Offset: misaligned, inside the header, past the end, overflowing.
        assert_eq!(
            corrupt_section(try_with(&|b| put_u64(b, at + 8, e.offset + 8), true)),
            name
        );
        assert_eq!(
            corrupt_section(try_with(&|b| put_u64(b, at + 8, 0), true)),
            name
        );
        assert_eq!(
            truncated_section(try_with(&|b| put_u64(b, at + 8, 1 << 40), true)),
            name
        );
        assert_eq!(
            corrupt_section(try_with(&|b| put_u64(b, at + 8, u64::MAX - 63), true)),
            name
        );
        // Length: past the end; inconsistent with the counts.
        assert_eq!(
            truncated_section(try_with(&|b| put_u64(b, at + 16, have), true)),
            name
        );
        let shorter = e.length.saturating_sub(8);
        if kind != Kind::Closure && e.length > 0 {
            // Metadata has no expected length: its cut-off tail shows as padding.
            // Label entries and parents must be equally long; the parents are blamed.
            let expect = match kind {
                Kind::Meta => "padding",
                Kind::LabelEntries => "label_parents",
                _ => name,
            };
            assert_eq!(
                corrupt_section(try_with(&|b| put_u64(b, at + 16, shorter), true)),
                expect
            );
        }
        // Checksum.
        if kind != Kind::Closure || e.length > 0 {
            assert_eq!(corrupt_section(try_with(&|b| b[at + 24] ^= 1, true)), name);
        }
    }
    // A section moved onto another one overlaps it.
    let (at, _) = entry(&good, Kind::WccIds);
    let (_, scc) = entry(&good, Kind::SccIds);
    let mut b = good.clone();
    put_u64(&mut b, at + 8, scc.offset);
    reseal(&mut b);
    assert!(matches!(
        open_bytes(&b),
        Err(GraphFileError::Corrupt { .. })
    ));
}

#[test]
fn truncation_anywhere_is_refused_as_truncated() {
    let (configs, edges) = small();
    let good = graph_bytes(&configs, &edges, &WriteOptions::default());
    let mut cuts = vec![
        (0, "header"),
        (5, "header"),
        (64, "header"),
        (HEADER_LEN, "section table"),
    ];
    cuts.push((TABLE_END - 1, "section table"));
    let mut by_offset: Vec<Kind> = Kind::ALL.to_vec();
    by_offset.sort_by_key(|&k| entry(&good, k).1.offset);
    for &kind in &by_offset {
        let r = section_range(&good, kind);
        // At its start, in its middle and one byte short of its end.
        for cut in [r.start, r.start + r.len() / 2, r.end.saturating_sub(1)] {
            if cut < r.end {
                cuts.push((cut, kind.name()));
            }
        }
    }
    for (cut, name) in cuts {
        let err = open_bytes(&good[..cut]).expect_err("truncated");
        match &err {
            GraphFileError::Truncated {
                section,
                need,
                have,
                ..
            } => {
                assert_eq!((*section, *have), (name, cut as u64), "cut at {cut}");
                assert!(*need > cut as u64);
            }
            other => panic!("cut at {cut}: {other}"),
        }
        assert!(err.to_string().contains("truncated"), "{err}");
    }
    // Appended bytes are refused too: a file is exactly its sections.
    let mut longer = good.clone();
    longer.extend_from_slice(&[0; 64]);
    assert_eq!(corrupt_section(open_bytes(&longer)), "file");
}

#[test]
fn truncated_file_on_disk_is_refused() {
    let (configs, edges) = small();
    let good = graph_bytes(&configs, &edges, &WriteOptions::default());
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("cut.graph");
    for cut in [0, 100, good.len() / 2, good.len() - 1] {
        fs::write(&path, &good[..cut]).expect("write");
        let err = Graph::open(&path).expect_err("truncated");
        assert!(matches!(err, GraphFileError::Truncated { .. }), "{err}");
        assert!(err.to_string().contains("cut.graph"), "{err}");
    }
}

#[test]
fn a_flipped_byte_in_any_section_is_corrupt_naming_it() {
    let (configs, edges) = small();
    let good = graph_bytes(&configs, &edges, &WriteOptions::default());
    for kind in Kind::ALL {
        let r = section_range(&good, kind);
        assert!(!r.is_empty(), "{} is empty in the test graph", kind.name());
        for at in [r.start, r.start + r.len() / 2, r.end - 1] {
            let mut b = good.clone();
            b[at] ^= 0x10;
            let err = open_bytes(&b).expect_err("flipped");
            match &err {
                GraphFileError::Corrupt {
                    section, reason, ..
                } => {
                    assert_eq!(*section, kind.name(), "byte {at}");
                    assert!(reason.contains("checksum"), "{reason}");
                }
                other => panic!("{}: {other}", kind.name()),
            }
        }
    }
    // Padding is not in any section but must stay zero.
    let pad = section_range(&good, Kind::Meta).end;
    assert!(!pad.is_multiple_of(64), "meta should end off a boundary");
    let mut b = good.clone();
    b[pad] = 1;
    assert_eq!(corrupt_section(open_bytes(&b)), "padding");
}

#[test]
fn damage_behind_a_valid_checksum_is_still_refused() {
    let (configs, edges) = small();
    let good = graph_bytes(&configs, &edges, &WriteOptions::default());
    let (fo, ft) = (
        section_range(&good, Kind::FwdOffsets),
        section_range(&good, Kind::FwdTargets),
    );
    let (ro, rt) = (
        section_range(&good, Kind::RevOffsets),
        section_range(&good, Kind::RevTargets),
    );
    let u32_at = |b: &[u8], at: usize| u32::from_ne_bytes(b[at..at + 4].try_into().expect("4"));
    let ro_in_case = ro.clone();
    type Damage = Box<dyn Fn(&mut Vec<u8>)>;
    // (what, section damaged, section blamed, caught by the always-on checks)
    let cases: Vec<(&str, Kind, Damage, &str, bool)> = vec![
        (
            "target out of range",
            Kind::FwdTargets,
            Box::new(move |b| put_u32(b, ft.start, u32::MAX - 1)),
            "fwd_targets",
            true,
        ),
        (
            "offsets decrease",
            Kind::FwdOffsets,
            Box::new(move |b| put_u64(b, fo.start + 8, 1 << 20)),
            "fwd_offsets",
            true,
        ),
        (
            "first offset",
            Kind::FwdOffsets,
            Box::new(move |b| put_u64(b, fo.start, 1)),
            "fwd_offsets",
            true,
        ),
        (
            "last offset",
            Kind::RevOffsets,
            Box::new(move |b| put_u64(b, ro.end - 8, 0)),
            "rev_offsets",
            true,
        ),
        (
            "unsorted successors",
            Kind::FwdTargets,
            Box::new(move |b| {
                // Swap the first two targets of the first vertex with two successors.
                let off: &[u64] = bytemuck::cast_slice(&b[fo.clone()]);
                let u = off
                    .windows(2)
                    .position(|w| w[1] - w[0] >= 2)
                    .expect("a vertex with 2 successors");
                let at = ft.start + off[u] as usize * 4;
                let (x, y) = (u32_at(b, at), u32_at(b, at + 4));
                put_u32(b, at, y);
                put_u32(b, at + 4, x);
            }),
            "fwd_targets",
            false,
        ),
        (
            "unsorted predecessors",
            Kind::RevTargets,
            Box::new(move |b| {
                let off: &[u64] = bytemuck::cast_slice(&b[ro_in_case.clone()]);
                let v = off
                    .windows(2)
                    .position(|w| w[1] - w[0] >= 2)
                    .expect("a vertex with 2 predecessors");
                let at = rt.start + off[v] as usize * 4;
                let (x, y) = (u32_at(b, at), u32_at(b, at + 4));
                put_u32(b, at, y);
                put_u32(b, at + 4, x);
            }),
            "rev_targets",
            false,
        ),
    ];
    for (what, kind, damage, expect, always) in cases {
        for (verify_checksums, verify_consistency) in
            [(true, true), (false, false), (true, false), (false, true)]
        {
            let mut b = good.clone();
            damage(&mut b);
            reseal_section(&mut b, kind);
            let opts = OpenOptions {
                verify_checksums,
                verify_consistency,
            };
            let r = Graph::from_bytes(&b, Path::new("<test>"), &opts);
            if always || verify_consistency {
                assert_eq!(corrupt_section(r), expect, "{what}");
            } else {
                // The documented trade-off of `verify_consistency: false`: wrong
                // order, but nothing out of bounds.
                assert!(r.is_ok(), "{what}");
            }
        }
    }
    // Reverse lists that are sorted and in range but not the transpose: only the
    // consistency pass can tell.
    let mut b = good.clone();
    {
        let off: &[u64] = bytemuck::cast_slice(&good[ro.clone()]);
        let tgt: &mut [u32] = bytemuck::cast_slice_mut(&mut b[rt.clone()]);
        let (v, i) = (0..configs.len())
            .flat_map(|v| (off[v] as usize..off[v + 1] as usize).map(move |i| (v, i)))
            .find(|&(v, i)| {
                let next = if i + 1 < off[v + 1] as usize {
                    tgt[i + 1]
                } else {
                    configs.len() as u32
                };
                tgt[i] + 1 < next && tgt[i] + 1 != v as u32
            })
            .expect("a predecessor that can be shifted");
        let _ = v;
        tgt[i] += 1;
    }
    reseal_section(&mut b, Kind::RevTargets);
    assert_eq!(corrupt_section(open_bytes(&b)), "rev_targets");
    let lax = OpenOptions {
        verify_checksums: true,
        verify_consistency: false,
    };
    assert!(
        Graph::from_bytes(&b, Path::new("<test>"), &lax).is_ok(),
        "documented trade-off"
    );
    // Component ids that contradict the edges.
    let sc = section_range(&good, Kind::SccIds);
    let wc = section_range(&good, Kind::WccIds);
    let mut b = good.clone();
    let e = edges
        .iter()
        .find(|&&(u, v)| {
            let s: &[u32] = bytemuck::cast_slice(&good[sc.clone()]);
            s[u as usize] != s[v as usize]
        })
        .expect("an edge between SCCs");
    {
        let s: &mut [u32] = bytemuck::cast_slice_mut(&mut b[sc.clone()]);
        s.swap(e.0 as usize, e.1 as usize);
    }
    reseal_section(&mut b, Kind::SccIds);
    assert!(matches!(
        open_bytes(&b),
        Err(GraphFileError::Corrupt { .. })
    ));
    let mut b = good.clone();
    {
        let wv: &mut [u32] = bytemuck::cast_slice_mut(&mut b[wc.clone()]);
        let (u, v) = edges[0];
        let other = (0..configs.len())
            .find(|&x| wv[x] != wv[u as usize])
            .expect("two WCCs");
        wv[v as usize] = wv[other];
    }
    reseal_section(&mut b, Kind::WccIds);
    assert!(matches!(
        open_bytes(&b),
        Err(GraphFileError::Corrupt { .. })
    ));
    // A metadata change that decodes but changes the object.
    let mr = section_range(&good, Kind::Meta);
    let mut b = good.clone();
    b[mr.start + 5] ^= 0x01;
    reseal_section(&mut b, Kind::Meta);
    assert!(matches!(
        open_bytes(&b),
        Err(GraphFileError::GraphHashMismatch { .. } | GraphFileError::Meta { .. })
    ));
    // Garbage metadata does not decode (and does not allocate its declared sizes).
    let mut b = good.clone();
    b[mr.clone()].fill(0xff);
    reseal_section(&mut b, Kind::Meta);
    assert!(matches!(open_bytes(&b), Err(GraphFileError::Meta { .. })));
}

#[test]
fn damaged_labels_are_refused_and_never_give_a_false_plan() {
    let (configs, edges) = small();
    let n = configs.len();
    let good = graph_bytes(&configs, &edges, &WriteOptions::default());
    let (lo, le, lp) = (
        section_range(&good, Kind::LabelOffsets),
        section_range(&good, Kind::LabelEntries),
        section_range(&good, Kind::LabelParents),
    );
    assert!(!le.is_empty(), "the test graph has labels");
    let offsets: Vec<u64> = bytemuck::cast_slice(&good[lo.clone()]).to_vec();
    // A list with two entries, and the index of its second entry.
    let two = (0..2 * n)
        .find(|&l| offsets[l + 1] - offsets[l] >= 2)
        .expect("a label with two entries");
    let second = offsets[two] as usize + 1;
    // An entry of the other direction's lists than `two`'s.
    let other = if two < n { offsets[n] } else { 0 };
    type Damage = Box<dyn Fn(&mut [u8])>;
    // (what, section damaged, section blamed, caught by the always-on checks)
    let cases: Vec<(&str, Kind, Damage, &str, bool)> = vec![
        (
            "offsets decrease",
            Kind::LabelOffsets,
            Box::new(move |b| put_u64(b, lo.start + 8, u64::MAX / 2)),
            "label_offsets",
            true,
        ),
        (
            "ranks out of order",
            Kind::LabelEntries,
            Box::new(move |b| put_u32(b, le.start + 4 * second, 0)),
            "label_entries",
            false,
        ),
        (
            "rank out of range",
            Kind::LabelEntries,
            Box::new(move |b| put_u32(b, le.start + 4 * (second - 1), (n as u32) << 8 | 1)),
            "label_entries",
            false,
        ),
        (
            "link out of the entries",
            Kind::LabelParents,
            Box::new(move |b| put_u32(b, lp.start + 4 * second, u32::MAX)),
            "label_entries",
            false,
        ),
        (
            "link into the other direction's labels",
            Kind::LabelParents,
            Box::new(move |b| put_u32(b, lp.start + 4 * second, other as u32)),
            "label_entries",
            false,
        ),
    ];
    for (what, kind, damage, expect, always) in cases {
        let mut b = good.clone();
        damage(&mut b);
        reseal_section(&mut b, kind);
        assert_eq!(corrupt_section(open_bytes(&b)), expect, "{what}");
        let lax = OpenOptions {
            verify_checksums: true,
            verify_consistency: false,
        };
        let r = Graph::from_bytes(&b, Path::new("<test>"), &lax);
        if always {
            assert_eq!(corrupt_section(r), expect, "{what}");
            continue;
        }
        // The documented trade-off: a plan may be longer than it need be, but it is
        // always a real path, and a pair with a plan always gets one.
        let g = r.expect("structure is intact");
        let mut searcher = crate::search::Searcher::new(&g);
        let reach = reach_matrix(n, &edges);
        for from in 0..n as u32 {
            for to in 0..n as u32 {
                match searcher.plan(from, to, None) {
                    Ok(p) => {
                        assert_eq!((p.path[0], *p.path.last().expect("non-empty")), (from, to));
                        assert!(p
                            .path
                            .windows(2)
                            .all(|w| g.successors(w[0]).contains(&w[1])));
                    }
                    Err(_) => assert!(
                        !reach[from as usize][to as usize] || from == to,
                        "{what}: {from} -> {to}"
                    ),
                }
            }
        }
    }
    // A file written without labels opens without them.
    let none = graph_bytes(
        &configs,
        &edges,
        &WriteOptions {
            label_budget_bytes: 0,
            ..WriteOptions::default()
        },
    );
    assert!(!open_bytes(&none).expect("no labels").has_labels());
}

#[test]
fn error_messages_name_the_file_and_the_section() {
    let (configs, edges) = small();
    let mut b = graph_bytes(&configs, &edges, &WriteOptions::default());
    let r = section_range(&b, Kind::Configs);
    // The top byte of the first configuration's x: a plain number, no structure.
    b[r.start + std::mem::offset_of!(ConfigRecord, x) + 7] ^= 1;
    let err = Graph::from_bytes(&b, Path::new("/data/tetra.graph"), &OpenOptions::default())
        .expect_err("corrupt");
    let msg = err.to_string();
    assert!(
        msg.contains("/data/tetra.graph") && msg.contains("configs") && msg.contains("checksum"),
        "{msg}"
    );
    // Without checksums a flipped configuration byte is not detectable: that is the
    // documented trade-off of `verify_checksums: false`.
    let opts = OpenOptions {
        verify_checksums: false,
        ..OpenOptions::default()
    };
    assert!(Graph::from_bytes(&b, Path::new("x"), &opts).is_ok());
}
