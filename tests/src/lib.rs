//! Shared helpers of the end-to-end tests: where the release binaries are, and unique
//! iceoryx2 service names so tests never meet each other's services.

use std::path::{Path, PathBuf};

/// The workspace binary `name` (e.g. `planner`, `gripper-bridge`), from the environment
/// variable `env` if set, else next to the test executable's profile directory
/// (target/<profile>/deps/<test> -> target/<profile>/<name>). Panics with the build
/// command if it is missing: a test without its binary cannot mean anything.
pub fn release_bin(name: &str, env: &str) -> PathBuf {
    if let Some(p) = std::env::var_os(env) {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("test executable lives in target/<profile>/deps");
    let p = dir.join(name);
    assert!(
        p.is_file(),
        "{} not found: build it first (cargo build --release --workspace --bins) or set {env}",
        p.display()
    );
    p
}

/// A service name no other test or run uses: `prefix/tag/pid-nanos`.
pub fn unique_service(prefix: &str, tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("{prefix}/{tag}/{}-{nanos}", std::process::id())
}
