//! `planner capture`: every configuration that captures an observed pose box, widest
//! margin first.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use cli_contract::doc::PoseDoc;
use cli_contract::outln;
use planner_core::capture::{CaptureIndex, PoseBox};
use planner_core::graph_file::Graph;
use planner_core::query::Planner;
use serde_json::json;

use super::question::{PoseArg, Widths};

/// Arguments of `planner capture`.
#[derive(Args, Debug)]
pub struct CaptureArgs {
    /// The graph file (from `planner build`).
    #[arg(long, value_name = "FILE")]
    pub graph: PathBuf,
    /// The observed pose: base face, x and y of its centroid (mm), θ (radians).
    #[arg(long, value_name = "BASE,X,Y,THETA", allow_hyphen_values = true)]
    pub pose: PoseArg,
    /// The pose's uncertainty: half-widths in x and y (mm) and θ (radians).
    #[arg(long, value_name = "DX,DY,DTHETA", default_value = "0,0,0")]
    pub uncertainty: Widths,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `planner capture`: exit status 0 with the list, empty or not.
pub fn run(args: &CaptureArgs) -> Result<()> {
    let w = args.uncertainty;
    let observed = PoseBox::new(args.pose.0, w.dx, w.dy, w.dtheta).context("the pose box")?;
    let graph = Graph::open(&args.graph)?;
    let captures = CaptureIndex::new(&graph)
        .with_context(|| format!("{}: cannot index its configurations", args.graph.display()))?;
    let planner = Planner::new(&graph, &captures);
    let list = planner.captures(&observed)?;
    if args.json {
        let entries: Vec<_> = list
            .iter()
            .map(|c| json!({"id": c.id, "margin": c.margin}))
            .collect();
        cli_contract::out::json(json!({
            "status": "ok",
            "pose": PoseDoc::from(&args.pose.0),
            "uncertainty": {"x": w.dx, "y": w.dy, "theta": w.dtheta},
            "captures": entries,
        }));
        return Ok(());
    }
    if list.is_empty() {
        outln!(
            "no configuration captures this pose box: every one's margin for it is negative \
             (a smaller uncertainty, or a pose nearer a configuration's, may be captured)"
        );
        return Ok(());
    }
    outln!(
        "{} configurations capture the box, widest margin first:",
        list.len()
    );
    outln!("      id   margin mm");
    for c in &list {
        outln!("{:>8}  {:>10.4}", c.id, c.margin);
    }
    Ok(())
}
