//! The validation on open, in the order documented in `docs/graph-format.md`
//! ("Validation"): identity, header, section table, fit, sizes, placement, checksums,
//! metadata, views, structure and consistency. The step numbers in the docs below are
//! that section's.
//!
//! Invariant: when [`validate`] returns, every index any accessor or search will use is
//! in range (the structure checks always run), and with `verify_consistency` the
//! derived sections agree with the edges, so every refutation of the index is sound.

use super::format::{
    header_checksum, meta_config, source_hash, Kind, RawEntry, RawHeader, SccInfo, WccInfo,
    BYTE_ORDER_MARK, COMPONENT_RECORD_LEN, ENTRY_LEN, FORMAT_VERSION, HEADER_LEN, MAGIC,
    META_LIMIT, NO_CLOSURE, SECTION_ALIGN, SECTION_COUNT, TABLE_END,
};
use super::{GraphFileError, GraphMeta, OpenOptions};
use crate::labels::{self, LabelView};
use bytemuck::{Pod, Zeroable};
use schemas::ConfigRecord;
use std::mem::size_of;
use std::ops::Range;
use std::path::{Path, PathBuf};
use xxhash_rust::xxh3::xxh3_64;

/// What the reader keeps of a file that passed.
pub(crate) struct Validated {
    /// The header, as read.
    pub(crate) header: RawHeader,
    /// Byte range of every section, in `Kind::ALL` order.
    pub(crate) sections: [Range<usize>; SECTION_COUNT],
    /// The decoded metadata.
    pub(crate) meta: GraphMeta,
    /// Configurations in the largest SCC.
    pub(crate) largest_scc: usize,
}

/// The whole validation, in the order documented in `docs/graph-format.md`: identity
/// (magic, byte order, version), header, section table, sizes, checksums, metadata, then
/// structure. Checksums come before structure so that damage is reported as what it is
/// (a checksum mismatch in section X) rather than as one of its symptoms.
pub(crate) fn validate(
    bytes: &[u8],
    path: &Path,
    opts: &OpenOptions,
) -> Result<Validated, GraphFileError> {
    let blame = Blame {
        path,
        have: bytes.len() as u64,
    };
    let header = check_identity(bytes, &blame)?;
    check_header(bytes, &header, &blame)?;
    let (entries, order) = read_table(bytes, &blame)?;
    check_section_bounds(&entries, &order, &blame)?;
    check_sizes(&header, &entries, &blame)?;
    let sections = check_placement(bytes, &entries, &order, &blame)?;
    if opts.verify_checksums {
        check_checksums(bytes, &entries, &order, &sections, &blame)?;
    }
    let meta = decode_meta(bytes, &sections, &header, &blame)?;
    let views = Views::cast(bytes, &sections, &blame)?;
    let corrupt = |section, reason| blame.corrupt(section, reason);
    let largest_scc = check_structure(&views, &corrupt)?;
    if opts.verify_consistency {
        check_consistency(&views, &corrupt)?;
    }
    Ok(Validated {
        header,
        sections,
        meta,
        largest_scc,
    })
}

/// Makes the errors about one file.
struct Blame<'p> {
    path: &'p Path,
    /// The file's length.
    have: u64,
}

impl Blame<'_> {
    /// The file, for an error to name.
    fn path(&self) -> PathBuf {
        self.path.to_path_buf()
    }

    /// `section` ("header", "padding", a section name, ...) is wrong: `reason`.
    fn corrupt(&self, section: &'static str, reason: String) -> GraphFileError {
        GraphFileError::Corrupt {
            path: self.path(),
            section,
            reason,
        }
    }

    /// The file ends before `section` does, which needs `need` bytes.
    fn truncated(&self, section: &'static str, need: u64) -> GraphFileError {
        GraphFileError::Truncated {
            path: self.path(),
            section,
            need,
            have: self.have,
        }
    }
}

