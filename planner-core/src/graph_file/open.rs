//! The reader: [`Graph`] maps a graph file read-only, has [`super::validate`] check it
//! completely, and then hands out typed views into the map (or into an aligned heap
//! copy, for [`Graph::from_bytes`]) without copying or decoding the big sections.
//!
//! Invariant: every view a `Graph` hands out was checked at open (alignment, length,
//! bounds), so no accessor and no search can read out of bounds or panic.

use super::format::{Kind, SccInfo, WccInfo, NO_CLOSURE, SECTION_COUNT};
use super::validate::validate;
use super::{GraphFileError, GraphMeta, JumpsSkipped};
use crate::labels::{self, LabelView, OwnerTable};
use bytemuck::Pod;
use schemas::ConfigRecord;
use std::fs::File;
use std::io;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Choices of the reader. The default checks everything; each field turns off one
/// O(file size) pass for callers that already trust the file (e.g. one they just wrote).
///
/// Whatever the options, the identity and header checks (magic, byte order, version,
/// header checksum, section table, sizes, padding), the metadata decode and hash check,
/// and the structural bounds checks always run: they guarantee that no accessor or
/// search indexes out of bounds, panics or loops, whatever the file holds. They are one
/// sequential pass over both CSRs and O(n) over the component tables, and never copy or
/// decode the big sections.
#[derive(Clone, Debug)]
pub struct OpenOptions {
    /// Verify the xxh3 checksum of every section (default `true`).
    ///
    /// Checksums are what detect damage to data that has no structure to check: the
    /// configurations' numbers, the metadata's strings and the closure bitsets. One pass
    /// over the file at memory speed.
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
    /// answers. One pass over the forward lists with a few random reads per edge.
    ///
    /// [`write_graph`]: super::write_graph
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

/// Where a graph's bytes live.
enum Backing {
    Map(memmap2::Mmap),
    /// For [`Graph::from_bytes`]: u64 words so that typed views are aligned.
    Heap {
        words: Vec<u64>,
        len: usize,
    },
}

impl Backing {
    /// The file's bytes, exactly as long as the file.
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
///
/// [`write_graph`]: super::write_graph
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
    /// Which label list each 64th label entry is in (empty without labels): the walk
    /// that reads a plan off the labels finds the vertex of an entry with it.
    label_owners: OwnerTable,
    /// [`Graph::add_label_jumps`]'s links followed twice, one `u32` a label entry.
    label_jumps: Option<memmap2::MmapMut>,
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
            .field("label_jumps_bytes", &self.label_jumps_bytes())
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
            move |error| GraphFileError::Io {
                path: path.to_path_buf(),
                action,
                error,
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
        // Worth about a fifth of a labelled plan's time (docs/performance.md, "Path
        // queries").
        #[cfg(target_os = "linux")]
        let _ = map.advise(memmap2::Advice::HugePage);
        Graph::from_backing(path.to_path_buf(), Backing::Map(map), opts)
    }

    /// Reads the graph file at `path` into memory of this process's own, then validates
    /// it (see [`OpenOptions`]): a `Graph` that no later change to the file can affect.
    ///
    /// A mapped file that someone truncates makes the next read of a lost page a SIGBUS,
    /// and one overwritten in place changes answers behind the validation; a long-lived
    /// server must survive both (`cp other.graph served.graph` is an easy mistake), so it
    /// pays one read of the file and its size in memory. The copy is anonymous memory
    /// advised for huge pages, as the map would be.
    ///
    /// A file larger than the memory available ([`crate::budget::available_memory`]) is
    /// refused before anything is allocated ([`GraphFileError::TooLargeToLoad`]): a copy
    /// that does not fit ends in the kernel killing the process, which for a server that
    /// reloads a grown file would take down the graph it is serving too.
    pub fn load(path: &Path, opts: &OpenOptions) -> Result<Graph, GraphFileError> {
        Graph::load_within(path, opts, crate::budget::available_memory())
    }

    /// [`Graph::load`] with `available` bytes of memory (`None`: unknown, not checked).
    pub fn load_within(
        path: &Path,
        opts: &OpenOptions,
        available: Option<u64>,
    ) -> Result<Graph, GraphFileError> {
        use std::io::Read;
        let io = |action: &'static str| {
            move |error| GraphFileError::Io {
                path: path.to_path_buf(),
                action,
                error,
            }
        };
        let mut file = File::open(path).map_err(io("cannot open"))?;
        let md = file.metadata().map_err(io("cannot stat"))?;
        if !md.is_file() {
            return Err(io("cannot open")(io::Error::new(
                io::ErrorKind::InvalidInput,
                "not a regular file",
            )));
        }
        let len = usize::try_from(md.len()).map_err(|_| {
            io("cannot read")(io::Error::new(
                io::ErrorKind::InvalidData,
                "larger than this machine's address space",
            ))
        })?;
        let need = load_bytes(md.len());
        if let Some(available) = available.filter(|&a| need > a) {
            return Err(GraphFileError::TooLargeToLoad {
                path: path.to_path_buf(),
                need,
                available,
            });
        }
        if len == 0 {
            // An empty anonymous map is refused by the kernel; the validation names it.
            return Graph::from_bytes(&[], path, opts);
        }
        let mut copy = huge_anon(len).map_err(io("cannot allocate memory for"))?;
        // Exactly the length seen at open: a file that grows meanwhile is cut, one that
        // shrinks leaves zeros; either fails the checks below.
        let mut filled = 0;
        while filled < len {
            match file.read(&mut copy[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io("cannot read")(e)),
            }
        }
        let copy = copy
            .make_read_only()
            .map_err(io("cannot protect the copy of"))?;
        Graph::from_backing(path.to_path_buf(), Backing::Map(copy), opts)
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
        let mut graph = Graph {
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
            label_owners: OwnerTable::default(),
            label_jumps: None,
        };
        let entries: &[u32] = graph.view(Kind::LabelEntries);
        graph.label_owners = OwnerTable::new(graph.view(Kind::LabelOffsets), entries.len());
        Ok(graph)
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

