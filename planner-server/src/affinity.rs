//! Keeping a sleeping server on the processor of the client that asked last.
//!
//! Linux wakes a blocked thread on an idle processor rather than on the busy one of the
//! thread that woke it. A client that wakes the planner yields while it waits for the
//! reply, so its processor is the one that could run the server at once; an idle
//! processor of a virtual machine is halted, and waking it costs tens of microseconds
//! (docs/performance.md, "Paced requests"). So a server about to block allows itself only
//! the processor its last client sent from ([`crate::wake::WakeHeader::cpu`]), and takes
//! its own set of processors back once it has answered: a busy server runs wherever the
//! scheduler puts it. A hint outside the thread's own set (its `taskset`, its cgroup's
//! cpuset) is ignored, as is every hint of a thread allowed a single processor.
//!
//! Only the calling thread's affinity changes (`sched_setaffinity(0, ..)`), and only on
//! the way to sleep and after an answer, never on the loaded path. A set given to the
//! thread while it was confined (an operator's `taskset -p`, a cgroup's cpuset being
//! changed) is kept: the thread takes its own set back only if it still has the one
//! processor it confined itself to.

use std::cell::Cell;

/// The processor the calling thread runs on, plus one; 0 if unknown. What a client puts
/// in [`crate::wake::WakeHeader::cpu`]. No system call with glibc (it reads the
/// processor the kernel keeps for the thread).
pub fn current_cpu_hint() -> u32 {
    // SAFETY: no arguments, no memory touched; -1 on failure.
    let cpu = unsafe { libc::sched_getcpu() };
    u32::try_from(cpu).map_or(0, |c| c.saturating_add(1))
}

/// A serving thread's side: remembers the last client's processor and confines the thread
/// to it while it blocks. Not `Sync`: one serving thread owns it.
#[derive(Debug, Default)]
pub struct FollowClient {
    /// The last client's processor (from its hint), if it gave one.
    last: Cell<Option<usize>>,
    /// The thread's own set and the processor it is confined to, while it is.
    own: Cell<Option<(libc::cpu_set_t, usize)>>,
    /// A request was answered since the thread was confined.
    answered: Cell<bool>,
}

impl FollowClient {
    /// Nothing heard yet: the thread keeps its own set.
    pub fn new() -> FollowClient {
        FollowClient::default()
    }

    /// A request with this hint ([`current_cpu_hint`]'s value; 0 for none) was answered.
    pub fn answered(&self, hint: u32) {
        self.last.set(hint.checked_sub(1).map(|c| c as usize));
        self.answered.set(true);
    }

    /// Call before blocking: confines the thread to the last client's processor, if one
    /// is known, is in the thread's own set, and that set has other processors too.
    pub fn before_blocking(&self) {
        self.answered.set(false);
        let Some(cpu) = self.last.get() else { return };
        if self.own.get().is_some() {
            return;
        }
        let Some(own) = thread_affinity() else { return };
        if !has(&own, cpu) || processors(&own).count() < 2 {
            return;
        }
        if set_thread_affinity(&only(cpu)) {
            self.own.set(Some((own, cpu)));
        }
    }

    /// Call once out of work: gives the thread its own set back if it is confined and has
    /// answered a request since (a wake-up without a request keeps it where it is, for
    /// the next block). A thread whose set someone else changed meanwhile keeps that set,
    /// which is its own from then on. One load when there is nothing to do.
    pub fn after_work(&self) {
        if !self.answered.get() {
            return;
        }
        let Some((own, cpu)) = self.own.take() else {
            return;
        };
        let still_confined = thread_affinity().is_none_or(|now| same(&now, &only(cpu)));
        if still_confined {
            // If this fails the thread stays on one processor, which is still correct.
            set_thread_affinity(&own);
        }
    }

    /// The processor the thread confined itself to, plus one ([`current_cpu_hint`]'s
    /// form); 0 while it is not confined.
    pub fn confined_hint(&self) -> u32 {
        self.own.get().map_or(0, |(_, cpu)| cpu as u32 + 1)
    }

    /// Whether the thread is confined to one processor now.
    #[cfg(test)]
    fn confined(&self) -> bool {
        self.own.get().is_some()
    }
}

/// Whether two sets hold the same processors.
fn same(a: &libc::cpu_set_t, b: &libc::cpu_set_t) -> bool {
    processors(a).eq(processors(b))
}

/// Whether `set` holds processor `cpu`.
fn has(set: &libc::cpu_set_t, cpu: usize) -> bool {
    // SAFETY: `cpu` is checked against the set's size first.
    cpu < libc::CPU_SETSIZE as usize && unsafe { libc::CPU_ISSET(cpu, set) }
}

