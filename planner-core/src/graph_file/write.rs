//! The byte writer: lays out what it is given (header, section table, checksummed
//! sections, zero padding) and writes it atomically (temporary file, fsync, rename,
//! fsync of the directory).
//!
//! It computes nothing about the graph: [`super::build`] derives the contents first.
//! Atomicity matters because a file that changes under a live map is undefined
//! behaviour for every reader: readers that have the old file mapped keep a valid map,
//! and a crash or error leaves either the old file or the new one, never a mixture.

use super::format::{
    align_up, header_checksum, Kind, RawEntry, RawHeader, SccInfo, WccInfo, BYTE_ORDER_MARK,
    FORMAT_VERSION, HEADER_CHECKSUM_AT, HEADER_LEN, MAGIC, SECTION_ALIGN, SECTION_COUNT, TABLE_END,
};
use super::GraphFileError;
use crate::graph::Csr;
use crate::labels::Labels;
use bytemuck::Zeroable;
use schemas::ConfigRecord;
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::mem::size_of;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use xxhash_rust::xxh3::xxh3_64;

/// Everything a graph file holds, section by section: what the writer is given. The
/// writer trusts it to be consistent (the reader checks it at open).
pub(crate) struct Contents<'a> {
    /// The metadata section (`format::encode_meta`).
    pub(crate) meta: Vec<u8>,
    /// The header's graph hash (`source_hash` of the metadata).
    pub(crate) graph_hash: u64,
    /// Configurations, indexed by id.
    pub(crate) configs: &'a [ConfigRecord],
    /// Successor lists.
    pub(crate) fwd: Csr,
    /// Predecessor lists, the transpose of `fwd`.
    pub(crate) rev: Csr,
    /// SCC of each configuration, in topological order.
    pub(crate) scc_ids: Vec<u32>,
    /// WCC of each configuration.
    pub(crate) wcc_ids: Vec<u32>,
    /// Per SCC.
    pub(crate) scc_info: Vec<SccInfo>,
    /// Per WCC.
    pub(crate) wcc_info: Vec<WccInfo>,
    /// Closure bitsets of the WCCs that have them.
    pub(crate) closure: Vec<u64>,
    /// Distance labels; empty arrays for a file without labels.
    pub(crate) labels: Labels,
}

impl Contents<'_> {
    /// Section contents in `Kind::ALL` order.
    fn sections(&self) -> [&[u8]; SECTION_COUNT] {
        [
            &self.meta,
            bytemuck::cast_slice(self.configs),
            bytemuck::cast_slice(&self.fwd.off),
            bytemuck::cast_slice(&self.fwd.tgt),
            bytemuck::cast_slice(&self.rev.off),
            bytemuck::cast_slice(&self.rev.tgt),
            bytemuck::cast_slice(&self.scc_ids),
            bytemuck::cast_slice(&self.wcc_ids),
            bytemuck::cast_slice(&self.scc_info),
            bytemuck::cast_slice(&self.wcc_info),
            bytemuck::cast_slice(&self.closure),
            bytemuck::cast_slice(&self.labels.offsets),
            bytemuck::cast_slice(&self.labels.entries),
            bytemuck::cast_slice(&self.labels.parents),
        ]
    }
}

/// Contents laid out for writing: header and table, checksummed, and where the file ends.
pub(crate) struct Encoded<'c, 'a> {
    contents: &'c Contents<'a>,
    head: Vec<u8>,
    entries: [RawEntry; SECTION_COUNT],
    file_len: usize,
}

