//! The graph file: configurations and transition edges, memory-mapped and read in place.
//!
//! A graph file holds everything a planner needs to answer queries without building
//! anything at start-up: the configurations ([`ConfigRecord`]s, viewed in place), the
//! forward and reverse adjacency in CSR form, the strongly and weakly connected components
//! and a reachability index over the SCC condensation. The byte layout, the validation
//! order and the reasoning behind the reachability index are in `docs/graph-format.md`;
//! this module is the only writer and reader of that format.
//!
//! * [`write_graph`] (or [`write_graph_with`]) computes the derived data and writes the
//!   file atomically (temporary file, fsync, rename, fsync of the directory), because a
//!   file that changes under a live map is undefined behaviour for every reader.
//! * [`Graph::open`] maps the file read-only and validates it completely before handing
//!   out any view, so that no accessor and no search can read out of bounds or panic,
//!   and (with the default [`OpenOptions`]) no search walks an edge the file does not
//!   contain.

use crate::gripper::Gripper;
use crate::labels::{self, Adjacency, LabelView, Labels, LabelsSkipped, BYTES_PER_ENTRY};
use crate::mesh::{MeshError, Polyhedron};
use crate::progress::{Progress, Quiet};
use bytemuck::{Pod, Zeroable};
use schemas::ConfigRecord;
use serde::{Deserialize, Serialize};
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::mem::size_of;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use xxhash_rust::xxh3::xxh3_64;

/// The object as stored in a graph file: enough to re-check and to render.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectMeta {
    /// Mesh vertices.
    pub vertices: Vec<[f64; 3]>,
    /// Face loops into `vertices`, counter-clockwise seen from outside, in face order.
    pub faces: Vec<Vec<u32>>,
}

impl ObjectMeta {
    /// The description of `poly`: its vertices and face loops, in its face order.
    pub fn of(poly: &Polyhedron) -> ObjectMeta {
        ObjectMeta {
            vertices: poly.vertices().iter().map(|p| [p.x, p.y, p.z]).collect(),
            faces: poly
                .faces()
                .iter()
                .map(|f| f.loop_.iter().map(|&v| v as u32).collect())
                .collect(),
        }
    }

    /// The polyhedron again, with the same face numbers (the loops are its maximal faces
    /// already, so nothing merges), checked like any mesh.
    pub fn polyhedron(&self) -> Result<Polyhedron, MeshError> {
        let vertices = self
            .vertices
            .iter()
            .map(|v| nalgebra::Point3::new(v[0], v[1], v[2]))
            .collect();
        let polygons = self
            .faces
            .iter()
            .map(|f| f.iter().map(|&v| v as usize).collect())
            .collect();
        Polyhedron::from_polygons(vertices, polygons, "graph metadata")
    }

    /// The object's size (bounding-box diagonal), without rebuilding the polyhedron.
    pub fn size(&self) -> f64 {
        crate::pose::size_of(self.vertices.iter().copied())
    }
}

/// Metadata of a graph: what it was built from, encoded with bincode in its own section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraphMeta {
    /// The object.
    pub object: ObjectMeta,
    /// The gripper.
    pub gripper: Gripper,
    /// Where the object came from (a path, or "bundled").
    pub object_source: String,
    /// Where the gripper came from.
    pub gripper_source: String,
    /// Edge construction method ("dominance" or "brute").
    pub method: String,
    /// Layer count (position prototypes).
    pub layers: u32,
}

/// Everything a graph file is written from.
pub struct GraphData<'a> {
    /// Metadata.
    pub meta: &'a GraphMeta,
    /// Configurations, indexed by id.
    pub configs: &'a [ConfigRecord],
    /// Edges `(from, to)`, sorted and without duplicates.
    pub edges: &'a [(u32, u32)],
}

// ---------------------------------------------------------------------------------------
// Format constants
// ---------------------------------------------------------------------------------------

/// The first eight bytes of every graph file.
///
/// Like PNG's signature: the high first byte catches 7-bit transports, `\r\n` and `\x1a`
/// catch line-ending conversion and text-mode reads, so a mangled copy is refused as "not
/// a graph file" rather than misread.
pub const MAGIC: [u8; 8] = *b"\x89IHMG\r\n\x1a";

/// The format version this build writes and the only one it reads.
pub const FORMAT_VERSION: u32 = 4;

/// Every section starts at a multiple of this many bytes: more than any element's
/// alignment, so typed views over the map are always aligned, and a cache line, so that
/// sections never share one.
pub const SECTION_ALIGN: usize = 64;

/// Default size budget for the transitive-closure bitsets (see [`WriteOptions`]).
pub const DEFAULT_CLOSURE_BUDGET: u64 = 64 << 20;

/// Default [`WriteOptions::label_budget_bytes`]: 256 MiB of distance labels, half again what
/// the default graph needs. Labels grow much faster than the graph (the first hubs of a
/// big graph label most of it), and a build notices an overrun only by building that
/// much, so a budget far above what fits also means a long wait for nothing: 18 s on
/// the 20x20 grid with this one, 77 s with 1 GiB before the searches counted as they went.
pub const DEFAULT_LABEL_BUDGET: u64 = 256 << 20;

/// Written in the writer's byte order; a reader of the other order sees it swapped.
const BYTE_ORDER_MARK: u32 = 0x0102_0304;
const HEADER_LEN: usize = 128;
const ENTRY_LEN: usize = 32;
const SECTION_COUNT: usize = 14;
const TABLE_END: usize = HEADER_LEN + SECTION_COUNT * ENTRY_LEN;
/// Byte range of `header_checksum` inside the header (zeroed while hashing).
const HEADER_CHECKSUM_AT: Range<usize> = 24..32;
/// `WccInfo::closure_offset` of a component stored without closure bitsets.
const NO_CLOSURE: u64 = u64::MAX;
/// Upper bound on what the metadata decoder may allocate. bincode allocates a string's
/// or byte vector's declared length before reading it, so without a limit a damaged
/// length could request exabytes and abort the process.
const META_LIMIT: usize = 256 << 20;

fn meta_config() -> bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<META_LIMIT>,
> {
    bincode::config::standard().with_limit::<META_LIMIT>()
}

/// The fixed header at offset 0. Field positions are part of the format: `magic`,
/// `byte_order` and `version` keep their offsets in every future version so that any
/// reader can tell which version it is looking at.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct RawHeader {
    magic: [u8; 8],
    byte_order: u32,
    version: u32,
    header_len: u32,
    section_count: u32,
    header_checksum: u64,
    graph_hash: u64,
    n: u64,
    m: u64,
    num_sccs: u64,
    num_wccs: u64,
    record_size: u32,
    flags: u32,
    reserved: [u64; 6],
}

/// One entry of the section table.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct RawEntry {
    kind: u32,
    flags: u32,
    offset: u64,
    length: u64,
    checksum: u64,
}

const _: () = assert!(size_of::<RawHeader>() == HEADER_LEN);
const _: () = assert!(size_of::<RawEntry>() == ENTRY_LEN);
const _: () = assert!(size_of::<SccInfo>() == 24);
const _: () = assert!(size_of::<WccInfo>() == 24);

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
    pub(crate) reserved: u32,
}

/// Per weakly connected component, indexed by WCC id.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
pub(crate) struct WccInfo {
    /// First word of this component's closure rows in the closure section, or
    /// `NO_CLOSURE` when the budget did not allow them.
    pub(crate) closure_offset: u64,
    /// Number of configurations.
    pub(crate) len: u32,
    /// Number of SCCs, also the bit width of its closure rows.
    pub(crate) num_sccs: u32,
    /// The base face shared by all its configurations (edges never change base face).
    pub(crate) base_face: u32,
    pub(crate) reserved: u32,
}

impl WccInfo {
    fn words_per_row(&self) -> u64 {
        u64::from(self.num_sccs).div_ceil(64)
    }
}