/// Step 1: the magic, byte-order mark and version, before anything is interpreted.
/// Returns the header.
fn check_identity(bytes: &[u8], blame: &Blame) -> Result<RawHeader, GraphFileError> {
    if bytes.len() < MAGIC.len() {
        return Err(if MAGIC.starts_with(bytes) {
            blame.truncated("header", HEADER_LEN as u64)
        } else {
            GraphFileError::NotAGraphFile { path: blame.path() }
        });
    }
    if bytes[..MAGIC.len()] != MAGIC {
        return Err(GraphFileError::NotAGraphFile { path: blame.path() });
    }
    if bytes.len() < HEADER_LEN {
        return Err(blame.truncated("header", HEADER_LEN as u64));
    }
    let h: RawHeader = bytemuck::pod_read_unaligned(&bytes[..HEADER_LEN]);
    if h.byte_order != BYTE_ORDER_MARK {
        return Err(GraphFileError::ByteOrder {
            path: blame.path(),
            found: h.byte_order,
        });
    }
    if h.version != FORMAT_VERSION {
        return Err(GraphFileError::UnsupportedVersion {
            path: blame.path(),
            found: h.version,
            expected: FORMAT_VERSION,
        });
    }
    Ok(h)
}

/// Step 2: the header's own fields (its checksum covers the section table too).
fn check_header(bytes: &[u8], h: &RawHeader, blame: &Blame) -> Result<(), GraphFileError> {
    if h.header_len as usize != HEADER_LEN {
        return Err(blame.corrupt(
            "header",
            format!(
                "header length {} (version {FORMAT_VERSION} headers are {HEADER_LEN} bytes)",
                h.header_len
            ),
        ));
    }
    if h.section_count as usize != SECTION_COUNT {
        return Err(blame.corrupt(
            "header",
            format!(
                "{} sections (version {FORMAT_VERSION} files have {SECTION_COUNT})",
                h.section_count
            ),
        ));
    }
    if bytes.len() < TABLE_END {
        return Err(blame.truncated("section table", TABLE_END as u64));
    }
    let computed = header_checksum(bytes);
    if computed != h.header_checksum {
        return Err(blame.corrupt(
            "header",
            format!(
                "header checksum {:#018x}, computed {computed:#018x}",
                h.header_checksum
            ),
        ));
    }
    if h.record_size as usize != size_of::<ConfigRecord>() {
        return Err(blame.corrupt(
            "header",
            format!(
                "configuration records of {} bytes, this build's are {}",
                h.record_size,
                size_of::<ConfigRecord>()
            ),
        ));
    }
    if h.flags != 0 || h.reserved != [0; 6] {
        return Err(blame.corrupt("header", "reserved fields are not zero".to_string()));
    }
    if h.n >= u64::from(u32::MAX) {
        return Err(blame.corrupt(
            "header",
            format!("{} configurations do not fit u32 ids", h.n),
        ));
    }
    if h.num_sccs > h.n || h.num_wccs > h.num_sccs || (h.n > 0 && h.num_wccs == 0) {
        return Err(blame.corrupt(
            "header",
            format!(
                "inconsistent counts: {} configurations, {} SCCs, {} WCCs",
                h.n, h.num_sccs, h.num_wccs
            ),
        ));
    }
    Ok(())
}

