//! `planner render`: pictures of a graph file's configurations, ICS regions, captures,
//! plans and the graph itself, written as SVG (see the `planner-render` crate for what each picture shows).

use cli_contract::outln;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use cli_contract::pose::{PoseArg, Widths};
use planner_core::capture::{CaptureIndex, PoseBox};
use planner_core::graph_file::Graph;
use planner_core::query::{Planner, QueryError};
use planner_core::search::Searcher;
use schemas::ConfigRecord;

use planner_render::{self as render, Scene};

/// Arguments of `planner render`.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// What to draw.
    #[command(subcommand)]
    pub what: RenderWhat,
}

/// The pictures `planner render` draws.
#[derive(Subcommand, Debug, Clone)]
pub enum RenderWhat {
    /// One configuration seen from above: object, base face, pins and contacts, pose.
    Config(ConfigArgs),
    /// A configuration's maximum ICS region in (x, y, θ), as stacked slices (Figure 11).
    Ics(IcsArgs),
    /// The shortest plan between two configurations, one panel a step (Figure 12).
    Plan(PlanRenderArgs),
    /// An observed pose box inside the capturing configuration's ICS slices.
    Capture(CaptureRenderArgs),
    /// The graph at a glance: layers, degree distribution, components.
    Graph(GraphRenderArgs),
}

/// Arguments of `planner render config`.
#[derive(Args, Debug, Clone)]
pub struct ConfigArgs {
    /// The graph file.
    #[arg(long, value_name = "FILE")]
    pub graph: PathBuf,
    /// The configuration's id.
    #[arg(long)]
    pub id: u32,
    /// The SVG file to write.
    #[arg(long, value_name = "FILE.svg")]
    pub out: PathBuf,
}

/// Arguments of `planner render ics`.
#[derive(Args, Debug, Clone)]
pub struct IcsArgs {
    /// The graph file.
    #[arg(long, value_name = "FILE")]
    pub graph: PathBuf,
    /// The configuration's id.
    #[arg(long)]
    pub id: u32,
    /// Number of slices T(δ', θ) across the range of orientations (2 to 200).
    #[arg(long, default_value_t = render::DEFAULT_SLICES as u16, value_parser = clap::value_parser!(u16).range(2..=200))]
    pub slices: u16,
    /// The SVG file to write.
    #[arg(long, value_name = "FILE.svg")]
    pub out: PathBuf,
}

/// Arguments of `planner render plan`.
#[derive(Args, Debug, Clone)]
pub struct PlanRenderArgs {
    /// The graph file.
    #[arg(long, value_name = "FILE")]
    pub graph: PathBuf,
    /// Start configuration id.
    #[arg(long)]
    pub from: u32,
    /// Goal configuration id.
    #[arg(long)]
    pub to: u32,
    /// Panels per row.
    #[arg(long, default_value_t = 4)]
    pub columns: usize,
    /// Refuse plans longer than this many steps (a picture of hundreds of panels helps
    /// nobody).
    #[arg(long, default_value_t = 64)]
    pub max_steps: u32,
    /// The SVG file to write.
    #[arg(long, value_name = "FILE.svg")]
    pub out: PathBuf,
}

/// Arguments of `planner render capture`.
#[derive(Args, Debug, Clone)]
pub struct CaptureRenderArgs {
    /// The graph file.
    #[arg(long, value_name = "FILE")]
    pub graph: PathBuf,
    /// The observed pose: base face, x and y of its centroid (mm), θ (radians).
    #[arg(long, value_name = "BASE,X,Y,THETA", allow_hyphen_values = true)]
    pub pose: PoseArg,
    /// The pose's uncertainty: half-widths in x and y (mm) and θ (radians).
    #[arg(long, value_name = "DX,DY,DTHETA", default_value = "0,0,0")]
    pub uncertainty: Widths,
    /// The configuration to draw (default: the widest capture, as `planner capture`
    /// lists first); one that does not capture the box shows where the box leaves it.
    #[arg(long, value_name = "ID")]
    pub id: Option<u32>,
    /// The SVG file to write.
    #[arg(long, value_name = "FILE.svg")]
    pub out: PathBuf,
}