/// The sections of a version-4 file, in the order the writer lays them out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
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
    const ALL: [Kind; SECTION_COUNT] = [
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
    fn code(self) -> u32 {
        self as u32 + 1
    }

    fn from_code(code: u32) -> Option<Kind> {
        let i = code.checked_sub(1)? as usize;
        Kind::ALL.get(i).copied()
    }

    fn index(self) -> usize {
        self as usize
    }

    fn name(self) -> &'static str {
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

fn align_up(x: usize) -> usize {
    x.div_ceil(SECTION_ALIGN) * SECTION_ALIGN
}

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// Why a graph file could not be written or opened. Every message names the file.
#[derive(thiserror::Error, Debug)]
pub enum GraphFileError {
    /// An operating-system call failed.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// The file (or directory) concerned.
        path: PathBuf,
        /// What was being done ("cannot open", "cannot rename into place", ...).
        action: &'static str,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// The file does not start with [`MAGIC`]: it is some other kind of file.
    #[error("{}: not a graph file (wrong magic bytes)", path.display())]
    NotAGraphFile {
        /// The file.
        path: PathBuf,
    },
    /// The file is a graph file of another format version.
    #[error(
        "{}: graph file format version {found}, but this build reads version {expected} \
         only; rebuild the graph",
        path.display()
    )]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u32,
        /// The version this build reads ([`FORMAT_VERSION`]).
        expected: u32,
    },
    /// The byte-order mark is not this machine's: the file was written on a machine of
    /// the other byte order (or the mark is damaged). Views are read in place, so the
    /// file cannot be used here.
    #[error("{}: {}", path.display(), byte_order_message(*found))]
    ByteOrder {
        /// The file.
        path: PathBuf,
        /// The mark as read in this machine's byte order.
        found: u32,
    },
    /// The file ends before the named part does.
    #[error(
        "{}: truncated: the {section} section needs the file to be at least {need} bytes \
         long, it has {have}",
        path.display()
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// The first part (in table order) that does not fit: "header", "section table"
        /// or a section name.
        section: &'static str,
        /// Bytes the file would need.
        need: u64,
        /// Bytes it has.
        have: u64,
    },
    /// A checksum does not match or the content breaks an invariant of the format.
    #[error("{}: corrupt {section}: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// "header", "section table", "padding", "file" or a section name.
        section: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The metadata section does not decode.
    #[error("{}: metadata does not decode: {reason}", path.display())]
    Meta {
        /// The file.
        path: PathBuf,
        /// The decoder's complaint.
        reason: String,
    },
    /// The metadata decodes but does not hash to the header's graph hash.
    #[error(
        "{}: metadata hashes to {computed:#018x} but the header records graph hash \
         {stored:#018x}",
        path.display()
    )]
    GraphHashMismatch {
        /// The file.
        path: PathBuf,
        /// The header's graph hash.
        stored: u64,
        /// [`source_hash`] of the decoded metadata.
        computed: u64,
    },
    /// [`write_graph`] was given data that breaks the format's preconditions.
    #[error("{}: cannot write graph: {reason}", path.display())]
    InvalidInput {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong with the input.
        reason: String,
    },
}

fn byte_order_message(found: u32) -> String {
    if found == BYTE_ORDER_MARK.swap_bytes() {
        "written on a machine of the other byte order; graph files are read in place and \
         must be rebuilt on this machine"
            .to_string()
    } else {
        format!("byte-order mark {found:#010x} is damaged (expected {BYTE_ORDER_MARK:#010x})")
    }
}

// ---------------------------------------------------------------------------------------
// Hash of the sources
// ---------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------

/// Choices of the writer.
#[derive(Clone, Debug)]
pub struct WriteOptions {
    /// Most bytes the transitive-closure bitsets may take. The closure of a weakly
    /// connected component with `k` SCCs takes `k * ceil(k / 64) * 8` bytes; components
    /// are given bitsets in id order while they fit, the others fall back to interval
    /// labels plus the (pruned) search itself. Default [`DEFAULT_CLOSURE_BUDGET`].
    pub closure_budget_bytes: u64,
    /// Most bytes the distance labels ([`crate::labels`]) may take, 8 per entry; `0`
    /// writes none. Labels that outgrow it are dropped whole (the file then has none,
    /// and plans are found by search), never cut. Default [`DEFAULT_LABEL_BUDGET`].
    pub label_budget_bytes: u64,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            closure_budget_bytes: DEFAULT_CLOSURE_BUDGET,
            label_budget_bytes: DEFAULT_LABEL_BUDGET,
        }
    }
}

/// What [`write_graph`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WriteSummary {
    /// File size in bytes.
    pub bytes: u64,
    /// Configurations.
    pub n: u64,
    /// Edges.
    pub m: u64,
    /// Strongly connected components.
    pub num_sccs: u64,
    /// Configurations in the largest SCC.
    pub largest_scc: u64,
    /// Weakly connected components.
    pub num_wccs: u64,
    /// Bytes of closure bitsets written.
    pub closure_bytes: u64,
    /// Weakly connected components left without closure bitsets by the budget.
    pub wccs_without_closure: u64,
    /// Distance-label entries written (both directions; 0 without labels).
    pub label_entries: u64,
    /// Bytes of the three label sections.
    pub label_bytes: u64,
    /// Why the file has no distance labels, if it has none.
    pub labels_skipped: Option<LabelsSkipped>,
    /// Time spent building the labels, in milliseconds.
    pub label_millis: u64,
}

/// Writes a graph file with the default [`WriteOptions`]. See [`write_graph_with`].
pub fn write_graph(path: &Path, data: &GraphData) -> Result<WriteSummary, GraphFileError> {
    write_graph_with(path, data, &WriteOptions::default())
}

/// Computes the CSR adjacency, components and reachability index of `data` and writes
/// them to `path` atomically.
///
/// The input must have fewer than 2^32 - 1 configurations and edges sorted, without
/// duplicates or self-loops, between configurations of the same base face (the model
/// never changes base face along an edge); anything else is refused as
/// [`GraphFileError::InvalidInput`] before a byte is written.
///
/// The file is written to a temporary file in the same directory, synced, renamed over
/// `path` and the directory synced: readers that have the old file mapped keep a valid
/// map (a file changed under a live map is undefined behaviour), and a crash or error
/// leaves either the old file or the new one, never a mixture. On error the temporary
/// file is removed and any previous file at `path` is untouched.
///
/// Cost: O(n + m) for the CSR and components, O(m log m) for the condensation, and
/// O(Σ edges × row words) for the closure bitsets, whose size [`WriteOptions`] bounds.
///
/// The distance labels cost far more than the rest: about 10 s and 180 MB for the
/// default graph (`docs/graph-format.md`); [`WriteOptions::label_budget_bytes`] bounds
/// them and [`write_graph_with_progress`] reports on them.
pub fn write_graph_with(
    path: &Path,
    data: &GraphData,
    opts: &WriteOptions,
) -> Result<WriteSummary, GraphFileError> {
    write_graph_with_progress(path, data, opts, &Quiet)
}

/// [`write_graph_with`], telling `progress` how the distance labels are coming on (one
/// stage, "distance labels", counted in hubs).
pub fn write_graph_with_progress(
    path: &Path,
    data: &GraphData,
    opts: &WriteOptions,
    progress: &dyn Progress,
) -> Result<WriteSummary, GraphFileError> {
    write_impl(path, data, opts, progress, &mut |_| Ok(()))
}

/// The writer, with a hook called after each section is handed to the writer (tests use
/// it to fail half-way through).
fn write_impl(
    path: &Path,
    data: &GraphData,
    opts: &WriteOptions,
    progress: &dyn Progress,
    after_section: &mut dyn FnMut(usize) -> io::Result<()>,
) -> Result<WriteSummary, GraphFileError> {
    let encoded = Encoded::new(path, data, opts, progress)?;
    let tmp = TempFile::create(path)?;
    let io_err = |action: &'static str| {
        let p = tmp.path.clone();
        move |source| GraphFileError::Io {
            path: p,
            action,
            source,
        }
    };
    {
        let file = tmp.file.as_ref().ok_or_else(|| {
            io_err("cannot write temporary file")(io::Error::other("temporary file already closed"))
        })?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        encoded
            .write_to(&mut w, after_section)
            .and_then(|()| w.flush())
            .map_err(io_err("cannot write temporary file"))?;
        drop(w);
        file.sync_all()
            .map_err(io_err("cannot sync temporary file"))?;
    }
    tmp.persist(path)?;
    Ok(encoded.summary())
}

/// A graph laid out for writing: header, table and the derived data, all checksummed.
struct Encoded<'a> {
    head: Vec<u8>,
    entries: [RawEntry; SECTION_COUNT],
    meta_bytes: Vec<u8>,
    configs: &'a [ConfigRecord],
    edges: usize,
    index: Index,
    file_len: usize,
}

