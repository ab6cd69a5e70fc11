//! Progress reporting for the long offline stages (edges, distance labels).

/// Receives progress of long stages; the CLI draws bars with it.
pub trait Progress: Sync {
    /// A stage of `total` units starts.
    fn start(&self, stage: &str, total: u64);
    /// `n` more units are done.
    fn advance(&self, n: u64);
    /// The running stage has `total` units after all: a total estimated once the stage
    /// was under way, or one it has passed.
    fn set_total(&self, _total: u64) {}
    /// The stage is over.
    fn finish(&self);
    /// Something the user should know before a long stage (an estimate of its work).
    fn note(&self, _message: &str) {}
}

/// Progress that shows nothing.
pub struct Quiet;

impl Progress for Quiet {
    fn start(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
    fn finish(&self) {}
}
