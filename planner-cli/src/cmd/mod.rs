//! One module per `planner` subcommand: its arguments and what it runs.

pub mod build;
pub mod capture;
pub mod demo;
pub(crate) mod format;
pub mod loadtest;
pub mod plan;
pub mod query;
pub mod question;
pub mod render;
pub mod serve;
pub mod services;