impl<'a> Encoded<'a> {
    fn new(
        path: &Path,
        data: &GraphData<'a>,
        opts: &WriteOptions,
        progress: &dyn Progress,
    ) -> Result<Encoded<'a>, GraphFileError> {
        let invalid = |reason: String| GraphFileError::InvalidInput {
            path: path.to_path_buf(),
            reason,
        };
        check_input(data).map_err(invalid)?;
        let meta_bytes = bincode::serde::encode_to_vec(data.meta, meta_config())
            .map_err(|e| invalid(format!("metadata does not encode: {e}")))?;
        if meta_bytes.len() > META_LIMIT {
            return Err(invalid(format!(
                "metadata is {} bytes, more than the {META_LIMIT} a reader accepts",
                meta_bytes.len()
            )));
        }
        let mut enc = Encoded {
            head: Vec::new(),
            entries: [RawEntry::zeroed(); SECTION_COUNT],
            meta_bytes,
            configs: data.configs,
            edges: data.edges.len(),
            index: Index::build(data, opts, progress),
            file_len: 0,
        };
        let mut entries = [RawEntry::zeroed(); SECTION_COUNT];
        let mut offset = align_up(TABLE_END);
        let mut file_len = offset;
        for (i, bytes) in enc.sections().iter().enumerate() {
            entries[i] = RawEntry {
                kind: Kind::ALL[i].code(),
                flags: 0,
                offset: offset as u64,
                length: bytes.len() as u64,
                checksum: xxh3_64(bytes),
            };
            file_len = offset + bytes.len();
            offset = align_up(file_len);
        }
        let header = RawHeader {
            magic: MAGIC,
            byte_order: BYTE_ORDER_MARK,
            version: FORMAT_VERSION,
            header_len: HEADER_LEN as u32,
            section_count: SECTION_COUNT as u32,
            header_checksum: 0,
            graph_hash: source_hash(data.meta),
            n: data.configs.len() as u64,
            m: data.edges.len() as u64,
            num_sccs: enc.index.scc_info.len() as u64,
            num_wccs: enc.index.wcc_info.len() as u64,
            record_size: size_of::<ConfigRecord>() as u32,
            flags: 0,
            reserved: [0; 6],
        };
        let mut head = Vec::with_capacity(TABLE_END);
        head.extend_from_slice(bytemuck::bytes_of(&header));
        for e in &entries {
            head.extend_from_slice(bytemuck::bytes_of(e));
        }
        let checksum = header_checksum(&head);
        head[HEADER_CHECKSUM_AT].copy_from_slice(&checksum.to_ne_bytes());
        enc.head = head;
        enc.entries = entries;
        enc.file_len = file_len;
        Ok(enc)
    }

    /// Section contents in `Kind::ALL` order.
    fn sections(&self) -> [&[u8]; SECTION_COUNT] {
        let ix = &self.index;
        [
            &self.meta_bytes,
            bytemuck::cast_slice(self.configs),
            bytemuck::cast_slice(&ix.fwd_off),
            bytemuck::cast_slice(&ix.fwd_tgt),
            bytemuck::cast_slice(&ix.rev_off),
            bytemuck::cast_slice(&ix.rev_tgt),
            bytemuck::cast_slice(&ix.scc),
            bytemuck::cast_slice(&ix.wcc),
            bytemuck::cast_slice(&ix.scc_info),
            bytemuck::cast_slice(&ix.wcc_info),
            bytemuck::cast_slice(&ix.closure),
            bytemuck::cast_slice(&ix.labels.offsets),
            bytemuck::cast_slice(&ix.labels.entries),
            bytemuck::cast_slice(&ix.labels.parents),
        ]
    }

    fn write_to(
        &self,
        w: &mut dyn Write,
        after_section: &mut dyn FnMut(usize) -> io::Result<()>,
    ) -> io::Result<()> {
        let zeros = [0u8; SECTION_ALIGN];
        w.write_all(&self.head)?;
        let mut pos = self.head.len();
        for (i, (entry, bytes)) in self.entries.iter().zip(self.sections()).enumerate() {
            let start = entry.offset as usize;
            w.write_all(&zeros[..start - pos])?;
            w.write_all(bytes)?;
            pos = start + bytes.len();
            after_section(i)?;
        }
        debug_assert_eq!(pos, self.file_len);
        Ok(())
    }

    fn summary(&self) -> WriteSummary {
        let ix = &self.index;
        let largest_scc = ix
            .scc_info
            .iter()
            .map(|s| u64::from(s.len))
            .max()
            .unwrap_or(0);
        let with_closure = ix
            .wcc_info
            .iter()
            .filter(|w| w.closure_offset != NO_CLOSURE)
            .count();
        WriteSummary {
            bytes: self.file_len as u64,
            n: self.configs.len() as u64,
            m: self.edges as u64,
            num_sccs: ix.scc_info.len() as u64,
            largest_scc,
            num_wccs: ix.wcc_info.len() as u64,
            closure_bytes: (ix.closure.len() * 8) as u64,
            wccs_without_closure: (ix.wcc_info.len() - with_closure) as u64,
            label_entries: ix.labels.entries.len() as u64,
            label_bytes: ix.labels.offsets.len() as u64 * 8
                + ix.labels.entries.len() as u64 * BYTES_PER_ENTRY,
            labels_skipped: ix.labels_skipped.clone(),
            label_millis: ix.label_millis,
        }
    }
}

/// xxh3-64 of header and section table with the checksum field taken as zero.
fn header_checksum(head: &[u8]) -> u64 {
    let mut buf = [0u8; TABLE_END];
    buf.copy_from_slice(&head[..TABLE_END]);
    buf[HEADER_CHECKSUM_AT].fill(0);
    xxh3_64(&buf)
}

fn check_input(data: &GraphData) -> Result<(), String> {
    let n = data.configs.len();
    if n >= u32::MAX as usize {
        return Err(format!(
            "{n} configurations; ids must fit in u32 with one value to spare"
        ));
    }
    let mut prev: Option<(u32, u32)> = None;
    for (i, &(u, v)) in data.edges.iter().enumerate() {
        if u as usize >= n || v as usize >= n {
            return Err(format!(
                "edge {i} ({u} -> {v}) names a configuration >= {n}"
            ));
        }
        if u == v {
            return Err(format!(
                "edge {i} ({u} -> {u}) is a self-loop; the model has none"
            ));
        }
        if let Some(p) = prev {
            if p >= (u, v) {
                return Err(format!(
                    "edges are not sorted and deduplicated: edge {i} ({u} -> {v}) follows \
                     ({} -> {})",
                    p.0, p.1
                ));
            }
        }
        let (fu, fv) = (
            data.configs[u as usize].base_face,
            data.configs[v as usize].base_face,
        );
        if fu != fv {
            return Err(format!(
                "edge {i} ({u} -> {v}) joins base faces {fu} and {fv}; edges keep the base face"
            ));
        }
        prev = Some((u, v));
    }
    Ok(())
}

/// A temporary file next to its destination, removed on drop unless persisted.
struct TempFile {
    path: PathBuf,
    file: Option<File>,
    persisted: bool,
}

