//! `planner build`, `planner export` and `planner plan`: the offline half of the CLI.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};

use cli_contract::exit::{Exit, Failure};
use cli_contract::outln;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use planner_core::budget::{available_memory, human_bytes};
use planner_core::graph_file::{
    write_graph_with_progress, Graph, GraphData, OpenOptions, WriteOptions, DEFAULT_LABEL_BUDGET,
};
use planner_core::grasp::Limits;
use planner_core::labels::LabelsSkipped;
use planner_core::mesh::Polyhedron;
use planner_core::pipeline::{build_within, BuildLimits, EdgeMethod, Progress};
use planner_core::search::Searcher;
use planner_core::Gripper;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Edge construction method on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Method {
    /// Output-sensitive 3D dominance per pair of layers (§3.2).
    Dominance,
    /// Every ordered pair tested directly (the reference).
    Brute,
}

/// Arguments of `planner build`.
#[derive(Args, Debug)]
pub struct BuildArgs {
    /// Object mesh (OBJ, STL or OFF). Default: the bundled 35 mm regular tetrahedron.
    #[arg(long)]
    pub object: Option<PathBuf>,
    /// Gripper description (TOML). Default: the bundled 5x5 gripper.
    #[arg(long)]
    pub gripper: Option<PathBuf>,
    /// How to find the edges.
    #[arg(long, value_enum, default_value = "dominance")]
    pub method: Method,
    /// The graph file to write (atomically: an existing file is replaced only on success).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the summary as JSON on stdout instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write no distance labels: a smaller file and a much faster build, but every plan
    /// is then a search, tens of times slower (figures: docs/performance.md).
    #[arg(long)]
    pub no_labels: bool,
    /// Most MiB the distance labels may take; past it the file gets none (never part).
    /// 0 is the same as --no-labels.
    #[arg(long, value_name = "MIB", default_value_t = DEFAULT_LABEL_BUDGET >> 20)]
    pub label_budget_mib: u64,
    /// Most memory the build may use, e.g. `4G`, `512M` (default: what the machine has
    /// available, within any `ulimit -v`). A build estimated to need more is refused
    /// before it starts, with the estimate.
    #[arg(long, value_name = "SIZE", value_parser = parse_size)]
    pub max_memory: Option<u64>,
}

/// A size on the command line: bytes, or a number with K, M, G or T (powers of 1024).
fn parse_size(s: &str) -> std::result::Result<u64, String> {
    let t = s.trim();
    let (num, unit) = match t.find(|c: char| c.is_ascii_alphabetic()) {
        Some(i) => t.split_at(i),
        None => (t, ""),
    };
    let scale: u64 = match unit
        .to_ascii_uppercase()
        .trim_end_matches("IB")
        .trim_end_matches('B')
    {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("`{s}`: the unit must be K, M, G or T")),
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a size (e.g. 4G, 512M)"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("`{s}` must be a positive size"));
    }
    Ok((v * scale as f64).min(u64::MAX as f64) as u64)
}

/// Load the object and gripper named on the command line, or the bundled defaults.
pub fn load_inputs(
    object: Option<&Path>,
    gripper: Option<&Path>,
) -> Result<(Polyhedron, String, Gripper, String)> {
    let (poly, osrc) = match object {
        Some(p) => (Polyhedron::load(p)?, p.display().to_string()),
        None => (Polyhedron::bundled(), "bundled tetrahedron".to_string()),
    };
    let (grip, gsrc) = match gripper {
        Some(p) => (Gripper::load(p)?, p.display().to_string()),
        None => (Gripper::bundled(), "bundled 5x5 gripper".to_string()),
    };
    Ok((poly, osrc, grip, gsrc))
}

/// Progress bars that appear only once a stage has run for a second.
struct Bars {
    bar: Mutex<Option<(ProgressBar, Instant)>>,
}

impl Progress for Bars {
    fn start(&self, stage: &str, total: u64) {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{msg:>20} [{bar:40}] {pos}/{len} ({eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_message(stage.to_string());
        if let Ok(mut b) = self.bar.lock() {
            *b = Some((bar, Instant::now()));
        }
    }

    fn advance(&self, n: u64) {
        if let Ok(b) = self.bar.lock() {
            if let Some((bar, start)) = b.as_ref() {
                if bar.is_hidden() && start.elapsed() > Duration::from_secs(1) {
                    bar.set_draw_target(ProgressDrawTarget::stderr());
                }
                bar.inc(n);
            }
        }
    }

    fn set_total(&self, total: u64) {
        if let Ok(b) = self.bar.lock() {
            if let Some((bar, _)) = b.as_ref() {
                bar.set_length(total);
            }
        }
    }

    fn finish(&self) {
        if let Ok(mut b) = self.bar.lock() {
            if let Some((bar, _)) = b.take() {
                bar.finish_and_clear();
            }
        }
    }

    fn note(&self, message: &str) {
        cli_contract::errln!("{message}");
    }
}

/// Ends the process on SIGINT or SIGTERM after removing the temporary file of a graph
/// being written (the process exits without unwinding, so no `Drop` would).
pub fn remove_temp_files_on_signal() -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .context("cannot install signal handlers")?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                planner_core::graph_file::remove_temp_files();
                std::process::exit(128 + sig);
            }
        })
        .context("cannot start the signal thread")?;
    Ok(())
}

