//! The doorbell: a futex word in a small shared-memory file, which a client rings to wake
//! a blocked server with one system call (`FUTEX_WAKE`), and a count of the servers
//! asleep behind it, which the client reads (one load) to know whether to ring.
//!
//! It replaces, for the planner's own clients, the iceoryx2 event (a datagram on a Unix
//! socket) and the state subscription of [`crate::wake`] on the way into a sleeping server:
//! after a long sleep everything on that path is cold, and there the socket's send and
//! receive cost about twice a futex's wake and wait (docs/performance.md has the
//! figures). Clients in other languages keep the event; a relay thread in the server
//! rings the doorbell for them ([`crate::wake`]).
//!
//! The file is `/dev/shm/planner-doorbell-<hash>`, the hash being FNV-1a of the service
//! name, which the file also holds: a client that finds another name there (or no file,
//! or another layout) does without the doorbell. Layout, native byte order:
//!
//! | offset | field      | meaning |
//! |--------|------------|---------|
//! | 0      | `magic`    | [`MAGIC`] |
//! | 4      | `version`  | [`VERSION`] |
//! | 8      | `sleepers` | servers blocked, or about to block, on `seq` |
//! | 12     | `seq`      | the futex word: every ring adds one |
//! | 16     | `name_len` | bytes of the service name |
//! | 20     | `name`     | the service name (at most [`MAX_NAME`] bytes) |
//! | 320    | `sleeps_on` | the processor a sleeping server waits on, plus one; 0 for any (a hint) |
//!
//! A server that stops while clients remain keeps the file (they keep it mapped, and the
//! next server on the service reuses it, so that they ring it); one that stops alone
//! removes it ([`crate::wake::ServerWake`]). A client never writes anything but `seq`.
//! `sleeps_on` is on a cache line of its own (the clients read `sleepers` on every
//! request) and was zero in files of servers before it: 0 means any processor. A starting
//! server counts no sleepers: one killed asleep would otherwise make every client ring
//! (a system call) on every request; there is one live server a service, so no sleeper
//! is really forgotten.

use std::fs::{File, OpenOptions};
use std::os::unix::fs::OpenOptionsExt;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use memmap2::MmapMut;
use thiserror::Error;

/// The first word of a doorbell file.
pub const MAGIC: u32 = u32::from_le_bytes(*b"PDB1");
/// The layout's version.
pub const VERSION: u32 = 1;
/// The longest service name a doorbell holds (iceoryx2's own limit is 255 bytes).
pub const MAX_NAME: usize = 256;
const NAME_AT: usize = 20;
const SLEEPS_ON_AT: usize = 320;
const FILE_LEN: usize = 4096;

/// Why a doorbell could not be set up.
#[derive(Debug, Error)]
pub enum DoorbellError {
    /// The file could not be created, opened, sized or mapped.
    #[error("doorbell `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// The file is not the doorbell of this service (another layout, or a hash collision).
    #[error("doorbell `{path}`: {reason}")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// What did not match.
        reason: String,
    },
}

/// How a [`Doorbell::wait`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rung {
    /// Someone rang (or a ring came between the snapshot and the wait, or the kernel woke
    /// the waiter spuriously: the caller looks either way).
    Rang,
    /// Nobody rang within the timeout.
    TimedOut,
    /// A signal interrupted the wait.
    Interrupted,
}

/// A mapped doorbell file.
pub struct Doorbell {
    map: MmapMut,
    path: PathBuf,
}

impl std::fmt::Debug for Doorbell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Doorbell")
            .field("path", &self.path)
            .field("sleepers", &self.sleepers())
            .finish_non_exhaustive()
    }
}

/// The file of `service`'s doorbell.
pub fn path_of(service: &str) -> PathBuf {
    // FNV-1a, 64 bits: stable across builds and languages, unlike std's hasher.
    let hash = service.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    PathBuf::from(format!("/dev/shm/planner-doorbell-{hash:016x}"))
}

impl Doorbell {
    /// The server's side: opens `service`'s doorbell, creating (or, if it is foreign,
    /// rewriting) the file, and counts no sleepers (a server killed asleep left its count).
    pub fn create(service: &str) -> Result<Doorbell, DoorbellError> {
        let path = path_of(service);
        let io = |source| DoorbellError::Io {
            path: path.clone(),
            source,
        };
        if service.len() > MAX_NAME {
            return Err(DoorbellError::Foreign {
                path,
                reason: format!("service name longer than {MAX_NAME} bytes"),
            });
        }
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(&path)
            .map_err(io)?;
        if file.metadata().map_err(io)?.len() != FILE_LEN as u64 {
            file.set_len(FILE_LEN as u64).map_err(io)?;
        }
        let mut bell = Doorbell::map(file, path.clone())?;
        if bell.check(service).is_err() {
            // New, or not this service's: written whole before the magic says it is one.
            bell.map.fill(0);
            bell.map[4..8].copy_from_slice(&VERSION.to_ne_bytes());
            bell.map[16..20].copy_from_slice(&(service.len() as u32).to_ne_bytes());
            bell.map[NAME_AT..NAME_AT + service.len()].copy_from_slice(service.as_bytes());
            bell.word(0).store(MAGIC, Ordering::Release);
        }
        bell.word(8).store(0, Ordering::SeqCst);
        bell.set_sleeps_on(0);
        Ok(bell)
    }

