//! A graph as the server holds it: a validated private copy of the file, the index its
//! questions need, and the identity of the file it came from.
//!
//! The server never maps the file it serves: a file truncated under a map turns the next
//! read of a lost page into SIGBUS, and one overwritten in place changes answers behind
//! the validation. It reads the file once into memory of its own
//! ([`planner_core::graph_file::Graph::load`]) and answers from that copy only; it notices
//! a change to the file by its [`FileStamp`] and reloads, which swaps in the new content
//! only once it validates.

use std::os::unix::fs::MetadataExt;
use std::path::Path;

use planner_core::budget::{available_memory, human_bytes};
use planner_core::capture::{CaptureError, CaptureIndex};
use planner_core::graph_file::{Graph, GraphFileError, JumpsSkipped, OpenOptions};

/// What identifies the content of a file without reading it: a rename, a copy over it, a
/// truncation or a write change at least one of these.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FileStamp {
    dev: u64,
    ino: u64,
    len: u64,
    mtime_ns: i128,
    ctime_ns: i128,
}

impl FileStamp {
    /// The stamp of the file at `path` now, if it can be read.
    pub fn of(path: &Path) -> Option<FileStamp> {
        let md = std::fs::metadata(path).ok()?;
        Some(FileStamp {
            dev: md.dev(),
            ino: md.ino(),
            len: md.len(),
            mtime_ns: i128::from(md.mtime()) * 1_000_000_000 + i128::from(md.mtime_nsec()),
            ctime_ns: i128::from(md.ctime()) * 1_000_000_000 + i128::from(md.ctime_nsec()),
        })
    }
}

/// Why a graph cannot be served.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file is missing, unreadable or invalid.
    #[error(transparent)]
    File(#[from] GraphFileError),
    /// Its records do not make a capture index (a record the index cannot read).
    #[error("{path}: cannot index its configurations")]
    Index {
        /// The file.
        path: String,
        /// The index's complaint.
        #[source]
        source: CaptureError,
    },
}

impl LoadError {
    /// The error and its causes on one line, as the command line prints them: the reload
    /// thread's message goes to the log and to Reload replies, where no one follows the
    /// causes (an index error's own message does not repeat its cause).
    pub fn chain(&self) -> String {
        let mut text = self.to_string();
        let mut cause = std::error::Error::source(self);
        while let Some(c) = cause {
            text.push_str(": ");
            text.push_str(&c.to_string());
            cause = c.source();
        }
        text
    }
}

/// A graph ready to answer from.
pub struct Served {
    /// The graph, a validated copy of the file in this process's memory.
    pub graph: Graph,
    /// Its capture index.
    pub captures: CaptureIndex,
    /// The file's stamp when it was read (`None` if it could not be taken).
    pub stamp: Option<FileStamp>,
    /// What became of the label jumps: the bytes they take, or why the graph has none;
    /// `None` when they were not asked for.
    pub jumps: Option<Result<u64, JumpsSkipped>>,
}

impl Served {
    /// Reads, validates and indexes the graph file at `path`, and adds label jumps if
    /// asked and they fit in the memory left ([`Graph::add_label_jumps`]).
    pub fn load(path: &Path, label_jumps: bool) -> Result<Served, LoadError> {
        // The stamp before the read: a change during the read then shows as a new stamp,
        // and the next look reloads.
        let stamp = FileStamp::of(path);
        let mut graph = Graph::load(path, &OpenOptions::default())?;
        let jumps = label_jumps.then(|| graph.add_label_jumps(available_memory()));
        let captures = CaptureIndex::new(&graph).map_err(|source| LoadError::Index {
            path: path.display().to_string(),
            source,
        })?;
        Ok(Served {
            graph,
            captures,
            stamp,
            jumps,
        })
    }

    /// Logs what became of the label jumps, when there is something to say: their size,
    /// or why a graph with labels has none.
    pub fn report_jumps(&self) {
        match &self.jumps {
            Some(Ok(bytes)) => tracing::info!(
                size = %human_bytes(*bytes),
                "label jumps added: plans are read off the labels two links at a time"
            ),
            Some(Err(JumpsSkipped::NoLabels)) | None => {}
            Some(Err(why)) => tracing::warn!(
                "no label jumps ({why}): plans are read off the labels one link at a time"
            ),
        }
    }
}
