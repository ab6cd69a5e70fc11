//! From [`GraphData`] to a file: checks the input, derives the index (CSR, components,
//! condensation, reachability index) with [`crate::graph`] and the distance labels with
//! [`crate::labels`], then hands the result to the byte writer ([`super::write`]).
//!
//! This is where the entry points [`write_graph`], [`write_graph_with`] and
//! [`write_graph_with_progress`] live; the writer itself only writes what it is given.

use super::format::{encode_meta, source_hash, SccInfo, WccInfo, NO_CLOSURE};
use super::write::{write_atomically, Contents};
use super::{GraphData, GraphFileError};
use crate::graph::{condensation, interval_labels, Closure, Components, Csr};
use crate::labels::{self, Adjacency, Labels, LabelsSkipped, BYTES_PER_ENTRY};
use crate::progress::{Progress, Quiet};
use bytemuck::Zeroable;
use schemas::ConfigRecord;
use std::io;
use std::path::Path;

/// Default size budget for the transitive-closure bitsets (see [`WriteOptions`]).
pub const DEFAULT_CLOSURE_BUDGET: u64 = 64 << 20;

/// Default [`WriteOptions::label_budget_bytes`]: 256 MiB of distance labels, with room
/// to spare above what the default graph needs. Labels grow much faster than the graph
/// (the first hubs of a big graph label most of it), and a build notices an overrun only
/// by building that much, so a budget far above what fits also means a long wait for
/// nothing.
pub const DEFAULT_LABEL_BUDGET: u64 = 256 << 20;

/// Choices of the writer.
#[derive(Clone, Debug)]
pub struct WriteOptions {
    /// Most bytes the transitive-closure bitsets may take. The closure of a weakly
    /// connected component with `k` SCCs takes `k * ceil(k / 64) * 8` bytes; components
    /// are given bitsets in id order while they fit, the others fall back to interval
    /// labels plus the (pruned) search itself. Default [`DEFAULT_CLOSURE_BUDGET`].
    pub closure_budget_bytes: u64,
    /// Most bytes the distance labels ([`crate::labels`]) may take, [`BYTES_PER_ENTRY`]
    /// per entry; `0` writes none. Labels that outgrow it are dropped whole (the file
    /// then has none, and plans are found by search), never cut. Default
    /// [`DEFAULT_LABEL_BUDGET`].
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

/// Computes the CSR adjacency, components, reachability index and distance labels of
/// `data` and writes them to `path` atomically.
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
/// The distance labels cost far more than the rest, in time and in bytes
/// (`docs/graph-format.md`); [`WriteOptions::label_budget_bytes`] bounds them and
/// [`write_graph_with_progress`] reports on them.
pub fn write_graph_with(
    path: &Path,
    data: &GraphData,
    opts: &WriteOptions,
) -> Result<WriteSummary, GraphFileError> {
    write_graph_with_progress(path, data, opts, &Quiet)
}

/// [`write_graph_with`], telling `progress` how the distance labels are coming on (one
/// stage, "distance labels", counted in label entries against their estimate).
pub fn write_graph_with_progress(
    path: &Path,
    data: &GraphData,
    opts: &WriteOptions,
    progress: &dyn Progress,
) -> Result<WriteSummary, GraphFileError> {
    build_and_write(path, data, opts, progress, &mut |_| Ok(()))
}

/// Derives the contents of `data` and writes them, with a hook called after each
/// section is handed to the writer (tests use it to fail half-way through).
pub(crate) fn build_and_write(
    path: &Path,
    data: &GraphData,
    opts: &WriteOptions,
    progress: &dyn Progress,
    after_section: &mut dyn FnMut(usize) -> io::Result<()>,
) -> Result<WriteSummary, GraphFileError> {
    let built = Built::new(path, data, opts, progress)?;
    let bytes = write_atomically(path, &built.contents, after_section)?;
    Ok(built.summary(bytes))
}

/// The contents of a graph file, derived and ready to write, and how the labels went.
pub(crate) struct Built<'a> {
    /// What the writer writes.
    pub(crate) contents: Contents<'a>,
    /// Why there are no distance labels, if there are none.
    labels_skipped: Option<LabelsSkipped>,
    /// Time spent on the labels.
    label_millis: u64,
}

impl<'a> Built<'a> {
    /// Checks `data` (naming `path` in the error) and derives everything the file holds.
    pub(crate) fn new(
        path: &Path,
        data: &GraphData<'a>,
        opts: &WriteOptions,
        progress: &dyn Progress,
    ) -> Result<Built<'a>, GraphFileError> {
        let invalid = |reason: String| GraphFileError::InvalidInput {
            path: path.to_path_buf(),
            reason,
        };
        check_input(data).map_err(invalid)?;
        // Before the long part, so that unstorable metadata costs nothing.
        let meta = encode_meta(data.meta).map_err(invalid)?;