/// Step 3: every kind known and present once, flags zero. Returns the entries by kind
/// and the kinds in table order.
fn read_table(
    bytes: &[u8],
    blame: &Blame,
) -> Result<([RawEntry; SECTION_COUNT], Vec<Kind>), GraphFileError> {
    let mut slots: [Option<RawEntry>; SECTION_COUNT] = [None; SECTION_COUNT];
    let mut order: Vec<Kind> = Vec::with_capacity(SECTION_COUNT);
    for i in 0..SECTION_COUNT {
        let at = HEADER_LEN + i * ENTRY_LEN;
        let e: RawEntry = bytemuck::pod_read_unaligned(&bytes[at..at + ENTRY_LEN]);
        let kind = Kind::from_code(e.kind).ok_or_else(|| {
            blame.corrupt(
                "section table",
                format!("entry {i} has unknown kind {}", e.kind),
            )
        })?;
        if slots[kind.index()].is_some() {
            return Err(blame.corrupt(
                "section table",
                format!("entry {i} repeats the {} section", kind.name()),
            ));
        }
        if e.flags != 0 {
            return Err(blame.corrupt(
                kind.name(),
                format!("entry {i} has flags {:#x}, none are defined", e.flags),
            ));
        }
        slots[kind.index()] = Some(e);
        order.push(kind);
    }
    let mut entries = [RawEntry::zeroed(); SECTION_COUNT];
    for kind in Kind::ALL {
        entries[kind.index()] = slots[kind.index()]
            .ok_or_else(|| blame.corrupt("section table", format!("no {} section", kind.name())))?;
    }
    Ok((entries, order))
}

/// Steps 3 and 4: every section aligned, after the table, without overflow, and (in
/// table order) inside the file.
fn check_section_bounds(
    entries: &[RawEntry; SECTION_COUNT],
    order: &[Kind],
    blame: &Blame,
) -> Result<(), GraphFileError> {
    for &kind in order {
        let e = entries[kind.index()];
        if !e.offset.is_multiple_of(SECTION_ALIGN as u64) {
            return Err(blame.corrupt(
                kind.name(),
                format!("offset {} is not a multiple of {SECTION_ALIGN}", e.offset),
            ));
        }
        if e.offset < TABLE_END as u64 {
            return Err(blame.corrupt(
                kind.name(),
                format!("offset {} lies inside the header", e.offset),
            ));
        }
        if e.offset.checked_add(e.length).is_none() {
            return Err(blame.corrupt(
                kind.name(),
                format!("offset {} + length {} overflows", e.offset, e.length),
            ));
        }
    }
    for &kind in order {
        let e = entries[kind.index()];
        if e.offset + e.length > blame.have {
            return Err(blame.truncated(kind.name(), e.offset + e.length));
        }
    }
    Ok(())
}

/// Step 5: every length as the header's counts require.
fn check_sizes(
    h: &RawHeader,
    entries: &[RawEntry; SECTION_COUNT],
    blame: &Blame,
) -> Result<(), GraphFileError> {
    let (n, m, k, w) = (h.n, h.m, h.num_sccs, h.num_wccs);
    let rs = size_of::<ConfigRecord>() as u64;
    let expect: [(Kind, Option<u64>, &str); 13] = [
        (Kind::Configs, n.checked_mul(rs), "n records"),
        (
            Kind::FwdOffsets,
            (n + 1).checked_mul(8),
            "n + 1 u64 offsets",
        ),
        (Kind::FwdTargets, m.checked_mul(4), "m u32 targets"),
        (
            Kind::RevOffsets,
            (n + 1).checked_mul(8),
            "n + 1 u64 offsets",
        ),
        (Kind::RevTargets, m.checked_mul(4), "m u32 targets"),
        (Kind::SccIds, n.checked_mul(4), "n u32 ids"),
        (Kind::WccIds, n.checked_mul(4), "n u32 ids"),
        (
            Kind::SccInfo,
            k.checked_mul(COMPONENT_RECORD_LEN as u64),
            "one 24-byte record per SCC",
        ),
        (
            Kind::WccInfo,
            w.checked_mul(COMPONENT_RECORD_LEN as u64),
            "one 24-byte record per WCC",
        ),
        (Kind::Closure, None, ""),
        (Kind::LabelOffsets, None, ""),
        (Kind::LabelEntries, None, ""),
        (Kind::LabelParents, None, ""),
    ];
    let label_entries_len = entries[Kind::LabelEntries.index()].length;
    for (kind, want, what) in expect {
        let len = entries[kind.index()].length;
        match want {
            Some(want) if want == len => {}
            None if kind == Kind::LabelOffsets => {
                let want = (2 * n + 1) * 8;
                if len != 0 && len != want {
                    return Err(blame.corrupt(
                        kind.name(),
                        format!("length {len} bytes, expected 0 (no labels) or {want} (2n + 1 u64 offsets; n = {n})"),
                    ));
                }
            }
            None if kind == Kind::LabelEntries => {
                if !len.is_multiple_of(4) {
                    return Err(blame.corrupt(kind.name(), format!("length {len} is not a whole number of u32 entries")));
                }
            }
            None if kind == Kind::LabelParents => {
                if len != label_entries_len {
                    return Err(blame.corrupt(
                        kind.name(),
                        format!("length {len} bytes, expected {label_entries_len} (one u32 parent link per label entry)"),
                    ));
                }
            }
            None if kind == Kind::Closure => {
                if !len.is_multiple_of(8) {
                    return Err(blame.corrupt(kind.name(), format!("length {len} is not a whole number of u64 words")));
                }
            }
            _ => {
                return Err(blame.corrupt(
                    kind.name(),
                    format!(
                        "length {len} bytes, expected {} ({what}; n = {n}, m = {m}, {k} SCCs, {w} WCCs)",
                        want.map_or("an impossible size".to_string(), |x| x.to_string())
                    ),
                ))
            }
        }
    }
    let meta_len = entries[Kind::Meta.index()].length;
    if meta_len == 0 || meta_len > META_LIMIT as u64 {
        return Err(blame.corrupt(
            "meta",
            format!("length {meta_len} bytes, expected 1 to {META_LIMIT}"),
        ));
    }
    Ok(())
}

