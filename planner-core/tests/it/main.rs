//! planner-core's integration tests, one executable (`cargo test --profile ci --workspace
//! --test it`): the fast algorithms against independent references.
//!
//! * [`enumeration`]: the enumeration against a brute-force one, every configuration
//!   against a direct 3D check, the closed-form δ* against a numeric scan;
//! * [`edges`]: dominance against brute force, every edge against the rule in 3D;
//! * [`plans`]: plans against BFS, distance labels against BFS on the default graph;
//! * [`capture`]: margins, captures and robust plans against independent references;
//! * [`query`]: the service's questions (plans from observed boxes, goal regions, robust
//!   plans) against BFS over the capture sets.
//!
//! [`common`] holds the references and the default graph, built once for all of them.

mod capture;
mod common;
mod edges;
mod enumeration;
mod plans;
mod query;
