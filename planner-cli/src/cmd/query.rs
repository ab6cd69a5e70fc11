//! `planner query`: ask a running server for a plan (or for server facts).
//!
//! ```text
//! planner query (--from ID | --from-pose B,X,Y,T [--uncertainty DX,DY,DT])
//!               (--to ID | --goal-pose B,X,Y,T [--goal-tolerance DX,DY,DT])
//!               [--max-steps N] [--robust] [--service NAME] [--json]
//! planner query --capture --from-pose B,X,Y,T [--uncertainty DX,DY,DT] ...
//! planner query --info | --reload | --describe ID ...
//! ```

use cli_contract::outln;
use std::time::Duration;

use anyhow::bail;
use clap::Args;
use cli_contract::doc::{graph_hash, Configuration};
use schemas::ipc::{PlanStep, Start};

use super::question::{answer_doc, QuestionArgs};

use planner_server::client::{PlannerClient, ServerInfo};
use planner_server::transport::DEFAULT_SERVICE;

/// Arguments of `planner query`.
#[derive(Args, Debug, Clone)]
pub struct QueryArgs {
    /// The plan to ask for (the default request).
    #[command(flatten)]
    pub question: QuestionArgs,
    /// Ask for the configurations that capture the observed pose (--from-pose,
    /// --uncertainty) instead of a plan.
    #[arg(long, requires = "from_pose", conflicts_with_all = ["to", "goal_pose", "robust"])]
    pub capture: bool,
    /// Print the server's facts (graph hash, sizes, version, graph path) instead.
    #[arg(long, conflicts_with_all = ["from", "from_pose", "to", "goal_pose", "reload", "describe"])]
    pub info: bool,
    /// Ask the server to reopen its graph file.
    #[arg(long, conflicts_with_all = ["from", "from_pose", "to", "goal_pose", "describe"])]
    pub reload: bool,
    /// Print one configuration instead.
    #[arg(long, value_name = "ID", conflicts_with_all = ["from", "from_pose", "to", "goal_pose"])]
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

    if args.capture {
        let start = args.question.start()?;
        let Start::Observed(observed) = start else {
            bail!("--capture needs the observed pose: --from-pose BASE,X,Y,THETA");
        };
        let reply = client.captures(observed)?;
        if args.json {
            let entries: Vec<_> = reply
                .configs
                .iter()
                .map(|s| serde_json::json!({"id": s.id, "margin": s.margin}))
                .collect();
            let mut doc = serde_json::Map::new();
            doc.insert("status".into(), "ok".into());
            args.question.echo(&mut doc);
            doc.insert("captures".into(), entries.into());
            doc.insert("graph_hash".into(), graph_hash(reply.graph_hash).into());
            cli_contract::out::json(serde_json::Value::Object(doc));
        } else if reply.configs.is_empty() {
            outln!("no configuration captures this pose box");
        } else {
            for s in &reply.configs {
                outln!("{}  margin {:.4} mm", step_line(s), s.margin);
            }
        }
        return Ok(());
    }
    let (start, goal) = args.question.wire()?;
    let plan = client.plan_from(start, goal, args.question.max_steps, args.question.robust)?;
    let configurations: Vec<Configuration> =
        plan.configs.iter().map(Configuration::of_step).collect();
    let margins: Vec<f64> = plan.configs.iter().map(|s| s.margin).collect();
    if args.json {
        cli_contract::out::json(answer_doc(
            &args.question,
            &configurations,
            &margins,
            plan.graph_hash,
        ));
    } else {
        outln!(
            "plan {} -> {}: {} steps",
            plan.configs.first().map_or(0, |s| s.id),
            plan.configs.last().map_or(0, |s| s.id),
            plan.num_steps()
        );
        for s in &plan.configs {
            outln!(
                "{}  margin {}",
                step_line(s),
                super::plan::margin_text(s.margin)
            );
        }
    }
    Ok(())
}
