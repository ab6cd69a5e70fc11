//! `planner query`: ask a running server for a plan (or for server facts).
//!
//! ```text
//! planner query --from ID --to ID [--max-steps N] [--service NAME] [--json]
//! planner query --from ID --goal-pose BASE,X,Y,THETA ...
//! planner query --info | --reload | --describe ID ...
//! ```

use cli_contract::outln;
use std::str::FromStr;
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Args;
use cli_contract::doc::{graph_hash, Configuration};
use schemas::ipc::{Goal, PlanStep, Pose};

use planner_server::client::{PlannerClient, ServerInfo};
use planner_server::transport::DEFAULT_SERVICE;

/// A pose on the command line: `BASE,X,Y,THETA`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseArg(pub Pose);

impl FromStr for PoseArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let [base, x, y, theta] = parts.as_slice() else {
            return Err(format!("expected BASE,X,Y,THETA, got `{s}`"));
        };
        let num = |name: &str, v: &str| -> Result<f64, String> {
            let f: f64 = v
                .parse()
                .map_err(|_| format!("{name} `{v}` is not a number"))?;
            if f.is_finite() {
                Ok(f)
            } else {
                Err(format!("{name} must be finite"))
            }
        };
        Ok(PoseArg(Pose {
            base_face: base
                .parse()
                .map_err(|_| format!("BASE `{base}` is not a face number"))?,
            x: num("X", x)?,
            y: num("Y", y)?,
            theta: num("THETA", theta)?,
        }))
    }
}

/// Arguments of `planner query`.
#[derive(Args, Debug, Clone)]
pub struct QueryArgs {
    /// Start configuration id.
    #[arg(long, value_name = "ID", required_unless_present_any = ["info", "reload", "describe"])]
    pub from: Option<u32>,
    /// Goal configuration id.
    #[arg(long, value_name = "ID", conflicts_with = "goal_pose")]
    pub to: Option<u32>,
    /// Goal pose instead of an id: the configuration nearest to it on that base face.
    #[arg(long, value_name = "BASE,X,Y,THETA", allow_hyphen_values = true)]
    pub goal_pose: Option<PoseArg>,
    /// Largest acceptable number of steps (default: no limit).
    #[arg(long, value_name = "N")]
    pub max_steps: Option<u32>,
    /// Print the server's facts (graph hash, sizes, version, graph path) instead.
    #[arg(long, conflicts_with_all = ["from", "to", "goal_pose", "reload", "describe"])]
    pub info: bool,
    /// Ask the server to reopen its graph file.
    #[arg(long, conflicts_with_all = ["from", "to", "goal_pose", "describe"])]
    pub reload: bool,
    /// Print one configuration instead.
    #[arg(long, value_name = "ID", conflicts_with_all = ["from", "to", "goal_pose"])]
    pub describe: Option<u32>,
    /// The iceoryx2 service name of the server.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_SERVICE)]
    pub service: String,
    /// Timeout for connecting and for the reply, in milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 2000)]
    pub timeout_ms: u64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn info_json(i: &ServerInfo) -> serde_json::Value {
    serde_json::json!({
        "status": "ok",
        "graph_hash": graph_hash(i.graph_hash),
        "configurations": i.num_configs,
        "edges": i.num_edges,
        "server_version": format!("{}.{}.{}", i.server_version.0, i.server_version.1, i.server_version.2),
        "protocol_version": i.protocol_version,
        "graph_path": i.graph_path.as_ref().map(|p| p.display().to_string()),
    })
}

fn info_text(i: &ServerInfo) -> String {
    format!(
        "graph {:016x}: {} configurations, {} edges\nfile: {}\nserver {}.{}.{}, protocol {}",
        i.graph_hash,
        i.num_configs,
        i.num_edges,
        i.graph_path
            .as_ref()
            .map_or("(not reported)".to_string(), |p| p.display().to_string()),
        i.server_version.0,
        i.server_version.1,
        i.server_version.2,
        i.protocol_version
    )
}

fn step_line(s: &PlanStep) -> String {
    let pins: Vec<String> = s
        .pins
        .iter()
        .zip(s.faces)
        .map(|(p, f)| format!("f{f}@({},{})k{}", p[0], p[1], p[2]))
        .collect();
    format!(
        "{:>8}  base {:>2}  pins {}  jaw {:.4} mm (usable {:.4})  pose x {:.4} y {:.4} mm, theta {:.6} rad",
        s.id,
        s.base_face,
        pins.join(" "),
        s.jaw,
        s.jaw_usable,
        s.x,
        s.y,
        planner_core::pose::wrap_angle(s.theta)
    )
}

/// Runs `planner query`.
pub fn run(args: QueryArgs) -> anyhow::Result<()> {
    planner_server::transport::quiet_ipc_logs();
    let timeout = Duration::from_millis(args.timeout_ms);
    let mut client = PlannerClient::connect(&args.service, timeout)?;

    if args.info || args.reload {
        let info = if args.info {
            client.info()
        } else {
            client.reload()
        }?;
        if args.json {
            cli_contract::out::json(info_json(&info));
        } else {
            if args.reload {
                outln!("reloaded");
            }
            outln!("{}", info_text(&info));
        }
        return Ok(());
    }
    if let Some(id) = args.describe {
        let step = client.describe(id)?;
        if args.json {
            cli_contract::out::json(serde_json::json!({
                "status": "ok",
                "configuration": Configuration::of_step(&step),
            }));
        } else {
            outln!("{}", step_line(&step));
        }
        return Ok(());
    }

    let start = args.from.context("--from is required")?;
    let goal = match (args.to, args.goal_pose) {
        (Some(id), None) => Goal::Config(id),
        (None, Some(PoseArg(pose))) => Goal::Pose(pose),
        _ => bail!("give the goal as --to ID or as --goal-pose BASE,X,Y,THETA"),
    };
    let plan = client.plan(start, goal, args.max_steps)?;
    if args.json {
        let configurations: Vec<Configuration> =
            plan.configs.iter().map(Configuration::of_step).collect();
        cli_contract::out::json(serde_json::json!({
            "status": "ok",
            "from": start,
            "to": plan.configs.last().map(|s| s.id),
            "steps": plan.num_steps(),
            "path": plan.path(),
            "graph_hash": graph_hash(plan.graph_hash),
            "configurations": configurations,
        }));
    } else {
        outln!(
            "plan {} -> {}: {} steps",
            start,
            plan.configs.last().map_or(start, |s| s.id),
            plan.num_steps()
        );
        for s in &plan.configs {
            outln!("{}", step_line(s));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_argument_parses_and_refuses_garbage() {
        let p: PoseArg = "2, 1.5,-3,0.25".parse().expect("valid");
        assert_eq!(p.0.base_face, 2);
        assert_eq!(p.0.y, -3.0);
        assert!("1,2,3".parse::<PoseArg>().is_err());
        assert!("x,1,2,3".parse::<PoseArg>().is_err());
        assert!("1,nan,2,3".parse::<PoseArg>().is_err());
        assert!("1,inf,2,3".parse::<PoseArg>().is_err());
    }
}