impl TempFile {
    fn create(dest: &Path) -> Result<TempFile, GraphFileError> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let name = dest
            .file_name()
            .ok_or_else(|| GraphFileError::InvalidInput {
                path: dest.to_path_buf(),
                reason: "the path has no file name".to_string(),
            })?;
        let dir = parent_dir(dest);
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(
            ".{}.{}.tmp",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let path = dir.join(tmp_name);
        // create_new: never clobber a file someone else is writing.
        let file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|source| GraphFileError::Io {
                path: path.clone(),
                action: "cannot create temporary file",
                source,
            })?;
        Ok(TempFile {
            path,
            file: Some(file),
            persisted: false,
        })
    }

    fn persist(mut self, dest: &Path) -> Result<(), GraphFileError> {
        self.file = None;
        fs::rename(&self.path, dest).map_err(|source| GraphFileError::Io {
            path: dest.to_path_buf(),
            action: "cannot rename the new graph into place",
            source,
        })?;
        self.persisted = true;
        sync_dir(&parent_dir(dest))
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if !self.persisted {
            self.file = None;
            // Best effort: the error being reported is the one that matters.
            let _ = fs::remove_file(&self.path);
        }
    }
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Makes the rename durable: until the directory entry is synced a crash may forget it.
fn sync_dir(dir: &Path) -> Result<(), GraphFileError> {
    #[cfg(unix)]
    {
        let io = |source| GraphFileError::Io {
            path: dir.to_path_buf(),
            action: "cannot sync directory after rename",
            source,
        };
        File::open(dir).map_err(io)?.sync_all().map_err(io)?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// The derived data of a graph, as written.
struct Index {
    fwd_off: Vec<u64>,
    fwd_tgt: Vec<u32>,
    rev_off: Vec<u64>,
    rev_tgt: Vec<u32>,
    scc: Vec<u32>,
    wcc: Vec<u32>,
    scc_info: Vec<SccInfo>,
    wcc_info: Vec<WccInfo>,
    closure: Vec<u64>,
    labels: Labels,
    labels_skipped: Option<LabelsSkipped>,
    label_millis: u64,
}

impl Index {
    /// Builds everything from validated input (see `check_input`).
    fn build(data: &GraphData, opts: &WriteOptions, progress: &dyn Progress) -> Index {
        let closure_budget = opts.closure_budget_bytes;
        let n = data.configs.len();
        let (fwd_off, fwd_tgt, rev_off, rev_tgt) = build_csr(n, data.edges);
        let tarjan = tarjan_scc(&fwd_off, &fwd_tgt);
        let k = tarjan.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
        // Tarjan completes sinks first; reversing its numbering gives a topological order.
        let scc: Vec<u32> = tarjan
            .iter()
            .map(|&c| (k - 1 - c as usize) as u32)
            .collect();
        let wcc = weak_components(&fwd_off, &fwd_tgt, &rev_off, &rev_tgt);
        let w = wcc.iter().map(|&c| c as usize + 1).max().unwrap_or(0);

        let (cond_off, cond_tgt) = condensation(k, &scc, &fwd_off, &fwd_tgt);
        let (low, post) = interval_labels(k, &cond_off, &cond_tgt);

        let mut scc_info = vec![SccInfo::zeroed(); k];
        let mut wcc_info = vec![WccInfo::zeroed(); w];
        for v in 0..n {
            let (c, d) = (scc[v] as usize, wcc[v] as usize);
            scc_info[c].len += 1;
            scc_info[c].wcc = d as u32;
            if wcc_info[d].len == 0 {
                wcc_info[d].base_face = data.configs[v].base_face;
            }
            wcc_info[d].len += 1;
        }
        for c in 0..k {
            let d = scc_info[c].wcc as usize;
            scc_info[c].local = wcc_info[d].num_sccs;
            scc_info[c].low = low[c];
            scc_info[c].post = post[c];
            wcc_info[d].num_sccs += 1;
        }

        let mut words = 0u64;
        for info in &mut wcc_info {
            let need = u64::from(info.num_sccs) * info.words_per_row();
            if (words + need) * 8 <= closure_budget {
                info.closure_offset = words;
                words += need;
            } else {
                info.closure_offset = NO_CLOSURE;
            }
        }
        let mut closure = vec![0u64; words as usize];
        // Reverse topological order: every successor's row is complete before it is used.
        for c in (0..k).rev() {
            let s = scc_info[c];
            let info = wcc_info[s.wcc as usize];
            if info.closure_offset == NO_CLOSURE {
                continue;
            }
            let wpr = info.words_per_row() as usize;
            let row_at = |local: u32| info.closure_offset as usize + local as usize * wpr;
            let (head, tail) = closure.split_at_mut(row_at(s.local) + wpr);
            let row = &mut head[row_at(s.local)..];
            row[s.local as usize / 64] |= 1u64 << (s.local % 64);
            // A successor has a larger local index, so its bits below our own word are 0.
            let first_word = s.local as usize / 64;
            for &d in &cond_tgt[cond_off[c] as usize..cond_off[c + 1] as usize] {
                let dl = scc_info[d as usize].local;
                let start = row_at(dl) - (row_at(s.local) + wpr);
                let other = &tail[start..start + wpr];
                for (a, b) in row[first_word..].iter_mut().zip(&other[first_word..]) {
                    *a |= *b;
                }
            }
        }

        let started = std::time::Instant::now();
        let built = if opts.label_budget_bytes == 0 {
            Err(LabelsSkipped::Disabled)
        } else {
            progress.start("distance labels", n as u64);
            let built = labels::build(
                Adjacency {
                    off: &fwd_off,
                    tgt: &fwd_tgt,
                },
                Adjacency {
                    off: &rev_off,
                    tgt: &rev_tgt,
                },
                opts.label_budget_bytes,
                &|k| progress.advance(k),
            );
            progress.finish();
            built
        };
        let label_millis = started.elapsed().as_millis() as u64;
        let (labels, labels_skipped) = match built {
            Ok(l) => (l, None),
            Err(why) => (Labels::default(), Some(why)),
        };

        Index {
            fwd_off,
            fwd_tgt,
            rev_off,
            rev_tgt,
            scc,
            wcc,
            scc_info,
            wcc_info,
            closure,
            labels,
            labels_skipped,
            label_millis,
        }
    }
}

/// Forward and reverse CSR of a sorted edge list. Reverse lists come out sorted because
/// edges are visited in increasing source order.
fn build_csr(n: usize, edges: &[(u32, u32)]) -> (Vec<u64>, Vec<u32>, Vec<u64>, Vec<u32>) {
    let mut fwd_off = vec![0u64; n + 1];
    let mut rev_off = vec![0u64; n + 1];
    for &(u, v) in edges {
        fwd_off[u as usize + 1] += 1;
        rev_off[v as usize + 1] += 1;
    }
    for i in 0..n {
        fwd_off[i + 1] += fwd_off[i];
        rev_off[i + 1] += rev_off[i];
    }
    let fwd_tgt: Vec<u32> = edges.iter().map(|&(_, v)| v).collect();
    let mut rev_tgt = vec![0u32; edges.len()];
    let mut cursor: Vec<u64> = rev_off[..n].to_vec();
    for &(u, v) in edges {
        let c = &mut cursor[v as usize];
        rev_tgt[*c as usize] = u;
        *c += 1;
    }
    (fwd_off, fwd_tgt, rev_off, rev_tgt)
}

/// Tarjan's SCC algorithm with an explicit stack (graphs may have millions of vertices,
/// far beyond what recursion can take). Returns the SCC of each vertex in completion
/// order: an SCC is completed only after every SCC it reaches.
fn tarjan_scc(off: &[u64], tgt: &[u32]) -> Vec<u32> {
    const NONE: u32 = u32::MAX;
    let n = off.len() - 1;
    let mut index = vec![NONE; n];
    let mut low = vec![0u32; n];
    let mut comp = vec![NONE; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut call: Vec<(u32, u64)> = Vec::new();
    let mut next_index = 0u32;
    let mut next_comp = 0u32;
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        index[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root as u32);
        call.push((root as u32, off[root]));
        while let Some(top) = call.last_mut() {
            let v = top.0 as usize;
            if top.1 < off[v + 1] {
                let w = tgt[top.1 as usize] as usize;
                top.1 += 1;
                if index[w] == NONE {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w as u32);
                    call.push((w as u32, off[w]));
                } else if comp[w] == NONE {
                    // Visited and not yet assigned means: still on the Tarjan stack.
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some(&(p, _)) = call.last() {
                    low[p as usize] = low[p as usize].min(low[v]);
                }
                if low[v] == index[v] {
                    while let Some(x) = stack.pop() {
                        comp[x as usize] = next_comp;
                        if x as usize == v {
                            break;
                        }
                    }
                    next_comp += 1;
                }
            }
        }
    }
    comp
}

/// Weakly connected components, numbered in order of their smallest vertex.
fn weak_components(fwd_off: &[u64], fwd_tgt: &[u32], rev_off: &[u64], rev_tgt: &[u32]) -> Vec<u32> {
    const NONE: u32 = u32::MAX;
    let n = fwd_off.len() - 1;
    let mut wcc = vec![NONE; n];
    let mut queue: Vec<u32> = Vec::new();
    let mut next = 0u32;
    for root in 0..n {
        if wcc[root] != NONE {
            continue;
        }
        wcc[root] = next;
        queue.clear();
        queue.push(root as u32);
        let mut head = 0;
        while head < queue.len() {
            let u = queue[head] as usize;
            head += 1;
            let succ = &fwd_tgt[fwd_off[u] as usize..fwd_off[u + 1] as usize];
            let pred = &rev_tgt[rev_off[u] as usize..rev_off[u + 1] as usize];
            for &v in succ.iter().chain(pred) {
                if wcc[v as usize] == NONE {
                    wcc[v as usize] = next;
                    queue.push(v);
                }
            }
        }
        next += 1;
    }
    wcc
}

/// The condensation's CSR: for each SCC, the distinct other SCCs its edges enter, sorted.
fn condensation(k: usize, scc: &[u32], off: &[u64], tgt: &[u32]) -> (Vec<u64>, Vec<u32>) {
    let n = scc.len();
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
    let mut cond_off = vec![0u64; k + 1];
    let mut cond_tgt: Vec<u32> = Vec::new();
    let mut seen = vec![u32::MAX; k];
    for c in 0..k {
        let first = cond_tgt.len();
        for &u in &members[start[c]..start[c + 1]] {
            let u = u as usize;
            for &v in &tgt[off[u] as usize..off[u + 1] as usize] {
                let d = scc[v as usize];
                if d as usize != c && seen[d as usize] != c as u32 {
                    seen[d as usize] = c as u32;
                    cond_tgt.push(d);
                }
            }
        }
        cond_tgt[first..].sort_unstable();
        cond_off[c + 1] = cond_tgt.len() as u64;
    }
    (cond_off, cond_tgt)
}

/// Interval labels of a DAG (GRAIL-style, one traversal): `post` is a DFS post-order
/// number and `low` the smallest post-order number below a vertex. If `a` reaches `b`
/// then `[low(b), post(b)] ⊆ [low(a), post(a)]`, so a failed containment refutes
/// reachability in O(1).
fn interval_labels(k: usize, off: &[u64], tgt: &[u32]) -> (Vec<u32>, Vec<u32>) {
    const NONE: u32 = u32::MAX;
    let mut post = vec![NONE; k];
    let mut low = vec![NONE; k];
    let mut visited = vec![false; k];
    let mut stack: Vec<(u32, u64)> = Vec::new();
    let mut counter = 0u32;
    for root in 0..k {
        if visited[root] {
            continue;
        }
        visited[root] = true;
        stack.push((root as u32, off[root]));
        while let Some(top) = stack.last_mut() {
            let c = top.0 as usize;
            if top.1 < off[c + 1] {
                let d = tgt[top.1 as usize] as usize;
                top.1 += 1;
                if !visited[d] {
                    visited[d] = true;
                    stack.push((d as u32, off[d]));
                }
            } else {
                stack.pop();
                // In a DAG every successor is finished by now, so its low is final.
                let mut l = counter;
                for &d in &tgt[off[c] as usize..off[c + 1] as usize] {
                    l = l.min(low[d as usize]);
                }
                post[c] = counter;
                low[c] = l;
                counter += 1;
            }
        }
    }
    (low, post)
}

// ---------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------

/// Choices of the reader. The default checks everything; each field turns off one
/// O(file size) pass for callers that already trust the file (e.g. one they just wrote).
///
/// Whatever the options, the identity and header checks (magic, byte order, version,
/// header checksum, section table, sizes, padding), the metadata decode and hash check,
/// and the structural bounds checks always run: they guarantee that no accessor or
/// search indexes out of bounds, panics or loops, whatever the file holds. They are one
/// sequential pass over both CSRs and O(n) over the component tables, and never copy or
/// decode the big sections.
///
/// Measured on a default-sized graph (10^4 configurations, 10^6 edges, 10 MB) on the
/// project's loaded 2-core VM: about 0.5 ms with both options off, 1 ms with checksums
/// only, 5 ms with everything (the default).
#[derive(Clone, Debug)]
pub struct OpenOptions {
    /// Verify the xxh3 checksum of every section (default `true`).
    ///
    /// Checksums are what detect damage to data that has no structure to check: the
    /// configurations' numbers, the metadata's strings and the closure bitsets. One pass
    /// over the file at memory speed (under a millisecond per 10 MB).
    pub verify_checksums: bool,
    /// Verify that the derived sections agree with the edges (default `true`): the
    /// reverse lists are exactly the transpose of the forward lists, and every edge
    /// stays inside one weakly connected component, never decreases the SCC id and
    /// respects the interval labels.
    ///
    /// This is what keeps plans from a file that passes its checksums but was not
    /// written by [`write_graph`] (another writer, a bug) real paths with sound
    /// unreachability answers. A file whose checksums pass is consistent by
    /// construction, so with `verify_checksums` on this is a second line of defence;
    /// with both off, damage to these sections could yield wrong (but never unsafe)
    /// answers. One pass over the forward lists with a few random reads per edge
    /// (about 4 ms for 10^6 edges).
    pub verify_consistency: bool,
}

impl Default for OpenOptions {
    fn default() -> Self {
        OpenOptions {
            verify_checksums: true,
            verify_consistency: true,
        }
    }
}

enum Backing {
    Map(memmap2::Mmap),
    /// For [`Graph::from_bytes`]: u64 words so that typed views are aligned.
    Heap {
        words: Vec<u64>,
        len: usize,
    },
}

impl Backing {
    fn bytes(&self) -> &[u8] {
        match self {
            Backing::Map(m) => m,
            Backing::Heap { words, len } => &bytemuck::cast_slice(words)[..*len],
        }
    }
}

/// A validated, memory-mapped graph file.
///
/// All slices it hands out are views into the map: opening costs validation only, not
/// loading. The file must not be modified while a `Graph` maps it; [`write_graph`]
/// replaces files by rename, which is safe.
pub struct Graph {
    path: PathBuf,
    backing: Backing,
    meta: GraphMeta,
    graph_hash: u64,
    n: usize,
    m: usize,
    num_sccs: usize,
    num_wccs: usize,
    largest_scc: usize,
    sections: [Range<usize>; SECTION_COUNT],
}

impl std::fmt::Debug for Graph {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Graph")
            .field("path", &self.path)
            .field("n", &self.n)
            .field("m", &self.m)
            .field("num_sccs", &self.num_sccs)
            .field("num_wccs", &self.num_wccs)
            .field("graph_hash", &format_args!("{:#018x}", self.graph_hash))
            .finish()
    }
}

impl Graph {
    /// Maps and fully validates the graph file at `path` (all of [`OpenOptions`] on).
    pub fn open(path: &Path) -> Result<Graph, GraphFileError> {
        Graph::open_with(path, &OpenOptions::default())
    }

    /// Maps and validates the graph file at `path` (see [`OpenOptions`] for what is
    /// checked). Nothing is handed out before every check has passed.
    pub fn open_with(path: &Path, opts: &OpenOptions) -> Result<Graph, GraphFileError> {
        let io = |action: &'static str| {
            move |source| GraphFileError::Io {
                path: path.to_path_buf(),
                action,
                source,
            }
        };
        let file = File::open(path).map_err(io("cannot open"))?;
        let md = file.metadata().map_err(io("cannot stat"))?;
        if !md.is_file() {
            return Err(io("cannot open")(io::Error::new(
                io::ErrorKind::InvalidInput,
                "not a regular file",
            )));
        }
        // SAFETY: the map is read-only (we never write through it). What memmap2 cannot
        // guarantee is that no one else modifies or truncates the file while it is
        // mapped, which would change memory behind our shared references. Graph files are
        // only ever replaced by rename (see `write_graph`), which leaves this inode
        // untouched; modifying a graph file in place is outside the format's contract
        // (docs/graph-format.md, "Writing, and why it is atomic").
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io("cannot map"))?;
        // Queries read the labels and edges at random: with 4 KiB pages nearly every read
        // also misses the TLB. Asked before the first read, the kernel brings pages not
        // yet cached into 2 MiB folios and maps them whole (where the file system
        // supports it; elsewhere, and for pages already cached small, this does nothing).
        // About a fifth off a labelled plan's time on the default graph.
        #[cfg(target_os = "linux")]
        let _ = map.advise(memmap2::Advice::HugePage);
        Graph::from_backing(path.to_path_buf(), Backing::Map(map), opts)
    }

    /// Validates a graph file held in memory (copied into an aligned buffer). The same
    /// checks as [`Graph::open_with`]; errors name `label` as the file.
    pub fn from_bytes(
        bytes: &[u8],
        label: &Path,
        opts: &OpenOptions,
    ) -> Result<Graph, GraphFileError> {
        let mut words = vec![0u64; bytes.len().div_ceil(8)];
        bytemuck::cast_slice_mut::<u64, u8>(&mut words)[..bytes.len()].copy_from_slice(bytes);
        Graph::from_backing(
            label.to_path_buf(),
            Backing::Heap {
                words,
                len: bytes.len(),
            },
            opts,
        )
    }

    fn from_backing(
        path: PathBuf,
        backing: Backing,
        opts: &OpenOptions,
    ) -> Result<Graph, GraphFileError> {
        let v = validate(backing.bytes(), &path, opts)?;
        Ok(Graph {
            path,
            backing,
            meta: v.meta,
            graph_hash: v.header.graph_hash,
            n: v.header.n as usize,
            m: v.header.m as usize,
            num_sccs: v.header.num_sccs as usize,
            num_wccs: v.header.num_wccs as usize,
            largest_scc: v.largest_scc,
            sections: v.sections,
        })
    }

    /// A typed view of a section. Alignment and length were checked at open, so the
    /// cast cannot fail.
    fn view<T: Pod>(&self, kind: Kind) -> &[T] {
        bytemuck::cast_slice(&self.backing.bytes()[self.sections[kind.index()].clone()])
    }

    /// The file this graph was opened from (or the label given to [`Graph::from_bytes`]).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The metadata, decoded once at open.
    pub fn meta(&self) -> &GraphMeta {
        &self.meta
    }

    /// The graph hash recorded in the header; equal to `source_hash(self.meta())`
    /// (checked at open).
    pub fn graph_hash(&self) -> u64 {
        self.graph_hash
    }

    /// Number of configurations (vertices).
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when the graph has no configurations.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Number of configurations; the same as [`Graph::len`].
    pub fn num_configs(&self) -> usize {
        self.n
    }

    /// Number of edges.
    pub fn num_edges(&self) -> usize {
        self.m
    }

    /// All configurations, indexed by id, viewed in place.
    pub fn configs(&self) -> &[ConfigRecord] {
        self.view(Kind::Configs)
    }

    /// Configuration `id`, or `None` if there is no such id.
    pub fn config(&self, id: u32) -> Option<&ConfigRecord> {
        self.configs().get(id as usize)
    }

    /// The configurations reachable from `id` in one step, increasing; empty for an id
    /// out of range.
    pub fn successors(&self, id: u32) -> &[u32] {
        csr_list(self.fwd_offsets(), self.fwd_targets(), id)
    }

    /// The configurations from which `id` is reachable in one step, increasing; empty
    /// for an id out of range.
    pub fn predecessors(&self, id: u32) -> &[u32] {
        csr_list(self.rev_offsets(), self.rev_targets(), id)
    }

    /// Every edge `(from, to)`, in increasing order (the order they were written in).
    pub fn edges(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..self.n as u32).flat_map(move |u| self.successors(u).iter().map(move |&v| (u, v)))
    }

    /// The strongly connected component of `id`. SCC ids are a topological order of
    /// the condensation: along every edge the SCC id never decreases.
    pub fn scc(&self, id: u32) -> Option<u32> {
        self.scc_ids().get(id as usize).copied()
    }

    /// The weakly connected component of `id`, numbered in order of smallest member.
    pub fn wcc(&self, id: u32) -> Option<u32> {
        self.wcc_ids().get(id as usize).copied()
    }

    /// Number of strongly connected components.
    pub fn num_sccs(&self) -> usize {
        self.num_sccs
    }

    /// Number of configurations in the largest strongly connected component.
    pub fn largest_scc_len(&self) -> usize {
        self.largest_scc
    }

    /// Number of weakly connected components.
    pub fn num_wccs(&self) -> usize {
        self.num_wccs
    }

    pub(crate) fn fwd_offsets(&self) -> &[u64] {
        self.view(Kind::FwdOffsets)
    }
    pub(crate) fn fwd_targets(&self) -> &[u32] {
        self.view(Kind::FwdTargets)
    }
    pub(crate) fn rev_offsets(&self) -> &[u64] {
        self.view(Kind::RevOffsets)
    }
    pub(crate) fn rev_targets(&self) -> &[u32] {
        self.view(Kind::RevTargets)
    }
    pub(crate) fn scc_ids(&self) -> &[u32] {
        self.view(Kind::SccIds)
    }
    pub(crate) fn wcc_ids(&self) -> &[u32] {
        self.view(Kind::WccIds)
    }
    pub(crate) fn scc_info(&self) -> &[SccInfo] {
        self.view(Kind::SccInfo)
    }
    pub(crate) fn wcc_info(&self) -> &[WccInfo] {
        self.view(Kind::WccInfo)
    }
    pub(crate) fn closure(&self) -> &[u64] {
        self.view(Kind::Closure)
    }

    /// The distance labels, if the file has them.
    pub(crate) fn labels(&self) -> Option<LabelView<'_>> {
        LabelView::new(
            self.n,
            self.view(Kind::LabelOffsets),
            self.view(Kind::LabelEntries),
            self.view(Kind::LabelParents),
        )
    }

    /// Whether the file has distance labels, which answer plans without a search.
    pub fn has_labels(&self) -> bool {
        !self.sections[Kind::LabelOffsets.index()].is_empty()
    }

    /// Number of distance-label entries (both directions; 0 without labels).
    pub fn num_label_entries(&self) -> usize {
        self.labels().map_or(0, |l| l.num_entries())
    }

    /// Whether SCC `a` can reach SCC `b`, by the index alone: `Some(answer)` when the
    /// index decides (closure bitsets, or a refutation by topological order or interval
    /// labels), `None` when only a search can tell (a component without bitsets).
    pub(crate) fn scc_reaches(&self, a: u32, b: u32) -> Option<bool> {
        if a == b {
            return Some(true);
        }
        if a > b {
            return Some(false);
        }
        let info = self.scc_info();
        let (sa, sb) = (info[a as usize], info[b as usize]);
        if sa.wcc != sb.wcc {
            return Some(false);
        }
        let w = self.wcc_info()[sa.wcc as usize];
        if w.closure_offset != NO_CLOSURE {
            let word = w.closure_offset
                + u64::from(sa.local) * w.words_per_row()
                + u64::from(sb.local / 64);
            return Some(self.closure()[word as usize] >> (sb.local % 64) & 1 == 1);
        }
        if !(sa.low <= sb.low && sb.post <= sa.post) {
            return Some(false);
        }
        None
    }

    /// Whether the component has closure bitsets (tests compare both paths).
    #[cfg(test)]
    pub(crate) fn has_closure(&self, wcc: u32) -> bool {
        self.wcc_info()[wcc as usize].closure_offset != NO_CLOSURE
    }
}

