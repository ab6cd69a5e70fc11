//! `planner plan`: a plan in process on a graph file, from a configuration or an observed
//! pose, to a configuration, the one nearest a pose, or any in a region; plain or robust.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use cli_contract::doc::Configuration;
use cli_contract::outln;
use planner_core::capture::{CaptureIndex, PoseBox};
use planner_core::graph_file::Graph;
use planner_core::pose::wrap_angle;
use planner_core::query::{Answer, Destination, Origin, Planner, Question};
use schemas::ipc::{self, Goal, Start};

use super::question::{answer_doc, QuestionArgs};

/// Arguments of `planner plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The graph file (from `planner build`).
    #[arg(long, value_name = "FILE")]
    pub graph: PathBuf,
    /// What to plan.
    #[command(flatten)]
    pub question: QuestionArgs,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The library's box for a box of the command line.
pub fn library_box(b: &ipc::PoseBox) -> Result<PoseBox> {
    PoseBox::new(b.pose, b.dx, b.dy, b.dtheta).context("the pose box")
}

/// The library's question for the command line's.
pub fn library_question(q: &QuestionArgs) -> Result<Question> {
    let (start, goal) = q.wire()?;
    Ok(Question {
        from: match start {
            Start::Config(id) => Origin::Config(id),
            Start::Observed(b) => Origin::Observed(library_box(&b)?),
        },
        to: match goal {
            Goal::Config(id) => Destination::Config(id),
            Goal::Pose(p) => Destination::Nearest(p),
            Goal::Region(b) => Destination::Region(library_box(&b)?),
        },
        max_steps: q.max_steps,
        robust: q.robust,
    })
}

/// `planner plan`: exit status 0 with the plan; 1 when there is none (unreachable, step
/// limit, nothing captures the pose, nothing in the goal region); 2 for a bad request.
pub fn run(args: &PlanArgs) -> Result<()> {
    let question = library_question(&args.question)?;
    let graph = Graph::open(&args.graph)?;
    let captures = CaptureIndex::new(&graph)
        .with_context(|| format!("{}: cannot index its configurations", args.graph.display()))?;
    let mut planner = Planner::new(&graph, &captures);
    let start = Instant::now();
    let answer = planner.plan(&question).context("cannot plan")?;
    let micros = start.elapsed().as_secs_f64() * 1e6;
    let jaw_max = graph.meta().gripper.jaw_max;
    let configurations: Vec<Configuration> = answer
        .path
        .iter()
        .filter_map(|&id| {
            graph
                .config(id)
                .map(|c| Configuration::of_record(id, c, jaw_max))
        })
        .collect();
    if args.json {
        let mut doc = answer_doc(
            &args.question,
            &configurations,
            &answer.margins,
            graph.graph_hash(),
        );
        doc["micros"] = micros.into();
        cli_contract::out::json(doc);
    } else {
        print_text(&configurations, &answer);
    }
    Ok(())
}

/// A plan as a table: each configuration's pins, δ0, δ', pose and the margin it is
/// reached with.
pub fn print_text(configurations: &[Configuration], answer: &Answer) {
    outln!(
        "plan: {} steps, robustness {}",
        answer.steps(),
        margin_text(answer.robustness)
    );
    outln!(
        " step     id  base  pins (face:q,r,k)                       δ0 mm   δ' mm     x mm     y mm    θ deg  margin mm"
    );
    for (step, (c, &m)) in configurations.iter().zip(&answer.margins).enumerate() {
        let pins: Vec<String> = (0..3)
            .map(|i| {
                format!(
                    "{}:{},{},{}",
                    c.faces[i], c.pins[i][0], c.pins[i][1], c.pins[i][2]
                )
            })
            .collect();
        outln!(
            "{step:>5} {:>6} {:>5}  {:<38} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>10}",
            c.id,
            c.base_face,
            pins.join(" "),
            c.jaw,
            c.jaw_usable,
            c.x,
            c.y,
            wrap_angle(c.theta).to_degrees(),
            margin_text(m)
        );
    }
}

/// A margin for the text tables ("-" where there is none: the start of a plan from an id).
pub fn margin_text(m: f64) -> String {
    if m.is_finite() {
        format!("{m:.4}")
    } else {
        "-".to_string()
    }
}