/// The processors `set` holds, in increasing order.
fn processors(set: &libc::cpu_set_t) -> impl Iterator<Item = usize> + '_ {
    (0..libc::CPU_SETSIZE as usize).filter(move |&c| has(set, c))
}

/// The set of processor `cpu` alone (`cpu` below `CPU_SETSIZE`).
fn only(cpu: usize) -> libc::cpu_set_t {
    // SAFETY: all-zero bits are a valid (empty) set; `CPU_SET` indexes within it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if cpu < libc::CPU_SETSIZE as usize {
            libc::CPU_SET(cpu, &mut set);
        }
        set
    }
}

/// The calling thread's set of allowed processors.
fn thread_affinity() -> Option<libc::cpu_set_t> {
    // SAFETY: all-zero bits are a valid set; the kernel writes at most `size` bytes.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let size = std::mem::size_of::<libc::cpu_set_t>();
        (libc::sched_getaffinity(0, size, &mut set) == 0).then_some(set)
    }
}

/// Sets the calling thread's allowed processors; `false` if the kernel refused.
fn set_thread_affinity(set: &libc::cpu_set_t) -> bool {
    // SAFETY: reads `size` bytes of a valid set.
    unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set) == 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each test runs on a thread of its own, whose affinity it may change.
    fn on_own_thread(f: impl FnOnce() + Send + 'static) {
        std::thread::spawn(f).join().expect("the test thread");
    }

    #[test]
    fn a_blocking_thread_moves_to_the_clients_processor_and_back_after_an_answer() {
        on_own_thread(|| {
            let own = thread_affinity().expect("affinity");
            let follow = FollowClient::new();
            let allowed: Vec<usize> = processors(&own).collect();
            // The last allowed processor: on most machines not the one the thread is on.
            let target = *allowed.last().expect("some processor");
            follow.answered(target as u32 + 1);
            follow.before_blocking();
            if allowed.len() < 2 {
                assert!(!follow.confined(), "a single processor is left alone");
                return;
            }
            assert!(follow.confined());
            let now = thread_affinity().expect("affinity");
            assert_eq!(processors(&now).collect::<Vec<_>>(), vec![target]);
            // The kernel moves the calling thread before the call returns.
            assert_eq!(current_cpu_hint(), target as u32 + 1);
            // A wake-up without a request keeps it there...
            follow.after_work();
            assert!(follow.confined());
            // ...an answer gives the thread its own set back.
            follow.answered(target as u32 + 1);
            follow.after_work();
            assert!(!follow.confined());
            assert!(same(&thread_affinity().expect("affinity"), &own));
        });
    }

    #[test]
    fn a_set_given_while_confined_is_kept() {
        on_own_thread(|| {
            let own = thread_affinity().expect("affinity");
            let allowed: Vec<usize> = processors(&own).collect();
            if allowed.len() < 2 {
                return;
            }
            let (first, last) = (allowed[0], allowed[allowed.len() - 1]);
            let follow = FollowClient::new();
            follow.answered(last as u32 + 1);
            follow.before_blocking();
            assert!(follow.confined());
            // An operator moves the sleeping server to another processor.
            assert!(set_thread_affinity(&only(first)));
            follow.answered(last as u32 + 1);
            follow.after_work();
            assert!(!follow.confined());
            assert!(same(&thread_affinity().expect("affinity"), &only(first)));
            // That set is the thread's own now: a hint outside it is ignored.
            follow.answered(last as u32 + 1);
            follow.before_blocking();
            assert!(!follow.confined());
        });
    }

    #[test]
    fn hints_outside_the_threads_own_set_or_absent_change_nothing() {
        on_own_thread(|| {
            let own = thread_affinity().expect("affinity");
            let follow = FollowClient::new();
            for hint in [0, libc::CPU_SETSIZE as u32 + 1, u32::MAX] {
                follow.answered(hint);
                follow.before_blocking();
                assert!(!follow.confined(), "hint {hint}");
            }
            // A thread allowed one processor only is not moved to another.
            let first = processors(&own).next().expect("some processor");
            let one = only(first);
            assert!(set_thread_affinity(&one));
            for c in processors(&own) {
                follow.answered(c as u32 + 1);
                follow.before_blocking();
                assert!(!follow.confined(), "processor {c}");
            }
            assert!(same(&thread_affinity().expect("affinity"), &one));
        });
    }

    #[test]
    fn the_hint_names_the_processor_the_thread_runs_on() {
        let hint = current_cpu_hint();
        assert!(hint >= 1, "sched_getcpu failed");
        let own = thread_affinity().expect("affinity");
        assert!(has(&own, hint as usize - 1));
    }
}