/// Step 6: no overlaps, zero padding, nothing after the last section. Returns the byte
/// range of every section.
fn check_placement(
    bytes: &[u8],
    entries: &[RawEntry; SECTION_COUNT],
    order: &[Kind],
    blame: &Blame,
) -> Result<[Range<usize>; SECTION_COUNT], GraphFileError> {
    let mut by_offset = order.to_vec();
    by_offset.sort_by_key(|k| entries[k.index()].offset);
    let mut end = TABLE_END;
    let mut prev: Option<Kind> = None;
    for &kind in &by_offset {
        let e = entries[kind.index()];
        let start = e.offset as usize;
        if start < end {
            let what = prev.map_or("section table", Kind::name);
            return Err(blame.corrupt(kind.name(), format!("overlaps the {what}")));
        }
        if bytes[end..start].iter().any(|&b| b != 0) {
            return Err(blame.corrupt(
                "padding",
                format!("non-zero bytes between offsets {end} and {start}"),
            ));
        }
        end = start + e.length as usize;
        prev = Some(kind);
    }
    if end != bytes.len() {
        return Err(blame.corrupt(
            "file",
            format!("{} bytes after the last section", bytes.len() - end),
        ));
    }
    Ok(std::array::from_fn(|i| {
        let e = entries[i];
        e.offset as usize..(e.offset + e.length) as usize
    }))
}

/// Step 7: the checksum of every section, in table order.
fn check_checksums(
    bytes: &[u8],
    entries: &[RawEntry; SECTION_COUNT],
    order: &[Kind],
    sections: &[Range<usize>; SECTION_COUNT],
    blame: &Blame,
) -> Result<(), GraphFileError> {
    for &kind in order {
        let e = entries[kind.index()];
        let got = xxh3_64(&bytes[sections[kind.index()].clone()]);
        if got != e.checksum {
            return Err(blame.corrupt(
                kind.name(),
                format!(
                    "checksum mismatch (table {:#018x}, contents {got:#018x})",
                    e.checksum
                ),
            ));
        }
    }
    Ok(())
}