/// `planner build`.
pub fn run_build(args: &BuildArgs) -> Result<()> {
    remove_temp_files_on_signal()?;
    let (poly, osrc, grip, gsrc) = load_inputs(args.object.as_deref(), args.gripper.as_deref())?;
    let method = match args.method {
        Method::Dominance => EdgeMethod::Dominance,
        Method::Brute => EdgeMethod::Brute,
    };
    let bars = Bars {
        bar: Mutex::new(None),
    };
    let label_bytes = if args.no_labels {
        0
    } else {
        args.label_budget_mib.saturating_mul(1 << 20)
    };
    let limits = BuildLimits {
        enumeration: Limits::DEFAULT,
        max_bytes: args.max_memory.or_else(available_memory),
        label_bytes,
    };
    let built = build_within(&poly, &grip, (&osrc, &gsrc), method, &limits, &bars)
        .map_err(|e| Failure::new(Exit::BadInput, "too_large", e))?;
    let start = Instant::now();
    let data = GraphData {
        meta: &built.meta,
        configs: &built.enumeration.configs,
        edges: &built.edges,
    };
    let opts = WriteOptions {
        label_budget_bytes: label_bytes,
        ..WriteOptions::default()
    };
    let summary = write_graph_with_progress(&args.out, &data, &opts, &bars)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let write_seconds = start.elapsed().as_secs_f64();
    // What the report needs of the build, so that its memory is given back before the
    // file is read for the search's cost below.
    let (stats, num_edges, edge_seconds, estimate) = (
        built.stats().clone(),
        built.edges.len(),
        built.edge_seconds,
        built.estimate,
    );
    drop(built);
    let s = &stats;
    // Without labels every plan is a search: what one costs on this very graph.
    let search_plan = summary
        .labels_skipped
        .is_some()
        .then(|| search_cost(&args.out))
        .flatten();
    if args.json {
        let out = json!({
            "object": osrc, "gripper": gsrc, "method": method.name(),
            "base_faces": s.base_faces, "face_triples": s.face_triples, "layers": s.layers,
            "prototypes": s.prototypes, "below_plate": s.below_plate, "configurations": s.configurations,
            "edges": num_edges, "sccs": summary.num_sccs, "largest_scc": summary.largest_scc,
            "wccs": summary.num_wccs, "bytes": summary.bytes,
            "label_entries": summary.label_entries, "label_bytes": summary.label_bytes,
            "labels_skipped": summary.labels_skipped.as_ref().map(|w| w.to_string()),
            "search_plan_us": search_plan.map(|d| d.as_secs_f64() * 1e6),
            "seconds": { "prototypes": s.prototype_seconds, "ics": s.ics_seconds, "shifts": s.shift_seconds,
                         "edges": edge_seconds, "labels": summary.label_millis as f64 / 1e3,
                         "write": write_seconds },
            "estimate": estimate,
            "out": args.out.display().to_string(),
        });
        cli_contract::out::json(out);
        return Ok(());
    }
    if s.configurations == 0 {
        let why = if s.face_triples == 0 {
            "no three faces that look up balance it on any base face (a cube or a prism has \
             vertical sides)"
                .to_string()
        } else if s.layers == 0 {
            format!(
                "no three pin cells of the {}x{} grid reach three such faces (the object, {:.3} \
                 across, against a pitch of {})",
                grip.grid[0],
                grip.grid[1],
                poly.size(),
                grip.pitch
            )
        } else {
            "no extensions hold it within the jaw and extension ranges without a pin reaching \
             into the bottom plate"
                .to_string()
        };
        outln!("No immobilizing configuration of {osrc}: {why}. Writing an empty graph.");
    }
    let ms = |x: f64| format!("{:>9.1} ms", x * 1e3);
    outln!(
        "object   {osrc}: {} faces, size {:.3}",
        poly.faces().len(),
        poly.size()
    );
    outln!(
        "gripper  {gsrc}: {}x{} pins, pitch {}",
        grip.grid[0],
        grip.grid[1],
        grip.pitch
    );
    outln!("stage                        count      time");
    outln!("base faces              {:>10}", s.base_faces);
    outln!("face triples            {:>10}", s.face_triples);
    outln!(
        "prototypes (positions)  {:>10} {}",
        s.layers,
        ms(s.prototype_seconds)
    );
    outln!(
        "prototypes (+extension) {:>10}   (configurations before shifts)",
        s.prototypes
    );
    outln!(
        "below the plate         {:>10}   (configurations dropped: a tip centre below pin_radius)",
        s.below_plate
    );
    outln!(
        "critical jaw δ*         {:>10} {}",
        s.prototypes,
        ms(s.ics_seconds)
    );
    outln!(
        "estimate                {:>10}   about {} edges, {} of memory (limit {})",
        estimate.configurations,
        estimate.edges,
        human_bytes(estimate.bytes),
        limits.max_bytes.map_or("none".to_string(), human_bytes)
    );
    outln!(
        "configurations (shifts) {:>10} {}",
        s.configurations,
        ms(s.shift_seconds)
    );
    outln!(
        "edges ({:<9})       {:>10} {}",
        method.name(),
        num_edges,
        ms(edge_seconds)
    );
    outln!(
        "components              {:>10}   strongly connected; largest {} configurations; {} weakly connected",
        summary.num_sccs, summary.largest_scc, summary.num_wccs
    );
    match &summary.labels_skipped {
        None => outln!(
            "distance labels         {:>10} {}   {:.1} entries a configuration, {} bytes",
            summary.label_entries,
            ms(summary.label_millis as f64 / 1e3),
            summary.label_entries as f64 / (s.configurations.max(1) as f64),
            summary.label_bytes
        ),
        Some(why) => outln!(
            "distance labels         {:>10} {}   none: {why}; plans will be searched{}{}",
            0,
            ms(summary.label_millis as f64 / 1e3),
            search_plan.map_or(String::new(), |d| format!(
                ": {} a plan here (the median of {SEARCH_SAMPLES} sampled pairs that have \
                 one), where labels answer in microseconds",
                super::format::duration(d)
            )),
            match why {
                LabelsSkipped::OverBudget { .. } =>
                    "; a larger --label-budget-mib keeps them".to_string(),
                LabelsSkipped::OverEstimate { .. } => format!(
                    "; --label-budget-mib {} would likely keep them",
                    why.budget_to_keep_mib().unwrap_or(0)
                ),
                _ => String::new(),
            }
        ),
    }
    outln!(
        "graph file              {:>10} {}   {} bytes -> {}",
        "",
        ms(write_seconds),
        summary.bytes,
        args.out.display()
    );
    Ok(())
}