/// Arguments of `planner render graph`.
#[derive(Args, Debug, Clone)]
pub struct GraphRenderArgs {
    /// The graph file.
    #[arg(long, value_name = "FILE")]
    pub graph: PathBuf,
    /// The SVG file to write.
    #[arg(long, value_name = "FILE.svg")]
    pub out: PathBuf,
}

/// Runs `planner render`.
pub fn run(args: &RenderArgs) -> Result<()> {
    let (svg, out) = match &args.what {
        RenderWhat::Config(a) => {
            let (g, scene) = open(&a.graph)?;
            (
                render::config_svg(&scene, a.id, &record(&g, a.id)?)?,
                &a.out,
            )
        }
        RenderWhat::Ics(a) => {
            let (g, scene) = open(&a.graph)?;
            (
                render::ics_svg(&scene, a.id, &record(&g, a.id)?, usize::from(a.slices))?,
                &a.out,
            )
        }
        RenderWhat::Plan(a) => {
            let (g, scene) = open(&a.graph)?;
            let path = plan_records(&g, a.from, a.to, Some(a.max_steps))?;
            (render::plan_svg(&scene, &path, a.columns)?, &a.out)
        }
        RenderWhat::Capture(a) => {
            let (g, scene) = open(&a.graph)?;
            (capture_picture(&g, &scene, a)?, &a.out)
        }
        RenderWhat::Graph(a) => {
            let g =
                Graph::open(&a.graph).with_context(|| format!("opening {}", a.graph.display()))?;
            (render::graph_svg(&render::GraphSummary::of(&g)), &a.out)
        }
    };
    write_svg(out, &svg)?;
    outln!("wrote {}", out.display());
    Ok(())
}

/// The capture picture of `a` on `g`: the configuration asked for, or the widest capture
/// (none: the library's "no capture" error, exit status 1).
pub fn capture_picture(g: &Graph, scene: &Scene, a: &CaptureRenderArgs) -> Result<String> {
    let w = a.uncertainty;
    let observed = PoseBox::new(a.pose.0, w.dx, w.dy, w.dtheta).context("the pose box")?;
    let index = CaptureIndex::new(g).context("cannot index the graph's configurations")?;
    let (id, margin) = match a.id {
        Some(id) => {
            record(g, id)?;
            let margin = index.box_margin(&observed, id).with_context(|| {
                format!(
                    "configuration {id} rests on another base face than the box's {}",
                    a.pose.0.base_face
                )
            })?;
            (id, margin)
        }
        None => {
            let best = Planner::new(g, &index)
                .captures(&observed)?
                .first()
                .copied()
                .ok_or(QueryError::NoCapture)?;
            (best.id, best.margin)
        }
    };
    Ok(render::capture_svg(
        scene,
        id,
        &record(g, id)?,
        &w.around(a.pose.0),
        margin,
    )?)
}

/// Opens a graph file and rebuilds its scene.
pub fn open(path: &Path) -> Result<(Graph, Scene)> {
    let g = Graph::open(path).with_context(|| format!("opening {}", path.display()))?;
    let scene = Scene::from_meta(g.meta())
        .with_context(|| format!("reading the object of {}", path.display()))?;
    Ok((g, scene))
}

/// Configuration `id` of `g`, or an error naming the valid ids.
pub fn record(g: &Graph, id: u32) -> Result<ConfigRecord> {
    match g.config(id) {
        Some(c) => Ok(*c),
        None => bail!(
            "no configuration {id}: the graph has {} (ids 0..{})",
            g.num_configs(),
            g.num_configs()
        ),
    }
}

/// The shortest plan from `from` to `to` as (id, record) pairs, start first.
pub fn plan_records(
    g: &Graph,
    from: u32,
    to: u32,
    max_steps: Option<u32>,
) -> Result<Vec<(u32, ConfigRecord)>> {
    let plan = Searcher::new(g)
        .plan(from, to, max_steps)
        .with_context(|| format!("no plan from {from} to {to}"))?;
    plan.path
        .iter()
        .map(|&id| Ok((id, record(g, id)?)))
        .collect()
}

/// Writes `svg` to `path`, creating its directory.
pub fn write_svg(path: &Path, svg: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}