/// Step 8: the metadata decodes whole and hashes to the header's graph hash.
fn decode_meta(
    bytes: &[u8],
    sections: &[Range<usize>; SECTION_COUNT],
    h: &RawHeader,
    blame: &Blame,
) -> Result<GraphMeta, GraphFileError> {
    let meta_bytes = &bytes[sections[Kind::Meta.index()].clone()];
    let (meta, used): (GraphMeta, usize) =
        bincode::serde::decode_from_slice(meta_bytes, meta_config()).map_err(|e| {
            GraphFileError::Meta {
                path: blame.path(),
                reason: e.to_string(),
            }
        })?;
    if used != meta_bytes.len() {
        return Err(GraphFileError::Meta {
            path: blame.path(),
            reason: format!(
                "{} bytes left over after the metadata",
                meta_bytes.len() - used
            ),
        });
    }
    let computed = source_hash(&meta);
    if computed != h.graph_hash {
        return Err(GraphFileError::GraphHashMismatch {
            path: blame.path(),
            stored: h.graph_hash,
            computed,
        });
    }
    Ok(meta)
}

/// Every section viewed in place, for the structure and consistency checks.
struct Views<'a> {
    configs: &'a [ConfigRecord],
    fwd_off: &'a [u64],
    fwd_tgt: &'a [u32],
    rev_off: &'a [u64],
    rev_tgt: &'a [u32],
    scc: &'a [u32],
    wcc: &'a [u32],
    scc_info: &'a [SccInfo],
    wcc_info: &'a [WccInfo],
    closure: &'a [u64],
    label_offsets: &'a [u64],
    label_entries: &'a [u32],
    label_parents: &'a [u32],
}

impl<'a> Views<'a> {
    /// Step 9: every section cast to its element type (alignment and length re-checked).
    fn cast(
        bytes: &'a [u8],
        sections: &[Range<usize>; SECTION_COUNT],
        blame: &Blame,
    ) -> Result<Views<'a>, GraphFileError> {
        fn view<'a, T: Pod>(
            bytes: &'a [u8],
            sections: &[Range<usize>; SECTION_COUNT],
            kind: Kind,
            blame: &Blame,
        ) -> Result<&'a [T], GraphFileError> {
            bytemuck::try_cast_slice(&bytes[sections[kind.index()].clone()])
                .map_err(|e| blame.corrupt(kind.name(), format!("cannot be viewed in place: {e}")))
        }
        Ok(Views {
            configs: view(bytes, sections, Kind::Configs, blame)?,
            fwd_off: view(bytes, sections, Kind::FwdOffsets, blame)?,
            fwd_tgt: view(bytes, sections, Kind::FwdTargets, blame)?,
            rev_off: view(bytes, sections, Kind::RevOffsets, blame)?,
            rev_tgt: view(bytes, sections, Kind::RevTargets, blame)?,
            scc: view(bytes, sections, Kind::SccIds, blame)?,
            wcc: view(bytes, sections, Kind::WccIds, blame)?,
            scc_info: view(bytes, sections, Kind::SccInfo, blame)?,
            wcc_info: view(bytes, sections, Kind::WccInfo, blame)?,
            closure: view(bytes, sections, Kind::Closure, blame)?,
            label_offsets: view(bytes, sections, Kind::LabelOffsets, blame)?,
            label_entries: view(bytes, sections, Kind::LabelEntries, blame)?,
            label_parents: view(bytes, sections, Kind::LabelParents, blame)?,
        })
    }
}

/// Offsets start at 0, never decrease and end at the number of targets.
fn check_offsets(off: &[u64], m: usize) -> Result<(), String> {
    if off.first() != Some(&0) {
        return Err("the first offset is not 0".to_string());
    }
    if let Some(i) = off.windows(2).position(|p| p[0] > p[1]) {
        return Err(format!(
            "offsets decrease at vertex {i} ({} > {})",
            off[i],
            off[i + 1]
        ));
    }
    if off.last() != Some(&(m as u64)) {
        return Err(format!(
            "the last offset is {:?}, expected m = {m}",
            off.last()
        ));
    }
    Ok(())
}