    /// A client's side: opens the doorbell a server of `service` created.
    pub fn open(service: &str) -> Result<Doorbell, DoorbellError> {
        let path = path_of(service);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|source| DoorbellError::Io {
                path: path.clone(),
                source,
            })?;
        let bell = Doorbell::map(file, path)?;
        bell.check(service)?;
        Ok(bell)
    }

    fn map(file: File, path: PathBuf) -> Result<Doorbell, DoorbellError> {
        let len = file
            .metadata()
            .map_err(|source| DoorbellError::Io {
                path: path.clone(),
                source,
            })?
            .len();
        if len != FILE_LEN as u64 {
            return Err(DoorbellError::Foreign {
                path,
                reason: format!("{len} bytes, not {FILE_LEN}"),
            });
        }
        // SAFETY: the mapping is only ever read and written through atomics (the words)
        // or before the magic is published (the server's initialisation), and the file's
        // length was checked above. The file is the owner's only (mode 0600); a process
        // of the same user that shrank it would fault us (SIGBUS), as it would by
        // shrinking iceoryx2's own segments.
        let map = unsafe { MmapMut::map_mut(&file) }.map_err(|source| DoorbellError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(Doorbell { map, path })
    }

    fn check(&self, service: &str) -> Result<(), DoorbellError> {
        let foreign = |reason: String| DoorbellError::Foreign {
            path: self.path.clone(),
            reason,
        };
        if self.word(0).load(Ordering::Acquire) != MAGIC {
            return Err(foreign("not a doorbell file".into()));
        }
        let version = self.word(4).load(Ordering::Relaxed);
        if version != VERSION {
            return Err(foreign(format!("layout version {version}, not {VERSION}")));
        }
        let len = self.word(16).load(Ordering::Relaxed) as usize;
        let name = self.map.get(NAME_AT..NAME_AT + len.min(MAX_NAME));
        if len > MAX_NAME || name != Some(service.as_bytes()) {
            return Err(foreign("the doorbell of another service".into()));
        }
        Ok(())
    }

    fn word(&self, offset: usize) -> &AtomicU32 {
        debug_assert!(offset.is_multiple_of(4) && offset + 4 <= FILE_LEN);
        // SAFETY: the mapping is page-aligned and FILE_LEN long, so the word is aligned
        // and in bounds; it lives as long as `self`, and is only accessed atomically by
        // every process that maps it.
        unsafe { &*(self.map.as_ptr().add(offset) as *const AtomicU32) }
    }

    /// The file.
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }

    /// How many servers block (or are about to) on this doorbell.
    pub fn sleepers(&self) -> u32 {
        self.word(8).load(Ordering::SeqCst)
    }

    /// The processor (plus one) the sleeping server waits on; 0 if it may run on any. A
    /// hint, as fresh as the server's last way to sleep.
    pub fn sleeps_on(&self) -> u32 {
        self.word(SLEEPS_ON_AT).load(Ordering::Relaxed)
    }

    /// How many times the doorbell has been rung (wrapping): what a test or a diagnosis
    /// counts wake-ups by.
    pub fn rings(&self) -> u32 {
        self.word(12).load(Ordering::SeqCst)
    }

    /// The server says which processor (plus one, 0 for any) it waits on.
    pub fn set_sleeps_on(&self, cpu_hint: u32) {
        self.word(SLEEPS_ON_AT).store(cpu_hint, Ordering::Relaxed);
    }

    /// Wakes every server waiting on the doorbell (one system call), and makes the wait of
    /// one about to block return at once.
    pub fn ring(&self) {
        let seq = self.word(12);
        seq.fetch_add(1, Ordering::SeqCst);
        futex_wake(seq);
    }

    /// The server's first step towards sleeping: counts it among the sleepers and returns
    /// the ring count to wait on. Between this and [`Doorbell::wait`] the server takes its
    /// last look for work; a ring after this call ends the wait.
    pub fn going_to_sleep(&self) -> u32 {
        let seq = self.word(12).load(Ordering::SeqCst);
        self.word(8).fetch_add(1, Ordering::SeqCst);
        seq
    }

    /// Blocks until a ring after `going_to_sleep` returned `seq`, or `timeout`.
    pub fn wait(&self, seq: u32, timeout: Duration) -> Rung {
        futex_wait(self.word(12), seq, timeout)
    }

    /// The server is up again (after [`Doorbell::going_to_sleep`], whether it waited or not).
    pub fn woke(&self) {
        // A count another server reset (`create`) must not wrap to u32::MAX, which would
        // make every client ring for ever.
        let _ = self
            .word(8)
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| n.checked_sub(1));
    }
}

