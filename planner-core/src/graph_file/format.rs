//! The byte layout of a version-4 graph file, as `docs/graph-format.md` specifies it:
//! magic, version, byte order, the header and section-table records, the section kinds,
//! their alignment, the component records and the checksums and hashes.
//!
//! Everything here is shared by the writer ([`super::write`]) and the reader
//! ([`super::open`], [`super::validate`]), so that the two cannot disagree on a size or
//! an offset. The `const` assertions pin every size the format document quotes.

use super::GraphMeta;
use crate::graph;
use bytemuck::{Pod, Zeroable};
use schemas::ConfigRecord;
use std::mem::{offset_of, size_of};
use std::ops::Range;
use xxhash_rust::xxh3::xxh3_64;

/// The first eight bytes of every graph file.
///
/// Like PNG's signature: the high first byte catches 7-bit transports, `\r\n` and `\x1a`
/// catch line-ending conversion and text-mode reads, so a mangled copy is refused as "not
/// a graph file" rather than misread.
pub const MAGIC: [u8; 8] = *b"\x89IHMG\r\n\x1a";

/// The format version this build writes and the only one it reads.
pub const FORMAT_VERSION: u32 = 5;

/// Every section starts at a multiple of this many bytes: more than any element's
/// alignment, so typed views over the map are always aligned, and a cache line, so that
/// sections never share one.
pub const SECTION_ALIGN: usize = 64;

/// Written in the writer's byte order; a reader of the other order sees it swapped.
pub(crate) const BYTE_ORDER_MARK: u32 = 0x0102_0304;
/// Bytes of the fixed header at offset 0.
pub(crate) const HEADER_LEN: usize = 128;
/// Bytes of one section-table entry.
pub(crate) const ENTRY_LEN: usize = 32;
/// Sections of a version-4 file, all always present (an absent one is empty).
pub(crate) const SECTION_COUNT: usize = 14;
/// Where the section table ends and the first section may start.
pub(crate) const TABLE_END: usize = HEADER_LEN + SECTION_COUNT * ENTRY_LEN;
/// Byte range of `header_checksum` inside the header (zeroed while hashing).
pub(crate) const HEADER_CHECKSUM_AT: Range<usize> = 24..32;
/// `WccInfo::closure_offset` of a component stored without closure bitsets.
pub(crate) const NO_CLOSURE: u64 = u64::MAX;
/// Bytes of one configuration record (the `configs` section is `n` of them).
pub(crate) const RECORD_LEN: usize = 192;
/// Bytes of one [`SccInfo`] or [`WccInfo`] record.
pub(crate) const COMPONENT_RECORD_LEN: usize = 24;
/// Upper bound on what the metadata decoder may allocate. bincode allocates a string's
/// or byte vector's declared length before reading it, so without a limit a damaged
/// length could request exabytes and abort the process.
pub(crate) const META_LIMIT: usize = 256 << 20;

const _: () = assert!(size_of::<RawHeader>() == HEADER_LEN);
const _: () = assert!(size_of::<RawEntry>() == ENTRY_LEN);
// Field offsets of the header and of a table entry, as the format document's tables
// give them.
const _: () = assert!(
    offset_of!(RawHeader, magic) == 0
        && offset_of!(RawHeader, byte_order) == 8
        && offset_of!(RawHeader, version) == 12
        && offset_of!(RawHeader, header_len) == 16
        && offset_of!(RawHeader, section_count) == 20
        && offset_of!(RawHeader, header_checksum) == HEADER_CHECKSUM_AT.start
        && HEADER_CHECKSUM_AT.end - HEADER_CHECKSUM_AT.start == 8
        && offset_of!(RawHeader, graph_hash) == 32
        && offset_of!(RawHeader, n) == 40
        && offset_of!(RawHeader, m) == 48
        && offset_of!(RawHeader, num_sccs) == 56
        && offset_of!(RawHeader, num_wccs) == 64
        && offset_of!(RawHeader, record_size) == 72
        && offset_of!(RawHeader, flags) == 76
        && offset_of!(RawHeader, reserved) == 80
);
const _: () = assert!(
    offset_of!(RawEntry, kind) == 0
        && offset_of!(RawEntry, flags) == 4
        && offset_of!(RawEntry, offset) == 8
        && offset_of!(RawEntry, length) == 16
        && offset_of!(RawEntry, checksum) == 24
);
const _: () = assert!(TABLE_END == 576);
const _: () = assert!(size_of::<ConfigRecord>() == RECORD_LEN);
const _: () = assert!(size_of::<SccInfo>() == COMPONENT_RECORD_LEN);
const _: () = assert!(size_of::<WccInfo>() == COMPONENT_RECORD_LEN);

/// The bincode configuration of the metadata section (and of the graph hash): standard,
/// with the decode limit.
pub(crate) fn meta_config() -> bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<META_LIMIT>,
> {
    bincode::config::standard().with_limit::<META_LIMIT>()
}

/// The metadata section's bytes, or why `meta` cannot be stored (a reader would refuse
/// it).
pub(crate) fn encode_meta(meta: &GraphMeta) -> Result<Vec<u8>, String> {
    let bytes = bincode::serde::encode_to_vec(meta, meta_config())
        .map_err(|e| format!("metadata does not encode: {e}"))?;
    if bytes.len() > META_LIMIT {
        return Err(format!(
            "metadata is {} bytes, more than the {META_LIMIT} a reader accepts",
            bytes.len()
        ));
    }
    Ok(bytes)
}