/// Step 10, the checks that always run: offsets and a maximum over both CSRs
/// (sequential, vectorised) and O(n + SCCs + WCCs) for the component tables. Returns the
/// largest SCC's size.
///
/// What it guarantees: every index any accessor or search will use is in range (no
/// panic, no out-of-bounds view, no endless loop); component tables agree with the
/// per-vertex ids; each WCC has one base face (so `OtherBaseFace` is
/// only ever said of different components); closure rows are where the component table
/// says and every SCC reaches itself. What ties these to the edges is
/// `check_consistency`'s job.
fn check_structure(
    v: &Views,
    corrupt: &dyn Fn(&'static str, String) -> GraphFileError,
) -> Result<usize, GraphFileError> {
    let n = v.configs.len();
    let m = v.fwd_tgt.len();
    let (k, w) = (v.scc_info.len(), v.wcc_info.len());
    check_offsets(v.fwd_off, m).map_err(|r| corrupt("fwd_offsets", r))?;
    check_offsets(v.rev_off, m).map_err(|r| corrupt("rev_offsets", r))?;
    check_targets(v.fwd_off, v.fwd_tgt, n).map_err(|r| corrupt("fwd_targets", r))?;
    check_targets(v.rev_off, v.rev_tgt, n).map_err(|r| corrupt("rev_targets", r))?;

    // Components: ids in range, sizes and memberships consistent.
    let mut scc_len = vec![0u32; k];
    let mut wcc_len = vec![0u32; w];
    for u in 0..n {
        let (c, d) = (v.scc[u] as usize, v.wcc[u] as usize);
        if c >= k {
            return Err(corrupt(
                "scc_ids",
                format!("vertex {u} has SCC {c}, there are {k}"),
            ));
        }
        if d >= w {
            return Err(corrupt(
                "wcc_ids",
                format!("vertex {u} has WCC {d}, there are {w}"),
            ));
        }
        if v.scc_info[c].wcc as usize != d {
            return Err(corrupt(
                "scc_info",
                format!(
                    "SCC {c} is recorded in WCC {}, but its vertex {u} is in WCC {d}",
                    v.scc_info[c].wcc
                ),
            ));
        }
        if d < w && v.configs[u].base_face != v.wcc_info[d].base_face {
            return Err(corrupt(
                "wcc_info",
                format!(
                    "vertex {u} rests on face {}, its WCC {d} is recorded on face {}",
                    v.configs[u].base_face, v.wcc_info[d].base_face
                ),
            ));
        }
        scc_len[c] += 1;
        wcc_len[d] += 1;
    }
    let mut wcc_sccs = vec![0u32; w];
    let mut largest = 0usize;
    for (c, s) in v.scc_info.iter().enumerate() {
        if s.reserved != 0 {
            return Err(corrupt(
                "scc_info",
                format!("SCC {c}: reserved field is not zero"),
            ));
        }
        if s.len == 0 || s.len != scc_len[c] {
            return Err(corrupt(
                "scc_info",
                format!(
                    "SCC {c} is recorded with {} vertices, has {}",
                    s.len, scc_len[c]
                ),
            ));
        }
        let d = s.wcc as usize;
        if d >= w {
            return Err(corrupt(
                "scc_info",
                format!("SCC {c} names WCC {d}, there are {w}"),
            ));
        }
        if s.local != wcc_sccs[d] {
            return Err(corrupt(
                "scc_info",
                format!(
                    "SCC {c} has local index {}, expected {}",
                    s.local, wcc_sccs[d]
                ),
            ));
        }
        if s.low > s.post || s.post as usize >= k {
            return Err(corrupt(
                "scc_info",
                format!("SCC {c} has interval [{}, {}]", s.low, s.post),
            ));
        }
        wcc_sccs[d] += 1;
        largest = largest.max(s.len as usize);
    }
    let mut words = 0u64;
    for (d, info) in v.wcc_info.iter().enumerate() {
        if info.reserved != 0 {
            return Err(corrupt(
                "wcc_info",
                format!("WCC {d}: reserved field is not zero"),
            ));
        }
        if info.len == 0 || info.len != wcc_len[d] || info.num_sccs != wcc_sccs[d] {
            return Err(corrupt(
                "wcc_info",
                format!(
                    "WCC {d} is recorded with {} vertices and {} SCCs, has {} and {}",
                    info.len, info.num_sccs, wcc_len[d], wcc_sccs[d]
                ),
            ));
        }
        if info.closure_offset != NO_CLOSURE {
            if info.closure_offset != words {
                return Err(corrupt(
                    "wcc_info",
                    format!(
                        "WCC {d}: closure rows at word {}, expected {words}",
                        info.closure_offset
                    ),
                ));
            }
            words += u64::from(info.num_sccs) * info.words_per_row();
        }
    }
    if words != v.closure.len() as u64 {
        return Err(corrupt(
            "closure",
            format!("{} words, the components need {words}", v.closure.len()),
        ));
    }
    for (c, s) in v.scc_info.iter().enumerate() {
        let info = v.wcc_info[s.wcc as usize];
        if info.closure_offset != NO_CLOSURE {
            let word = info.closure_offset
                + u64::from(s.local) * info.words_per_row()
                + u64::from(s.local / 64);
            if v.closure[word as usize] >> (s.local % 64) & 1 == 0 {
                return Err(corrupt("closure", format!("SCC {c} does not reach itself")));
            }
        }
    }
    // Lengths were checked against n with the table: offsets are empty or 2n + 1, and
    // parents run parallel to entries.
    if v.label_offsets.is_empty() {
        if !v.label_entries.is_empty() {
            return Err(corrupt(
                "label_entries",
                format!("{} entries but no label offsets", v.label_entries.len()),
            ));
        }
    } else {
        check_offsets(v.label_offsets, v.label_entries.len())
            .map_err(|r| corrupt("label_offsets", r))?;
    }

    Ok(largest)
}

/// Every target is a vertex: a branch-free maximum over the whole array, which
/// vectorises; the slow search for the culprit only runs on failure.
fn check_targets(off: &[u64], tgt: &[u32], n: usize) -> Result<(), String> {
    let max = tgt.iter().fold(0u32, |a, &b| a.max(b));
    if tgt.is_empty() || (max as usize) < n {
        return Ok(());
    }
    let at = tgt.iter().position(|&t| t as usize >= n).unwrap_or(0);
    let u = off.partition_point(|&o| o <= at as u64).saturating_sub(1);
    Err(format!(
        "vertex {u} lists {}, there are {n} configurations",
        tgt[at]
    ))
}

/// Step 11: the derived sections agree with the edges, in one O(m) pass over the forward
/// lists: forward lists strictly increase without self-loops, the reverse lists are
/// exactly their transpose (so a backward search walks only real edges, and they are
/// sorted too), and every edge stays inside one WCC, never decreases the SCC id and
/// respects the interval labels (so every refutation the index makes is sound). Needs
/// `check_structure` to have passed.
fn check_consistency(
    v: &Views,
    corrupt: &dyn Fn(&'static str, String) -> GraphFileError,
) -> Result<(), GraphFileError> {
    let n = v.configs.len();
    // The loop only accumulates a verdict per list; `edge_diagnosis` finds the culprit.
    let key: Vec<u64> = (0..n)
        .map(|u| u64::from(v.wcc[u]) << 32 | u64::from(v.scc[u]))
        .collect();
    let mut cursor: Vec<u64> = v.rev_off[..n].to_vec();
    for u in 0..n {
        // In range: `check_structure` ran first.
        let list = &v.fwd_tgt[v.fwd_off[u] as usize..v.fwd_off[u + 1] as usize];
        let ku = key[u];
        let mut bad = false;
        let mut crosses = false;
        let mut prev: i64 = -1;
        for &t in list {
            // Strictly increasing, no self-loop.
            bad |= i64::from(t) <= prev || t as usize == u;
            prev = i64::from(t);
            let kt = key[t as usize];
            // Same WCC (high half equal) and SCC id not decreasing (low half).
            bad |= (kt >> 32 != ku >> 32) | ((kt as u32) < (ku as u32));
            crosses |= kt != ku;
            let c = &mut cursor[t as usize];
            bad |= *c >= v.rev_off[t as usize + 1] || v.rev_tgt[*c as usize] != u as u32;
            *c += 1;
        }
        if crosses && !bad {
            let a = v.scc_info[ku as u32 as usize];
            for &t in list {
                let b = v.scc_info[key[t as usize] as u32 as usize];
                bad |= key[t as usize] != ku && !(a.low <= b.low && b.post < a.post);
            }
        }
        if bad {
            return Err(edge_diagnosis(v, u, corrupt));
        }
    }
    if let Some(t) = (0..n).find(|&t| cursor[t] != v.rev_off[t + 1]) {
        return Err(corrupt(
            "rev_targets",
            format!("predecessors of {t} list vertices without an edge to {t}"),
        ));
    }
    let owners = labels::OwnerTable::new(v.label_offsets, v.label_entries.len());
    if let Some(view) = LabelView::new(
        n,
        v.label_offsets,
        v.label_entries,
        v.label_parents,
        &owners,
    ) {
        labels::check_entries(&view).map_err(|r| corrupt("label_entries", r))?;
    }
    Ok(())
}

/// The precise complaint about vertex `u`'s forward list, once the fast pass in
/// `check_consistency` has found something wrong with it (slow, runs at most once).
fn edge_diagnosis(
    v: &Views,
    u: usize,
    corrupt: &dyn Fn(&'static str, String) -> GraphFileError,
) -> GraphFileError {
    let n = v.configs.len();
    let list = &v.fwd_tgt[v.fwd_off[u] as usize..v.fwd_off[u + 1] as usize];
    let (cu, du) = (v.scc[u], v.wcc[u]);
    if let Some(p) = list.windows(2).position(|p| p[0] >= p[1]) {
        return corrupt(
            "fwd_targets",
            format!(
                "successors of {u} are not strictly increasing ({} then {})",
                list[p],
                list[p + 1]
            ),
        );
    }
    if list.binary_search(&(u as u32)).is_ok() {
        return corrupt(
            "fwd_targets",
            format!("vertex {u} lists itself (a self-loop)"),
        );
    }
    // The reverse lists were consumed in order up to `u`: recompute the cursors.
    let mut cursor: Vec<u64> = v.rev_off[..n].to_vec();
    for w in 0..u {
        for &t in &v.fwd_tgt[v.fwd_off[w] as usize..v.fwd_off[w + 1] as usize] {
            cursor[t as usize] += 1;
        }
    }
    for &t in list {
        let ti = t as usize;
        if v.wcc[ti] != du {
            return corrupt(
                "wcc_ids",
                format!("edge {u} -> {t} joins WCCs {du} and {}", v.wcc[ti]),
            );
        }
        let ct = v.scc[ti];
        if ct < cu {
            return corrupt(
                "scc_ids",
                format!("edge {u} -> {t} goes from SCC {cu} back to SCC {ct}"),
            );
        }
        if ct != cu {
            let (a, b) = (v.scc_info[cu as usize], v.scc_info[ct as usize]);
            if !(a.low <= b.low && b.post < a.post) {
                return corrupt(
                    "scc_info",
                    format!("interval labels of SCCs {cu} and {ct} contradict edge {u} -> {t}"),
                );
            }
        }
        let c = cursor[ti];
        if c >= v.rev_off[ti + 1] || v.rev_tgt[c as usize] != u as u32 {
            return corrupt(
                "rev_targets",
                format!("predecessors of {t} do not list {u} where edge {u} -> {t} puts it"),
            );
        }
        cursor[ti] += 1;
    }
    corrupt(
        "fwd_targets",
        format!("successors of {u} fail a check that no longer fails"),
    )
}