#[cfg(target_os = "linux")]
fn futex_wake(word: &AtomicU32) {
    // SAFETY: FUTEX_WAKE on a valid, aligned u32 in a shared mapping (not
    // FUTEX_PRIVATE_FLAG: the waiters are in other processes); no other pointer is read.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAKE,
            i32::MAX,
            std::ptr::null::<libc::timespec>(),
            std::ptr::null::<u32>(),
            0,
        );
    }
}

#[cfg(target_os = "linux")]
fn futex_wait(word: &AtomicU32, seq: u32, timeout: Duration) -> Rung {
    let ts = libc::timespec {
        tv_sec: timeout.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
    };
    // SAFETY: FUTEX_WAIT on a valid, aligned u32 in a shared mapping, with a relative
    // timeout that lives across the call.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            seq,
            &ts as *const libc::timespec,
            std::ptr::null::<u32>(),
            0,
        )
    };
    if r == 0 {
        return Rung::Rang;
    }
    match std::io::Error::last_os_error().raw_os_error() {
        Some(libc::ETIMEDOUT) => Rung::TimedOut,
        Some(libc::EINTR) => Rung::Interrupted,
        // EAGAIN: rung between the snapshot and the wait.
        _ => Rung::Rang,
    }
}

// Elsewhere the server polls its doorbell: correct, at a millisecond's latency and a few
// percent of a core while idle.
#[cfg(not(target_os = "linux"))]
fn futex_wake(_: &AtomicU32) {}

#[cfg(not(target_os = "linux"))]
fn futex_wait(word: &AtomicU32, seq: u32, timeout: Duration) -> Rung {
    std::thread::sleep(timeout.min(Duration::from_millis(1)));
    if word.load(Ordering::SeqCst) == seq {
        Rung::TimedOut
    } else {
        Rung::Rang
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Instant;

    fn unique(tag: &str) -> String {
        format!(
            "test/doorbell/{tag}/{}/{:?}",
            std::process::id(),
            Instant::now()
        )
    }

    struct Removed(PathBuf);
    impl Drop for Removed {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }

    #[test]
    fn a_client_opens_only_its_own_services_doorbell() {
        let service = unique("own");
        let _r = Removed(path_of(&service));
        assert!(Doorbell::open(&service).is_err(), "no server yet");
        let server = Doorbell::create(&service).unwrap();
        let client = Doorbell::open(&service).unwrap();
        assert_eq!(client.sleepers(), 0);
        assert_eq!(client.sleeps_on(), 0, "any processor until the server says");
        server.set_sleeps_on(2);
        assert_eq!(client.sleeps_on(), 2);
        let rings = client.rings();
        client.ring();
        assert_eq!(client.rings(), rings.wrapping_add(1));
        // A server starting on the file says nothing yet.
        drop(Doorbell::create(&service).unwrap());
        assert_eq!(client.sleeps_on(), 0);
        let seq = server.going_to_sleep();
        assert_eq!(client.sleepers(), 1);
        server.woke();
        server.woke();
        assert_eq!(client.sleepers(), 0, "never below zero");
        // Another service's name in the file (a hash collision) is refused.
        let other = unique("other");
        let _o = Removed(path_of(&other));
        std::fs::copy(path_of(&service), path_of(&other)).unwrap();
        let e = Doorbell::open(&other).unwrap_err().to_string();
        assert!(e.contains("another service"), "{e}");
        // A server rewrites it, and then it is that service's.
        drop(Doorbell::create(&other).unwrap());
        Doorbell::open(&other).unwrap();
        let _ = seq;
    }

    #[test]
    fn a_ring_before_the_wait_ends_it_at_once_and_a_silent_wait_times_out() {
        let service = unique("early");
        let _r = Removed(path_of(&service));
        let server = Doorbell::create(&service).unwrap();
        let client = Doorbell::open(&service).unwrap();
        let seq = server.going_to_sleep();
        client.ring();
        assert_eq!(server.wait(seq, Duration::from_secs(3600)), Rung::Rang);
        server.woke();
        let seq = server.going_to_sleep();
        assert_eq!(server.wait(seq, Duration::from_millis(20)), Rung::TimedOut);
        server.woke();
    }

    #[test]
    fn a_ring_from_another_thread_wakes_a_blocked_server() {
        let service = unique("blocked");
        let _r = Removed(path_of(&service));
        let server = Arc::new(Doorbell::create(&service).unwrap());
        let client = Doorbell::open(&service).unwrap();
        for _ in 0..20 {
            let s = server.clone();
            let waiter = std::thread::spawn(move || {
                let seq = s.going_to_sleep();
                let r = s.wait(seq, Duration::from_secs(3600));
                s.woke();
                r
            });
            while client.sleepers() == 0 {
                std::hint::spin_loop();
            }
            client.ring();
            assert_eq!(waiter.join().unwrap(), Rung::Rang);
        }
    }
}
