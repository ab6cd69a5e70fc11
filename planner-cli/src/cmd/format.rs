//! How the command line shows quantities in its text output.

use std::time::Duration;

/// A duration as a person reads it: microseconds below a millisecond, milliseconds below
/// a second, else seconds.
pub(crate) fn duration(t: Duration) -> String {
    let s = t.as_secs_f64();
    if s < 1e-3 {
        format!("{:.1} µs", s * 1e6)
    } else if s < 1.0 {
        format!("{:.1} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}
