//! Why a graph file could not be written or opened, and why a graph was left without an
//! index it could have had in memory.

use super::format::BYTE_ORDER_MARK;
use crate::budget::human_bytes;
use std::io;
use std::path::PathBuf;

/// Why a graph file could not be written or opened. Every message names the file.
#[derive(thiserror::Error, Debug)]
pub enum GraphFileError {
    /// An operating-system call failed.
    #[error("{}: {action}: {error}", path.display())]
    Io {
        /// The file (or directory) concerned.
        path: PathBuf,
        /// What was being done ("cannot open", "cannot rename into place", ...).
        action: &'static str,
        /// The underlying error.
        error: io::Error,
    },
    /// The file does not start with [`MAGIC`](super::MAGIC): it is some other kind of file.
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
        /// The version this build reads ([`FORMAT_VERSION`](super::FORMAT_VERSION)).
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
        /// [`source_hash`](super::source_hash) of the decoded metadata.
        computed: u64,
    },
    /// Reading the file into memory of this process's own ([`Graph::load`]) would take
    /// more memory than the machine has available; nothing was allocated.
    ///
    /// [`Graph::load`]: super::Graph::load
    #[error(
        "{}: cannot be read into memory: it needs about {}, and {} is available",
        path.display(),
        crate::budget::human_bytes(*need),
        crate::budget::human_bytes(*available)
    )]
    TooLargeToLoad {
        /// The file.
        path: PathBuf,
        /// Bytes the copy and the index built on it take.
        need: u64,
        /// Bytes available ([`crate::budget::available_memory`]).
        available: u64,
    },
    /// [`write_graph`] was given data that breaks the format's preconditions.
    ///
    /// [`write_graph`]: super::write_graph
    #[error("{}: cannot write graph: {reason}", path.display())]
    InvalidInput {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong with the input.
        reason: String,
    },
}

/// Why a graph was left without label jumps ([`super::Graph::add_label_jumps`]); it
/// answers as before, reading a plan off the labels one link at a time.
#[derive(thiserror::Error, Debug)]
pub enum JumpsSkipped {
    /// The file has no distance labels to jump along.
    #[error("the graph has no distance labels")]
    NoLabels,
    /// They would take more of the memory available than they may.
    #[error(
        "they would take {}, more than a quarter of the {} available",
        human_bytes(*need),
        human_bytes(*available)
    )]
    OverMemory {
        /// Bytes they would take (4 a label entry).
        need: u64,
        /// Bytes available when asked.
        available: u64,
    },
    /// The memory for them could not be had.
    #[error("cannot allocate {} for them: {error}", human_bytes(*need))]
    Alloc {
        /// Bytes asked for.
        need: u64,
        /// What the system said.
        error: io::Error,
    },
}

/// What a wrong byte-order mark means: a file from the other byte order, or damage.
fn byte_order_message(found: u32) -> String {
    if found == BYTE_ORDER_MARK.swap_bytes() {
        "written on a machine of the other byte order; graph files are read in place and \
         must be rebuilt on this machine"
            .to_string()
    } else {
        format!("byte-order mark {found:#010x} is damaged (expected {BYTE_ORDER_MARK:#010x})")
    }
}