/// The graph hash: xxh3-64 of the bincode encoding of `(object, gripper)`.
///
/// It identifies what a graph was built *from* (the provenance strings, method and layer
/// count are left out), so a server can check that a graph matches the object and
/// gripper it was asked about without comparing the whole metadata.
pub fn source_hash(meta: &GraphMeta) -> u64 {
    // Encoding into a Vec only fails for types serde cannot represent, and these are
    // plain structs; an empty encoding would still give a deterministic hash.
    let bytes = bincode::serde::encode_to_vec((&meta.object, &meta.gripper), meta_config())
        .unwrap_or_default();
    xxh3_64(&bytes)
}

/// The fixed header at offset 0. Field positions are part of the format: `magic`,
/// `byte_order` and `version` keep their offsets in every future version so that any
/// reader can tell which version it is looking at.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(crate) struct RawHeader {
    pub(crate) magic: [u8; 8],
    pub(crate) byte_order: u32,
    pub(crate) version: u32,
    pub(crate) header_len: u32,
    pub(crate) section_count: u32,
    pub(crate) header_checksum: u64,
    pub(crate) graph_hash: u64,
    pub(crate) n: u64,
    pub(crate) m: u64,
    pub(crate) num_sccs: u64,
    pub(crate) num_wccs: u64,
    pub(crate) record_size: u32,
    pub(crate) flags: u32,
    pub(crate) reserved: [u64; 6],
}

/// One entry of the section table.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(crate) struct RawEntry {
    pub(crate) kind: u32,
    pub(crate) flags: u32,
    pub(crate) offset: u64,
    pub(crate) length: u64,
    pub(crate) checksum: u64,
}

/// xxh3-64 of header and section table (the first [`TABLE_END`] bytes of `head`) with
/// the checksum field taken as zero.
pub(crate) fn header_checksum(head: &[u8]) -> u64 {
    let mut buf = [0u8; TABLE_END];
    buf.copy_from_slice(&head[..TABLE_END]);
    buf[HEADER_CHECKSUM_AT].fill(0);
    xxh3_64(&buf)
}

/// Per strongly connected component, indexed by SCC id (ids are a topological order of
/// the condensation: every edge goes from a lower or equal id to a higher or equal one).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
pub(crate) struct SccInfo {
    /// Number of configurations in the SCC.
    pub(crate) len: u32,
    /// The weakly connected component containing it.
    pub(crate) wcc: u32,
    /// Its rank among the SCCs of its WCC, in id order: its row and bit in the closure.
    pub(crate) local: u32,
    /// Interval label: smallest post-order number among the SCCs it reaches.
    pub(crate) low: u32,
    /// Interval label: its own post-order number in a DFS of the condensation.
    pub(crate) post: u32,
    /// Zero.
    pub(crate) reserved: u32,
}

/// Per weakly connected component, indexed by WCC id.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
pub(crate) struct WccInfo {
    /// First word of this component's closure rows in the closure section, or
    /// [`NO_CLOSURE`] when the budget did not allow them.
    pub(crate) closure_offset: u64,
    /// Number of configurations.
    pub(crate) len: u32,
    /// Number of SCCs, also the bit width of its closure rows.
    pub(crate) num_sccs: u32,
    /// The base face shared by all its configurations (edges never change base face).
    pub(crate) base_face: u32,
    /// Zero.
    pub(crate) reserved: u32,
}

impl WccInfo {
    /// Words in one of this component's closure rows.
    pub(crate) fn words_per_row(&self) -> u64 {
        graph::words_per_row(self.num_sccs)
    }
}

/// The sections of a version-4 file, in the order the writer lays them out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Meta,
    Configs,
    FwdOffsets,
    FwdTargets,
    RevOffsets,
    RevTargets,
    SccIds,
    WccIds,
    SccInfo,
    WccInfo,
    Closure,
    LabelOffsets,
    LabelEntries,
    LabelParents,
}

impl Kind {
    /// Every kind, in layout (and table) order.
    pub(crate) const ALL: [Kind; SECTION_COUNT] = [
        Kind::Meta,
        Kind::Configs,
        Kind::FwdOffsets,
        Kind::FwdTargets,
        Kind::RevOffsets,
        Kind::RevTargets,
        Kind::SccIds,
        Kind::WccIds,
        Kind::SccInfo,
        Kind::WccInfo,
        Kind::Closure,
        Kind::LabelOffsets,
        Kind::LabelEntries,
        Kind::LabelParents,
    ];

    /// The code stored in the table; 0 is never used so an all-zero entry is invalid.
    pub(crate) fn code(self) -> u32 {
        self as u32 + 1
    }

    /// The kind a table entry names, if any.
    pub(crate) fn from_code(code: u32) -> Option<Kind> {
        let i = code.checked_sub(1)? as usize;
        Kind::ALL.get(i).copied()
    }

    /// Its position in [`Kind::ALL`], which indexes per-section arrays.
    pub(crate) fn index(self) -> usize {
        self as usize
    }

    /// The name errors and `docs/graph-format.md` use.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Kind::Meta => "meta",
            Kind::Configs => "configs",
            Kind::FwdOffsets => "fwd_offsets",
            Kind::FwdTargets => "fwd_targets",
            Kind::RevOffsets => "rev_offsets",
            Kind::RevTargets => "rev_targets",
            Kind::SccIds => "scc_ids",
            Kind::WccIds => "wcc_ids",
            Kind::SccInfo => "scc_info",
            Kind::WccInfo => "wcc_info",
            Kind::Closure => "closure",
            Kind::LabelOffsets => "label_offsets",
            Kind::LabelEntries => "label_entries",
            Kind::LabelParents => "label_parents",
        }
    }
}

/// `x` rounded up to the next section boundary.
pub(crate) fn align_up(x: usize) -> usize {
    x.div_ceil(SECTION_ALIGN) * SECTION_ALIGN
}