        let n = data.configs.len();
        let fwd = Csr::forward(n, data.edges);
        let rev = Csr::reverse(n, data.edges);
        let comps = Components::of(&fwd, &rev);
        let cond = condensation(comps.sccs.len(), &comps.scc, &fwd);
        let (low, post) = interval_labels(&cond);
        let closure = Closure::build(&comps, &cond, opts.closure_budget_bytes);
        let (scc_info, wcc_info) = component_tables(&comps, &low, &post, &closure, data.configs);

        let started = std::time::Instant::now();
        let built = distance_labels(&fwd, &rev, opts.label_budget_bytes, progress);
        let label_millis = started.elapsed().as_millis() as u64;
        let (labels, labels_skipped) = match built {
            Ok(l) => (l, None),
            Err(why) => (Labels::default(), Some(why)),
        };

        Ok(Built {
            contents: Contents {
                meta,
                graph_hash: source_hash(data.meta),
                configs: data.configs,
                fwd,
                rev,
                scc_ids: comps.scc,
                wcc_ids: comps.wcc,
                scc_info,
                wcc_info,
                closure: closure.words,
                labels,
            },
            labels_skipped,
            label_millis,
        })
    }

    /// What was written, given the file's length.
    fn summary(&self, bytes: u64) -> WriteSummary {
        let c = &self.contents;
        let largest_scc = c
            .scc_info
            .iter()
            .map(|s| u64::from(s.len))
            .max()
            .unwrap_or(0);
        let with_closure = c
            .wcc_info
            .iter()
            .filter(|w| w.closure_offset != NO_CLOSURE)
            .count();
        WriteSummary {
            bytes,
            n: c.configs.len() as u64,
            m: c.fwd.tgt.len() as u64,
            num_sccs: c.scc_info.len() as u64,
            largest_scc,
            num_wccs: c.wcc_info.len() as u64,
            closure_bytes: (c.closure.len() * 8) as u64,
            wccs_without_closure: (c.wcc_info.len() - with_closure) as u64,
            label_entries: c.labels.entries.len() as u64,
            label_bytes: c.labels.offsets.len() as u64 * 8
                + c.labels.entries.len() as u64 * BYTES_PER_ENTRY,
            labels_skipped: self.labels_skipped.clone(),
            label_millis: self.label_millis,
        }
    }
}

/// The per-SCC and per-WCC records of the file: the components, their interval labels
/// (`low`, `post`), where their closure rows are and each WCC's base face.
fn component_tables(
    comps: &Components,
    low: &[u32],
    post: &[u32],
    closure: &Closure,
    configs: &[ConfigRecord],
) -> (Vec<SccInfo>, Vec<WccInfo>) {
    let scc_info = comps
        .sccs
        .iter()
        .enumerate()
        .map(|(c, s)| SccInfo {
            len: s.len,
            wcc: s.wcc,
            local: s.local,
            low: low[c],
            post: post[c],
            ..SccInfo::zeroed()
        })
        .collect();
    let wcc_info = comps
        .wccs
        .iter()
        .zip(&closure.rows_at)
        .map(|(w, rows_at)| WccInfo {
            closure_offset: rows_at.unwrap_or(NO_CLOSURE),
            len: w.len,
            num_sccs: w.num_sccs,
            // Edges keep the base face, so any member's is the component's.
            base_face: configs[w.first as usize].base_face,
            ..WccInfo::zeroed()
        })
        .collect();
    (scc_info, wcc_info)
}

/// The distance labels within `budget_bytes` (none for a budget of 0), reporting to
/// `progress` as the "distance labels" stage.
fn distance_labels(
    fwd: &Csr,
    rev: &Csr,
    budget_bytes: u64,
    progress: &dyn Progress,
) -> Result<Labels, LabelsSkipped> {
    if budget_bytes == 0 {
        return Err(LabelsSkipped::Disabled);
    }
    // Counted in entries, whose total the build estimates before its searches.
    progress.start("distance labels", 0);
    let built = labels::build(
        Adjacency {
            off: &fwd.off,
            tgt: &fwd.tgt,
        },
        Adjacency {
            off: &rev.off,
            tgt: &rev.tgt,
        },
        budget_bytes,
        progress,
    );
    progress.finish();
    // Said now, not only in the summary after the file is written: the rest of the build
    // goes on without them.
    if let Err(why @ (LabelsSkipped::OverEstimate { .. } | LabelsSkipped::OverBudget { .. })) =
        &built
    {
        progress.note(&format!(
            "{why}; the graph is written without them, and plans will be searched"
        ));
    }
    built
}

/// What is wrong with `data`, if anything, for [`write_graph_with`]'s preconditions; the
/// algorithms index by these ids, so they must not run on anything else.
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