fn csr_list<'a>(off: &[u64], tgt: &'a [u32], id: u32) -> &'a [u32] {
    let i = id as usize;
    match (off.get(i), off.get(i + 1)) {
        (Some(&a), Some(&b)) => &tgt[a as usize..b as usize],
        _ => &[],
    }
}

struct Validated {
    header: RawHeader,
    sections: [Range<usize>; SECTION_COUNT],
    meta: GraphMeta,
    largest_scc: usize,
}

/// The whole validation, in the order documented in `docs/graph-format.md`: identity
/// (magic, byte order, version), header, section table, sizes, checksums, metadata, then
/// structure. Checksums come before structure so that damage is reported as what it is
/// (a checksum mismatch in section X) rather than as one of its symptoms.
fn validate(bytes: &[u8], path: &Path, opts: &OpenOptions) -> Result<Validated, GraphFileError> {
    let have = bytes.len() as u64;
    let p = || path.to_path_buf();
    let corrupt = |section: &'static str, reason: String| GraphFileError::Corrupt {
        path: p(),
        section,
        reason,
    };
    let truncated = |section: &'static str, need: u64| GraphFileError::Truncated {
        path: p(),
        section,
        need,
        have,
    };

    // Identity.
    if bytes.len() < MAGIC.len() {
        return Err(if MAGIC.starts_with(bytes) {
            truncated("header", HEADER_LEN as u64)
        } else {
            GraphFileError::NotAGraphFile { path: p() }
        });
    }
    if bytes[..MAGIC.len()] != MAGIC {
        return Err(GraphFileError::NotAGraphFile { path: p() });
    }
    if bytes.len() < HEADER_LEN {
        return Err(truncated("header", HEADER_LEN as u64));
    }
    let h: RawHeader = bytemuck::pod_read_unaligned(&bytes[..HEADER_LEN]);
    if h.byte_order != BYTE_ORDER_MARK {
        return Err(GraphFileError::ByteOrder {
            path: p(),
            found: h.byte_order,
        });
    }
    if h.version != FORMAT_VERSION {
        return Err(GraphFileError::UnsupportedVersion {
            path: p(),
            found: h.version,
            expected: FORMAT_VERSION,
        });
    }

    // Header and table.
    if h.header_len as usize != HEADER_LEN {
        return Err(corrupt(
            "header",
            format!(
                "header length {} (version {FORMAT_VERSION} headers are {HEADER_LEN} bytes)",
                h.header_len
            ),
        ));
    }
    if h.section_count as usize != SECTION_COUNT {
        return Err(corrupt(
            "header",
            format!(
                "{} sections (version {FORMAT_VERSION} files have {SECTION_COUNT})",
                h.section_count
            ),
        ));
    }
    if bytes.len() < TABLE_END {
        return Err(truncated("section table", TABLE_END as u64));
    }
    let computed = header_checksum(bytes);
    if computed != h.header_checksum {
        return Err(corrupt(
            "header",
            format!(
                "header checksum {:#018x}, computed {computed:#018x}",
                h.header_checksum
            ),
        ));
    }
    if h.record_size as usize != size_of::<ConfigRecord>() {
        return Err(corrupt(
            "header",
            format!(
                "configuration records of {} bytes, this build's are {}",
                h.record_size,
                size_of::<ConfigRecord>()
            ),
        ));
    }
    if h.flags != 0 || h.reserved != [0; 6] {
        return Err(corrupt(
            "header",
            "reserved fields are not zero".to_string(),
        ));
    }
    if h.n >= u64::from(u32::MAX) {
        return Err(corrupt(
            "header",
            format!("{} configurations do not fit u32 ids", h.n),
        ));
    }
    if h.num_sccs > h.n || h.num_wccs > h.num_sccs || (h.n > 0 && h.num_wccs == 0) {
        return Err(corrupt(
            "header",
            format!(
                "inconsistent counts: {} configurations, {} SCCs, {} WCCs",
                h.n, h.num_sccs, h.num_wccs
            ),
        ));
    }

    let mut slots: [Option<RawEntry>; SECTION_COUNT] = [None; SECTION_COUNT];
    let mut order: Vec<Kind> = Vec::with_capacity(SECTION_COUNT);
    for i in 0..SECTION_COUNT {
        let at = HEADER_LEN + i * ENTRY_LEN;
        let e: RawEntry = bytemuck::pod_read_unaligned(&bytes[at..at + ENTRY_LEN]);
        let kind = Kind::from_code(e.kind).ok_or_else(|| {
            corrupt(
                "section table",
                format!("entry {i} has unknown kind {}", e.kind),
            )
        })?;
        if slots[kind.index()].is_some() {
            return Err(corrupt(
                "section table",
                format!("entry {i} repeats the {} section", kind.name()),
            ));
        }
        if e.flags != 0 {
            return Err(corrupt(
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
            .ok_or_else(|| corrupt("section table", format!("no {} section", kind.name())))?;
    }

    // Placement: aligned, after the table, inside the file.
    for &kind in &order {
        let e = entries[kind.index()];
        if e.offset % SECTION_ALIGN as u64 != 0 {
            return Err(corrupt(
                kind.name(),
                format!("offset {} is not a multiple of {SECTION_ALIGN}", e.offset),
            ));
        }
        if e.offset < TABLE_END as u64 {
            return Err(corrupt(
                kind.name(),
                format!("offset {} lies inside the header", e.offset),
            ));
        }
        if e.offset.checked_add(e.length).is_none() {
            return Err(corrupt(
                kind.name(),
                format!("offset {} + length {} overflows", e.offset, e.length),
            ));
        }
    }
    for &kind in &order {
        let e = entries[kind.index()];
        if e.offset + e.length > have {
            return Err(truncated(kind.name(), e.offset + e.length));
        }
    }
    // Sizes against the header's counts.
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
            k.checked_mul(24),
            "one 24-byte record per SCC",
        ),
        (
            Kind::WccInfo,
            w.checked_mul(24),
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
                    return Err(corrupt(
                        kind.name(),
                        format!("length {len} bytes, expected 0 (no labels) or {want} (2n + 1 u64 offsets; n = {n})"),
                    ));
                }
            }
            None if kind == Kind::LabelEntries => {
                if len % 4 != 0 {
                    return Err(corrupt(kind.name(), format!("length {len} is not a whole number of u32 entries")));
                }
            }
            None if kind == Kind::LabelParents => {
                let want = label_entries_len.checked_mul(2);
                if want != Some(len) {
                    return Err(corrupt(
                        kind.name(),
                        format!("length {len} bytes, expected {} (one u64 parent link per label entry)", 2 * label_entries_len),
                    ));
                }
            }
            None if kind == Kind::Closure => {
                if len % 8 != 0 {
                    return Err(corrupt(kind.name(), format!("length {len} is not a whole number of u64 words")));
                }
            }
            _ => {
                return Err(corrupt(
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
        return Err(corrupt(
            "meta",
            format!("length {meta_len} bytes, expected 1 to {META_LIMIT}"),
        ));
    }

    // No overlaps, zero padding, nothing after the last section.
    let mut by_offset = order.clone();
    by_offset.sort_by_key(|k| entries[k.index()].offset);
    let mut end = TABLE_END;
    let mut prev: Option<Kind> = None;
    for &kind in &by_offset {
        let e = entries[kind.index()];
        let start = e.offset as usize;
        if start < end {
            let what = prev.map_or("section table", Kind::name);
            return Err(corrupt(kind.name(), format!("overlaps the {what}")));
        }
        if bytes[end..start].iter().any(|&b| b != 0) {
            return Err(corrupt(
                "padding",
                format!("non-zero bytes between offsets {end} and {start}"),
            ));
        }
        end = start + e.length as usize;
        prev = Some(kind);
    }
    if end != bytes.len() {
        return Err(corrupt(
            "file",
            format!("{} bytes after the last section", bytes.len() - end),
        ));
    }
    let sections: [Range<usize>; SECTION_COUNT] = std::array::from_fn(|i| {
        let e = entries[i];
        e.offset as usize..(e.offset + e.length) as usize
    });

    // Checksums.
    if opts.verify_checksums {
        for &kind in &order {
            let e = entries[kind.index()];
            let got = xxh3_64(&bytes[sections[kind.index()].clone()]);
            if got != e.checksum {
                return Err(corrupt(
                    kind.name(),
                    format!(
                        "checksum mismatch (table {:#018x}, contents {got:#018x})",
                        e.checksum
                    ),
                ));
            }
        }
    }

    // Metadata.
    let meta_bytes = &bytes[sections[Kind::Meta.index()].clone()];
    let (meta, used): (GraphMeta, usize) =
        bincode::serde::decode_from_slice(meta_bytes, meta_config()).map_err(|e| {
            GraphFileError::Meta {
                path: p(),
                reason: e.to_string(),
            }
        })?;
    if used != meta_bytes.len() {
        return Err(GraphFileError::Meta {
            path: p(),
            reason: format!(
                "{} bytes left over after the metadata",
                meta_bytes.len() - used
            ),
        });
    }
    let computed = source_hash(&meta);
    if computed != h.graph_hash {
        return Err(GraphFileError::GraphHashMismatch {
            path: p(),
            stored: h.graph_hash,
            computed,
        });
    }

    // Typed views.
    fn cast<'a, T: Pod>(
        bytes: &'a [u8],
        sections: &[Range<usize>; SECTION_COUNT],
        kind: Kind,
        corrupt: &dyn Fn(&'static str, String) -> GraphFileError,
    ) -> Result<&'a [T], GraphFileError> {
        bytemuck::try_cast_slice(&bytes[sections[kind.index()].clone()])
            .map_err(|e| corrupt(kind.name(), format!("cannot be viewed in place: {e}")))
    }
    let configs: &[ConfigRecord] = cast(bytes, &sections, Kind::Configs, &corrupt)?;
    let fwd_off: &[u64] = cast(bytes, &sections, Kind::FwdOffsets, &corrupt)?;
    let fwd_tgt: &[u32] = cast(bytes, &sections, Kind::FwdTargets, &corrupt)?;
    let rev_off: &[u64] = cast(bytes, &sections, Kind::RevOffsets, &corrupt)?;
    let rev_tgt: &[u32] = cast(bytes, &sections, Kind::RevTargets, &corrupt)?;
    let scc: &[u32] = cast(bytes, &sections, Kind::SccIds, &corrupt)?;
    let wcc: &[u32] = cast(bytes, &sections, Kind::WccIds, &corrupt)?;
    let scc_info: &[SccInfo] = cast(bytes, &sections, Kind::SccInfo, &corrupt)?;
    let wcc_info: &[WccInfo] = cast(bytes, &sections, Kind::WccInfo, &corrupt)?;
    let closure: &[u64] = cast(bytes, &sections, Kind::Closure, &corrupt)?;
    let label_offsets: &[u64] = cast(bytes, &sections, Kind::LabelOffsets, &corrupt)?;
    let label_entries: &[u32] = cast(bytes, &sections, Kind::LabelEntries, &corrupt)?;
    let label_parents: &[u64] = cast(bytes, &sections, Kind::LabelParents, &corrupt)?;

    let views = Views {
        configs,
        fwd_off,
        fwd_tgt,
        rev_off,
        rev_tgt,
        scc,
        wcc,
        scc_info,
        wcc_info,
        closure,
        label_offsets,
        label_entries,
        label_parents,
    };
    let largest_scc = check_structure(&views, &corrupt)?;
    if opts.verify_consistency {
        check_consistency(&views, &corrupt)?;
    }
    Ok(Validated {
        header: h,
        sections,
        meta,
        largest_scc,
    })
}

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
    label_parents: &'a [u64],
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

/// The checks that always run: offsets and a maximum over both CSRs (sequential,
/// vectorised) and O(n + SCCs + WCCs) for the component tables. Returns the largest SCC's size.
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

/// The derived sections agree with the edges, in one O(m) pass over the forward lists:
/// forward lists strictly increase without self-loops, the reverse lists are exactly
/// their transpose (so a backward search walks only real edges, and they are sorted
/// too), and every edge stays inside one WCC, never decreases the SCC id and respects
/// the interval labels (so every refutation the index makes is sound). Needs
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
    if let Some(view) = LabelView::new(n, v.label_offsets, v.label_entries, v.label_parents) {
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

/// Builders shared by the tests of this module and of `search`.
#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    use rand::{Rng, SeedableRng};

    pub(crate) fn gripper() -> Gripper {
        Gripper {
            grid: [5, 5],
            pitch: 10.0,
            pin_radius: 1.0,
            height_step: 1.0,
            max_extension: 40,
            jaw_min: 0.0,
            jaw_max: 100.0,
            jaw_speed: 20.0,
            pin_speed: 10.0,
            approach_speed: 2.0,
        }
    }

    pub(crate) fn meta() -> GraphMeta {
        GraphMeta {
            object: ObjectMeta {
                vertices: vec![
                    [0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0],
                    [0.0, 1.0, 0.0],
                    [0.0, 0.0, 1.0],
                ],
                faces: vec![vec![0, 2, 1], vec![0, 1, 3], vec![0, 3, 2], vec![1, 2, 3]],
            },
            gripper: gripper(),
            object_source: "bundled".to_string(),
            gripper_source: "test".to_string(),
            method: "brute".to_string(),
            layers: 3,
        }
    }

    /// A configuration with distinctive values in every field.
    pub(crate) fn config(rng: &mut impl Rng, base_face: u32) -> ConfigRecord {
        let mut c = ConfigRecord::zeroed();
        c.base_face = base_face;
        c.faces = [
            rng.gen_range(0..8),
            rng.gen_range(0..8),
            rng.gen_range(0..8),
        ];
        for p in &mut c.pins {
            *p = [
                rng.gen_range(0..5),
                rng.gen_range(0..5),
                rng.gen_range(1..40),
            ];
        }
        c.layer = rng.gen_range(0..10);
        c.jaw = rng.gen_range(1.0..50.0);
        c.jaw_critical = c.jaw + rng.gen_range(0.0..10.0);
        c.x = rng.gen_range(-30.0..30.0);
        c.y = rng.gen_range(-30.0..30.0);
        c.theta = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
        for r in &mut c.rotation {
            *r = [rng.gen(), rng.gen(), rng.gen()];
        }
        c.translation = [rng.gen(), rng.gen(), rng.gen()];
        c
    }

    /// Configurations on `faces` base faces and edges that never change base face,
    /// sorted and deduplicated. `p_in` is the edge probability inside a cluster of ids,
    /// `p_out` between clusters of the same face, mostly forward in cluster order: this
    /// gives several SCCs per component, several components per face, and DAG structure.
    pub(crate) fn random_graph(
        seed: u64,
        n: usize,
        faces: u32,
        clusters: usize,
        p_in: f64,
        p_out: f64,
    ) -> (Vec<ConfigRecord>, Vec<(u32, u32)>) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let configs: Vec<ConfigRecord> = (0..n)
            .map(|_| {
                let face = rng.gen_range(0..faces);
                config(&mut rng, face)
            })
            .collect();
        let cluster: Vec<usize> = (0..n).map(|_| rng.gen_range(0..clusters.max(1))).collect();
        let mut edges = Vec::new();
        for u in 0..n {
            for v in 0..n {
                if u == v || configs[u].base_face != configs[v].base_face {
                    continue;
                }
                let p = if cluster[u] == cluster[v] {
                    p_in
                } else if cluster[u] < cluster[v] {
                    p_out
                } else {
                    p_out / 8.0
                };
                if rng.gen_bool(p) {
                    edges.push((u as u32, v as u32));
                }
            }
        }
        (configs, edges)
    }

    /// The file bytes `write_graph_with` would write, without touching the disk.
    pub(crate) fn graph_bytes(
        configs: &[ConfigRecord],
        edges: &[(u32, u32)],
        opts: &WriteOptions,
    ) -> Vec<u8> {
        let meta = meta();
        let data = GraphData {
            meta: &meta,
            configs,
            edges,
        };
        let enc = Encoded::new(Path::new("<test>"), &data, opts, &Quiet).expect("valid test input");
        let mut out = Vec::new();
        enc.write_to(&mut out, &mut |_| Ok(()))
            .expect("writing to a Vec");
        out
    }

    pub(crate) fn open_bytes(bytes: &[u8]) -> Result<Graph, GraphFileError> {
        Graph::from_bytes(bytes, Path::new("<test>"), &OpenOptions::default())
    }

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
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config as ProptestConfig, RngSeed, TestRunner};

    fn small() -> (Vec<ConfigRecord>, Vec<(u32, u32)>) {
        // Two faces, several SCCs and WCCs, every section non-empty.
        random_graph(7, 40, 2, 5, 0.3, 0.05)
    }

    fn entry(bytes: &[u8], kind: Kind) -> (usize, RawEntry) {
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

    fn section_range(bytes: &[u8], kind: Kind) -> Range<usize> {
        let (_, e) = entry(bytes, kind);
        e.offset as usize..(e.offset + e.length) as usize
    }

    /// Recomputes the header checksum so that a deliberate change gets past it.
    fn reseal(bytes: &mut [u8]) {
        let c = header_checksum(bytes);
        bytes[HEADER_CHECKSUM_AT].copy_from_slice(&c.to_ne_bytes());
    }

    /// Recomputes a section's checksum (and then the header's).
    fn reseal_section(bytes: &mut [u8], kind: Kind) {
        let (at, _) = entry(bytes, kind);
        let c = xxh3_64(&bytes[section_range(bytes, kind)]);
        bytes[at + 24..at + 32].copy_from_slice(&c.to_ne_bytes());
        reseal(bytes);
    }

    fn put_u32(bytes: &mut [u8], at: usize, v: u32) {
        bytes[at..at + 4].copy_from_slice(&v.to_ne_bytes());
    }

    fn put_u64(bytes: &mut [u8], at: usize, v: u64) {
        bytes[at..at + 8].copy_from_slice(&v.to_ne_bytes());
    }

    fn get_u64(bytes: &[u8], at: usize) -> u64 {
        u64::from_ne_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
    }

    #[track_caller]
    fn corrupt_section(r: Result<Graph, GraphFileError>) -> &'static str {
        match r {
            Err(GraphFileError::Corrupt { section, .. }) => section,
            other => panic!("expected Corrupt, got {:?}", other.map(|_| ())),
        }
    }

    #[track_caller]
    fn truncated_section(r: Result<Graph, GraphFileError>) -> &'static str {
        match r {
            Err(GraphFileError::Truncated { section, .. }) => section,
            other => panic!("expected Truncated, got {:?}", other.map(|_| ())),
        }
    }

    /// Everything a graph exposes agrees with its input, and its components with a
    /// reachability-closure reference.
    fn check_round_trip(g: &Graph, configs: &[ConfigRecord], edges: &[(u32, u32)]) {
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
        for (verify_checksums, verify_consistency) in [(false, false), (true, false), (false, true)]
        {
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
            let pairs =
                proptest::collection::vec((0..n.max(1) as u32, 0..n.max(1) as u32), 0..=3 * n);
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
                let configs: Vec<ConfigRecord> =
                    faces.iter().map(|&f| config(&mut rng, f)).collect();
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
    fn foreign_missing_and_non_regular_files_are_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let missing = dir.path().join("missing.graph");
        let err = Graph::open(&missing).expect_err("missing");
        assert!(
            matches!(err, GraphFileError::Io { .. }) && err.to_string().contains("missing.graph")
        );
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
                    expected: 4,
                    ..
                },
            ) => {
                let text = e.to_string();
                assert!(
                    text.contains("version 4")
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
                "link out of the parent's list",
                Kind::LabelParents,
                Box::new(move |b| put_u32(b, lp.start + 8 * second + 4, u32::MAX)),
                "label_entries",
                false,
            ),
            (
                "parent out of range",
                Kind::LabelParents,
                Box::new(move |b| put_u32(b, lp.start + 8 * second, n as u32)),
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
            let err = write_impl(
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
            msg.contains("/data/tetra.graph")
                && msg.contains("configs")
                && msg.contains("checksum"),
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
}
