//! Standard output for scripts: lines, JSON documents, and a closed pipe as a quiet end.
//!
//! Rust's `println!` panics when the reader has gone (`planner plan ... | head -1`);
//! a command line must instead stop writing and exit 0, as the reader has all it wanted.

use std::fmt;
use std::io::{self, Write};

use crate::exit::{Exit, Failure};
use crate::SCHEMA_VERSION;

/// Writes `args` and a newline to standard output. A closed pipe ends the process with
/// status 0, at once and without a message; any other write error with status 2.
pub fn line(args: fmt::Arguments<'_>) {
    let mut out = io::stdout().lock();
    if let Err(e) = writeln!(out, "{args}").and_then(|()| out.flush()) {
        quit_on(e);
    }
}

/// Writes a line to standard output ([`line()`]), like `println!`.
#[macro_export]
macro_rules! outln {
    () => { $crate::out::line(format_args!("")) };
    ($($arg:tt)*) => { $crate::out::line(format_args!($($arg)*)) };
}

/// Writes a line to standard error; a closed standard error is ignored (there is nobody
/// left to tell).
pub fn note(args: fmt::Arguments<'_>) {
    let _ = writeln!(io::stderr().lock(), "{args}");
}

/// Writes a line to standard error ([`note`]), like `eprintln!` without its panic.
#[macro_export]
macro_rules! errln {
    ($($arg:tt)*) => { $crate::out::note(format_args!($($arg)*)) };
}

/// `value` (an object) with `schema_version` as its first field.
pub fn versioned(value: serde_json::Value) -> serde_json::Value {
    let mut doc = serde_json::Map::new();
    doc.insert("schema_version".into(), SCHEMA_VERSION.into());
    match value {
        serde_json::Value::Object(fields) => {
            for (k, v) in fields {
                if k != "schema_version" {
                    doc.insert(k, v);
                }
            }
        }
        other => {
            doc.insert("value".into(), other);
        }
    }
    serde_json::Value::Object(doc)
}

/// Prints `value` (an object) as one line of JSON with `schema_version`.
pub fn json(value: serde_json::Value) {
    line(format_args!("{}", versioned(value)));
}

/// Prints any serialisable document as one line of JSON with `schema_version`.
pub fn json_of<T: serde::Serialize>(value: &T) {
    match serde_json::to_value(value) {
        Ok(v) => json(v),
        Err(e) => fail(
            &Failure::new(
                Exit::BadInput,
                "internal",
                format!("cannot encode JSON: {e}"),
            ),
            false,
        ),
    }
}

/// Reports `failure` once — as a JSON error document on standard output when `json`, and
/// as `error: ...` on standard error always — and exits with its status.
pub fn fail(failure: &Failure, json_doc: bool) -> ! {
    if json_doc {
        json(serde_json::json!({
            "status": failure.status,
            "error": failure.message,
        }));
    }
    note(format_args!("error: {}", failure.message));
    std::process::exit(i32::from(failure.exit.code()))
}

fn quit_on(e: io::Error) -> ! {
    if e.kind() == io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    note(format_args!("error: cannot write to standard output: {e}"));
    std::process::exit(i32::from(Exit::BadInput.code()))
}