    /// Asks the processor for the records of `ids` up to the pose (`theta`; not the
    /// rotation and translation after it) and returns at once: a caller about to read
    /// the steps of a plan, scattered over the file, takes their cache misses together
    /// instead of one after another, and no line it will not read. Ids out of range are
    /// passed over.
    pub fn prefetch_configs(&self, ids: &[u32]) {
        // Two of a record's three cache lines.
        const STEP: usize = std::mem::offset_of!(ConfigRecord, rotation);
        let configs = self.configs();
        for &id in ids {
            if let Some(rec) = configs.get(id as usize) {
                crate::prefetch::prefetch_head(rec, STEP);
            }
        }
    }

    /// Asks the processor for the successor lists of `ids` (where each lies, then its
    /// first and last lines) and returns at once: a caller about to look up a step of a
    /// plan in each takes one wave of cache misses instead of two a lookup. Ids out of
    /// range are passed over.
    pub fn prefetch_successors(&self, ids: &[u32]) {
        use crate::prefetch::prefetch;
        let (off, tgt) = (self.fwd_offsets(), self.fwd_targets());
        for &id in ids {
            prefetch(off, id as usize);
        }
        for &id in ids {
            let i = id as usize;
            if let (Some(&a), Some(&b)) = (off.get(i), off.get(i + 1)) {
                prefetch(tgt, a as usize);
                prefetch(tgt, (b as usize).saturating_sub(1));
            }
        }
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
            &self.label_owners,
        )
        .map(|view| match &self.label_jumps {
            Some(jumps) => view.with_jumps(bytemuck::cast_slice(&jumps[..])),
            None => view,
        })
    }

    /// Adds label jumps: every label entry's link followed twice, so that reading a plan
    /// off the labels waits on half as many loads, one after another (docs/performance.md,
    /// "Path queries"). They take 4 bytes a label entry of this process's own memory
    /// (advised for huge pages) and are derived from the file's links, never stored.
    /// Refused, the graph left as it was, when it has no labels, when they would take more
    /// than a quarter of `available` bytes (`None`: unknown, not checked), or when the
    /// memory cannot be had. Returns the bytes they take; asked again, the same.
    pub fn add_label_jumps(&mut self, available: Option<u64>) -> Result<u64, JumpsSkipped> {
        if self.label_jumps.is_some() {
            return Ok(self.label_jumps_bytes());
        }
        let parents: &[u32] = self.view(Kind::LabelParents);
        if !self.has_labels() || parents.is_empty() {
            return Err(JumpsSkipped::NoLabels);
        }
        let need = (parents.len() * 4) as u64;
        if let Some(available) = available.filter(|&a| need > a / 4) {
            return Err(JumpsSkipped::OverMemory { need, available });
        }
        let mut map =
            huge_anon(parents.len() * 4).map_err(|error| JumpsSkipped::Alloc { need, error })?;
        labels::fill_jumps(parents, bytemuck::cast_slice_mut(&mut map[..]));
        self.label_jumps = Some(map);
        Ok(need)
    }

    /// Bytes the label jumps take ([`Graph::add_label_jumps`]); 0 without them.
    pub fn label_jumps_bytes(&self) -> u64 {
        self.label_jumps.as_ref().map_or(0, |m| m.len() as u64)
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

/// List `id` of a CSR, empty for an id out of range.
fn csr_list<'a>(off: &[u64], tgt: &'a [u32], id: u32) -> &'a [u32] {
    let i = id as usize;
    match (off.get(i), off.get(i + 1)) {
        (Some(&a), Some(&b)) => &tgt[a as usize..b as usize],
        _ => &[],
    }
}

/// `len` bytes (more than 0) of zeroed anonymous memory, advised for huge pages: what a
/// graph's random reads want (the TLB misses of small pages cost about a fifth of a
/// labelled plan's time: docs/performance.md, "Path queries").
fn huge_anon(len: usize) -> io::Result<memmap2::MmapMut> {
    let map = memmap2::MmapOptions::new().len(len).map_anon()?;
    #[cfg(target_os = "linux")]
    let _ = map.advise(memmap2::Advice::HugePage);
    Ok(map)
}

/// Memory a [`Graph::load`] of a `file_len`-byte file takes: the copy, and a sixty-fourth
/// more for what is built on it (the labels' owner table is a 128th of the labels; the
/// server's capture index is smaller still). Label jumps are asked for apart
/// ([`Graph::add_label_jumps`]).
pub(crate) fn load_bytes(file_len: u64) -> u64 {
    file_len.saturating_add(file_len / 64)
}