/// Pairs with a plan that [`search_cost`] times.
const SEARCH_SAMPLES: usize = 32;

/// The longest [`search_cost`] looks for them (a 20x20 grid's 32 take about 1 s).
const SEARCH_PROBE_TIME: Duration = Duration::from_secs(3);

/// The median time of a plan by search on the graph file at `path`, over pairs drawn with
/// a fixed seed among those that have a plan, each timed on its second run (the first
/// brings the file's pages in). `None` when the file cannot be read back or no pair drawn
/// within the time allowed has a plan.
fn search_cost(path: &Path) -> Option<Duration> {
    let opts = OpenOptions {
        verify_checksums: false,
        verify_consistency: false,
    };
    let graph = Graph::open_with(path, &opts).ok()?;
    let n = graph.num_configs() as u64;
    if n == 0 {
        return None;
    }
    let mut searcher = Searcher::new(&graph);
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut draw = move || {
        // xorshift64: any fixed, well-spread sequence will do.
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n) as u32
    };
    let mut times = Vec::with_capacity(SEARCH_SAMPLES);
    // Most pairs of a large grid have no plan (the index refutes most of those at once,
    // the search the rest); give up on a graph where almost none has one, and after
    // `SEARCH_PROBE_TIME` whatever the graph.
    let deadline = Instant::now() + SEARCH_PROBE_TIME;
    for _ in 0..SEARCH_SAMPLES * 1000 {
        if times.len() == SEARCH_SAMPLES || Instant::now() > deadline {
            break;
        }
        let (a, b) = (draw(), draw());
        if searcher.check_reachable(a, b).is_err() || searcher.plan(a, b, None).is_err() {
            continue;
        }
        let t = Instant::now();
        let planned = searcher.plan(a, b, None).is_ok();
        let took = t.elapsed();
        if planned {
            times.push(took);
        }
    }
    times.sort();
    times.get(times.len() / 2).copied()
}

/// Arguments of `planner export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The graph file.
    #[arg(long)]
    pub graph: PathBuf,
    /// Directory for configurations.json and edges.csv (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// `planner export`.
pub fn run_export(args: &ExportArgs) -> Result<()> {
    let graph = Graph::open(&args.graph)?;
    planner_core::export::export(&graph, &args.out)?;
    outln!(
        "wrote {} configurations and {} edges to {}",
        graph.num_configs(),
        graph.num_edges(),
        args.out.display()
    );
    Ok(())
}
