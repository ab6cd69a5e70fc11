//! One module per `planner` subcommand: its arguments and what it runs.

pub mod build;
pub mod demo;
pub mod loadtest;
pub mod query;
pub mod render;
pub mod serve;
pub mod services;