impl<'c, 'a> Encoded<'c, 'a> {
    /// Places every section on the next [`SECTION_ALIGN`] boundary after the previous
    /// one, in `Kind::ALL` order, and seals header and table with their checksum.
    pub(crate) fn new(contents: &'c Contents<'a>) -> Encoded<'c, 'a> {
        let mut entries = [RawEntry::zeroed(); SECTION_COUNT];
        let mut offset = align_up(TABLE_END);
        let mut file_len = offset;
        for (i, bytes) in contents.sections().iter().enumerate() {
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
            graph_hash: contents.graph_hash,
            n: contents.configs.len() as u64,
            m: contents.fwd.tgt.len() as u64,
            num_sccs: contents.scc_info.len() as u64,
            num_wccs: contents.wcc_info.len() as u64,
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
        Encoded {
            contents,
            head,
            entries,
            file_len,
        }
    }

    /// The file's length in bytes.
    pub(crate) fn len(&self) -> u64 {
        self.file_len as u64
    }

    /// Writes the whole file to `w`, calling `after_section` after each section is
    /// handed over (tests use it to fail half-way through).
    pub(crate) fn write_to(
        &self,
        w: &mut dyn Write,
        after_section: &mut dyn FnMut(usize) -> io::Result<()>,
    ) -> io::Result<()> {
        let zeros = [0u8; SECTION_ALIGN];
        w.write_all(&self.head)?;
        let mut pos = self.head.len();
        let sections = self.contents.sections();
        for (i, (entry, bytes)) in self.entries.iter().zip(sections).enumerate() {
            let start = entry.offset as usize;
            w.write_all(&zeros[..start - pos])?;
            w.write_all(bytes)?;
            pos = start + bytes.len();
            after_section(i)?;
        }
        debug_assert_eq!(pos, self.file_len);
        Ok(())
    }
}

/// Writes `contents` to `path` atomically and returns the file's length. On error the
/// temporary file is removed and any previous file at `path` is untouched.
pub(crate) fn write_atomically(
    path: &Path,
    contents: &Contents,
    after_section: &mut dyn FnMut(usize) -> io::Result<()>,
) -> Result<u64, GraphFileError> {
    let encoded = Encoded::new(contents);
    let tmp = TempFile::create(path)?;
    let io_err = |action: &'static str| {
        let p = tmp.path.clone();
        move |error| GraphFileError::Io {
            path: p,
            action,
            error,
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
    Ok(encoded.len())
}

/// The temporary files this process is writing, for [`remove_temp_files`].
static LIVE: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Removes the temporary files of graphs this process is writing. For a signal handler
/// (on its own thread) about to end the process, which then skips every `Drop`.
///
/// The registry stays locked afterwards, for good: a writer creates its file and
/// registers it under the same lock, so no file can appear between the removal and the
/// end of the process (a writer that tries waits until the process is gone).
pub fn remove_temp_files() {
    let live = match LIVE.lock() {
        Ok(l) => l,
        Err(poisoned) => poisoned.into_inner(),
    };
    for p in live.iter() {
        let _ = fs::remove_file(p);
    }
    std::mem::forget(live);
}

/// Removes the temporary files that writers of `dest` left behind when they were killed:
/// `.<name>.<pid>.<n>.tmp` next to it whose process no longer runs.
fn remove_stale(dest: &Path, name: &std::ffi::OsStr) {
    let Ok(entries) = fs::read_dir(parent_dir(dest)) else {
        return;
    };
    let prefix = format!(".{}.", name.to_string_lossy());
    for entry in entries.flatten() {
        let file = entry.file_name();
        let file = file.to_string_lossy();
        let Some(rest) = file
            .strip_prefix(&prefix)
            .and_then(|r| r.strip_suffix(".tmp"))
        else {
            continue;
        };
        let Some(pid) = rest.split('.').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        // A process of that id still running may be the writer: leave its file alone.
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// A temporary file next to its destination, removed on drop unless persisted.
struct TempFile {
    path: PathBuf,
    file: Option<File>,
    persisted: bool,
}

impl TempFile {
    /// A new, empty `.<name>.<pid>.<counter>.tmp` next to `dest`.
    fn create(dest: &Path) -> Result<TempFile, GraphFileError> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let name = dest
            .file_name()
            .ok_or_else(|| GraphFileError::InvalidInput {
                path: dest.to_path_buf(),
                reason: "the path has no file name".to_string(),
            })?;
        let dir = parent_dir(dest);
        if cfg!(target_os = "linux") {
            remove_stale(dest, name);
        }
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(
            ".{}.{}.tmp",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let path = dir.join(tmp_name);
        // Created and registered under one lock: a signal's removal either sees the file
        // registered or runs before it exists (and then keeps it from being created).
        let mut live = match LIVE.lock() {
            Ok(l) => l,
            Err(poisoned) => poisoned.into_inner(),
        };
        // create_new: never clobber a file someone else is writing.
        let file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|error| GraphFileError::Io {
                path: path.clone(),
                action: "cannot create temporary file",
                error,
            })?;
        live.push(path.clone());
        drop(live);
        Ok(TempFile {
            path,
            file: Some(file),
            persisted: false,
        })
    }

    fn forget(&self) {
        if let Ok(mut live) = LIVE.lock() {
            live.retain(|p| p != &self.path);
        }
    }

    /// Closes the file, renames it over `dest` and syncs the directory.
    fn persist(mut self, dest: &Path) -> Result<(), GraphFileError> {
        self.file = None;
        fs::rename(&self.path, dest).map_err(|error| GraphFileError::Io {
            path: dest.to_path_buf(),
            action: "cannot rename the new graph into place",
            error,
        })?;
        self.persisted = true;
        self.forget();
        sync_dir(&parent_dir(dest))
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if !self.persisted {
            self.file = None;
            // Best effort: the error being reported is the one that matters.
            let _ = fs::remove_file(&self.path);
            self.forget();
        }
    }
}

/// The directory `path` is in (`.` for a bare file name).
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
        let io = |error| GraphFileError::Io {
            path: dir.to_path_buf(),
            action: "cannot sync directory after rename",
            error,
        };
        File::open(dir).map_err(io)?.sync_all().map_err(io)?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}
