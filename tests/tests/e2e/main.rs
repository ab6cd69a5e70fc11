//! The end-to-end tests, one executable (`cargo test --profile ci --workspace --test e2e`):
//! the workspace's binaries run as processes, the way users and operators run them.
//!
//! * [`build_cli`]: `planner build` and `planner export`;
//! * [`server`]: `planner serve` with real clients and signals;
//! * [`bridge`]: the planner server, the bridge and the simulated controller as three
//!   processes;
//! * [`executor`]: `gripper-bridge executor` with the server and the simulator, driven by
//!   its command-line clients: goals, progress, cancel, resume, faults;
//! * [`demo`]: `planner demo`, run to success and interrupted;
//! * [`limits`]: the inputs users produce by accident (meshes and grippers too large,
//!   a served file changed in place, interrupted builds, closed pipes, absurd poses).
//! * [`contract`]: the C client library and its example against a real server, and the
//!   command lines' exit statuses, status names and JSON shapes (`docs/api.md`).
//!
//! # Binaries
//!
//! The binaries are not built from here (a nested cargo would contend for the build
//! lock): build them first with the same profile as the tests, as the README's test
//! command does: `cargo build --profile ci --workspace --lib --bins --tests && cargo test
//! --profile ci --workspace` (`--lib` for the C client library, `libplanner_client`). (`--workspace` also when picking one executable with
//! `--test`: with `-p` cargo resolves other features and compiles the libraries anew.)
//! They are found next to this executable's profile directory
//! (`target/<profile>/deps/e2e-<hash>` → `target/<profile>/`);
//! `PLANNER_BIN` and `GRIPPER_BRIDGE_BIN` override the paths.
//!
//! # Sharing
//!
//! The tests run one at a time ([`e2e_tests::serial`]): they share two cores and
//! measure timeouts. Each uses service names of its own ([`e2e_tests::unique_service`])
//! and kills every process it started on the way out, also when it panics. The default
//! graph file is built by `planner build` once and cached under the target directory
//! ([`e2e_tests::default_graph`]).

mod bridge;
mod build_cli;
mod contract;
mod demo;
mod executor;
mod limits;
mod server;
