//! The transition graph at a glance: its counts, and bar charts of layers, degrees and
//! components.

use planner_core::graph_file::Graph;

use crate::format::{fixed, nice_step, num, tick_label, ticks};
use crate::svg::Svg;

/// The counts a graph picture shows, computed once from a mapped graph.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphSummary {
    /// Where the object came from.
    pub object: String,
    /// Edge method.
    pub method: String,
    /// Number of configurations.
    pub configs: usize,
    /// Number of edges.
    pub edges: usize,
    /// For each layer (by id): its base face and its number of configurations.
    pub layers: Vec<(u32, usize)>,
    /// Out-degree of every configuration, by id.
    pub out_degree: Vec<usize>,
    /// In-degree of every configuration, by id.
    pub in_degree: Vec<usize>,
    /// Sizes of the strongly connected components, largest first.
    pub scc_sizes: Vec<usize>,
    /// Sizes of the weakly connected components, largest first.
    pub wcc_sizes: Vec<usize>,
}

impl GraphSummary {
    /// Counts everything the picture needs; O(configurations + edges).
    pub fn of(g: &Graph) -> GraphSummary {
        let configs = g.configs();
        let nlayers = configs
            .iter()
            .map(|c| c.layer as usize + 1)
            .max()
            .unwrap_or(0);
        let mut layers = vec![(0u32, 0usize); nlayers];
        for c in configs {
            let l = &mut layers[c.layer as usize];
            l.0 = c.base_face;
            l.1 += 1;
        }
        let n = configs.len() as u32;
        let out_degree = (0..n).map(|i| g.successors(i).len()).collect();
        let in_degree = (0..n).map(|i| g.predecessors(i).len()).collect();
        let sizes = |ids: Vec<u32>| {
            let mut count = std::collections::BTreeMap::<u32, usize>::new();
            for i in ids {
                *count.entry(i).or_default() += 1;
            }
            let mut v: Vec<usize> = count.into_values().collect();
            v.sort_unstable_by(|a, b| b.cmp(a));
            v
        };
        let scc_sizes = sizes((0..n).filter_map(|i| g.scc(i)).collect());
        let wcc_sizes = sizes((0..n).filter_map(|i| g.wcc(i)).collect());
        GraphSummary {
            object: g.meta().object_source.clone(),
            method: g.meta().method.clone(),
            configs: configs.len(),
            edges: g.num_edges(),
            layers,
            out_degree,
            in_degree,
            scc_sizes,
            wcc_sizes,
        }
    }
}

/// Base-face colours of the layer chart (cycled).
const FACE_COLOURS: [&str; 8] = [
    "#0072b2", "#e69f00", "#009e73", "#cc79a7", "#56b4e9", "#d55e00", "#f0e442", "#000000",
];

/// What one bar chart shows.
struct Chart<'a> {
    class: &'a str,
    title: String,
    note: String,
    xlabel: &'a str,
    /// (value, fill) per bar.
    bars: Vec<Bar>,
    /// (bar index, label) of the x ticks.
    xticks: Vec<XTick>,
    /// Values on a log scale (the axis starts at ½, so that bars of 1 show).
    log: bool,
}

fn bar_chart(svg: &mut Svg, area: (f64, f64, f64, f64), c: &Chart) {
    let (x, y, w, h) = area;
    svg.group(&format!("chart {}", c.class), None);
    svg.rect(x, y, w, h, "panel", None);
    svg.text(x + 12.0, y + 22.0, "subtitle", "start", &c.title);
    if !c.note.is_empty() {
        svg.text(x + 12.0, y + 38.0, "small", "start", &c.note);
    }
    let (px, py, pw, ph) = (x + 58.0, y + 50.0, w - 76.0, h - 94.0);
    let vmax = c.bars.iter().map(|b| b.0).fold(0.0, f64::max).max(1.0);
    let floor = 0.5f64.log10();
    let tr = |v: f64| {
        if c.log {
            if v > 0.0 {
                v.log10() - floor
            } else {
                0.0
            }
        } else {
            v
        }
    };
    let (yt, ystep, top) = if c.log {
        let e = vmax.log10().ceil().max(1.0);
        let t: Vec<f64> = (0..=e as i32).map(|k| 10f64.powi(k)).collect();
        (t, 1.0, e - floor)
    } else {
        let (t, s) = ticks(0.0, vmax * 1.05, 5);
        (t, s, vmax * 1.05)
    };
    let sy = |v: f64| py + ph - ph * (tr(v).max(0.0) / top);
    for &v in &yt {
        svg.line((px, sy(v)), (px + pw, sy(v)), "gridline", None);
        svg.text(px - 6.0, sy(v) + 4.0, "small", "end", &tick_label(v, ystep));
    }
    let n = c.bars.len().max(1) as f64;
    let bw = pw / n;
    let inset = if bw > 4.0 { bw * 0.12 } else { 0.0 };
    for (i, (v, fill)) in c.bars.iter().enumerate() {
        if *v <= 0.0 {
            continue;
        }
        let bx = px + bw * i as f64 + inset;
        let top_y = sy(*v);
        svg.tag(
            "rect",
            &[
                ("x", num(bx)),
                ("y", num(top_y)),
                ("width", num((bw - 2.0 * inset).max(0.3))),
                ("height", num((py + ph - top_y).max(0.0))),
                ("class", "bar".to_string()),
                ("fill", fill.clone()),
                ("data-value", num(*v)),
            ],
            true,
        );
    }
    svg.line((px, py + ph), (px + pw, py + ph), "axis", None);
    svg.line((px, py), (px, py + ph), "axis", None);
    for (i, l) in &c.xticks {
        let tx = px + bw * (*i as f64 + 0.5);
        svg.line((tx, py + ph), (tx, py + ph + 4.0), "axis", None);
        svg.text(tx, py + ph + 16.0, "small", "middle", l);
    }
    svg.text(px + pw / 2.0, py + ph + 34.0, "", "middle", c.xlabel);
    svg.close("g");
}

/// A bar of a chart: its value and fill.
type Bar = (f64, String);

/// An x tick of a chart: the bar it stands under and its label.
type XTick = (usize, String);

/// A histogram of `values` in at most about `max_bins` bins of a 1-2-5 width: (bars, tick
/// labels, bin width).
fn histogram(values: &[usize], max_bins: usize, fill: &str) -> (Vec<Bar>, Vec<XTick>, usize) {
    let max = values.iter().copied().max().unwrap_or(0);
    let width = nice_step((max + 1) as f64 / max_bins.max(1) as f64).max(1.0) as usize;
    let bins = max / width + 1;
    let mut counts = vec![0usize; bins];
    for &v in values {
        counts[v / width] += 1;
    }
    let bars = counts
        .iter()
        .map(|&c| (c as f64, fill.to_string()))
        .collect();
    let every = nice_step(bins as f64 / 8.0).max(1.0) as usize;
    let xt = (0..bins)
        .step_by(every)
        .map(|b| (b, (b * width).to_string()))
        .collect();
    (bars, xt, width)
}

/// The first few sizes and how many components of size 1 there are, as a note.
fn sizes_note(sizes: &[usize]) -> String {
    let first: Vec<String> = sizes.iter().take(6).map(usize::to_string).collect();
    let singles = sizes.iter().filter(|&&n| n == 1).count();
    format!(
        "largest: {}{}; {} of a single configuration",
        first.join(", "),
        if sizes.len() > 6 { ", …" } else { "" },
        singles
    )
}

/// The graph at a glance: configurations per layer (coloured by base face), the out- and
/// in-degree distributions, and the sizes of the strongly and weakly connected components.
pub fn graph_svg(s: &GraphSummary) -> String {
    let (w, h) = (1100.0, 1090.0);
    let mut svg = Svg::new(w, h, "transition graph");
    svg.text(
        24.0,
        32.0,
        "title",
        "start",
        "The transition graph at a glance",
    );
    let largest = s.scc_sizes.first().copied().unwrap_or(0);
    let share = if s.configs > 0 {
        100.0 * largest as f64 / s.configs as f64
    } else {
        0.0
    };
    svg.text(
        24.0,
        54.0,
        "subtitle",
        "start",
        &format!(
            "{}: {} configurations in {} layers, {} edges ({})",
            s.object,
            s.configs,
            s.layers.len(),
            s.edges,
            s.method
        ),
    );
    svg.text(
        24.0,
        72.0,
        "subtitle",
        "start",
        &format!(
            "{} strongly connected components, the largest of {} configurations ({}%); {} weakly connected",
            s.scc_sizes.len(),
            largest,
            fixed(share, 1),
            s.wcc_sizes.len()
        ),
    );

    let bars: Vec<Bar> = s
        .layers
        .iter()
        .map(|(f, n)| {
            (
                *n as f64,
                FACE_COLOURS[*f as usize % FACE_COLOURS.len()].to_string(),
            )
        })
        .collect();
    let every = nice_step(s.layers.len() as f64 / 12.0).max(1.0) as usize;
    let xticks = (0..s.layers.len())
        .step_by(every)
        .map(|i| (i, i.to_string()))
        .collect();
    let mut faces: Vec<u32> = s.layers.iter().map(|l| l.0).collect();
    faces.sort_unstable();
    faces.dedup();
    let sizes: Vec<usize> = s.layers.iter().map(|l| l.1).collect();
    let layer_chart = Chart {
        class: "layers",
        title: "Configurations per layer (a layer: one position prototype, all its shifts and extensions)"
            .to_string(),
        note: format!(
            "colour: base face; mean {} per layer, largest {}",
            fixed(
                s.configs as f64 / s.layers.len().max(1) as f64,
                1
            ),
            sizes.iter().max().copied().unwrap_or(0)
        ),
        xlabel: "layer",
        bars,
        xticks,
        log: false,
    };
    bar_chart(&mut svg, (16.0, 86.0, 1068.0, 300.0), &layer_chart);
    let mut lx = 1084.0 - 12.0 - 96.0 * faces.len().min(8) as f64;
    for f in faces.iter().take(8) {
        svg.rect(
            lx,
            98.0,
            11.0,
            11.0,
            "bar",
            Some(FACE_COLOURS[*f as usize % FACE_COLOURS.len()]),
        );
        svg.text(
            lx + 15.0,
            108.0,
            "small",
            "start",
            &format!("base face {f}"),
        );
        lx += 96.0;
    }

    let mean = |v: &[usize]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<usize>() as f64 / v.len() as f64
        }
    };
    for (i, (name, values, fill, xlabel)) in [
        (
            "out-degree",
            &s.out_degree,
            "#0072b2",
            "successors of a configuration",
        ),
        (
            "in-degree",
            &s.in_degree,
            "#009e73",
            "predecessors of a configuration",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let (bars, xticks, bw) = histogram(values, 60, fill);
        let chart = Chart {
            class: name,
            title: format!("{}{} distribution", name[..1].to_uppercase(), &name[1..]),
            note: format!(
                "configurations per bin of {bw}; mean {}, max {}",
                fixed(mean(values), 1),
                values.iter().max().copied().unwrap_or(0)
            ),
            xlabel,
            bars,
            xticks,
            log: false,
        };
        bar_chart(
            &mut svg,
            (16.0 + 542.0 * i as f64, 402.0, 526.0, 320.0),
            &chart,
        );
    }

    for (i, (name, sizes, fill, title)) in [
        (
            "scc",
            &s.scc_sizes,
            "#cc79a7",
            "Strongly connected components",
        ),
        (
            "wcc",
            &s.wcc_sizes,
            "#e69f00",
            "Weakly connected components",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let shown = sizes.len().min(40);
        let bars = sizes[..shown]
            .iter()
            .map(|&n| (n as f64, fill.to_string()))
            .collect();
        // Ranks 1, then every multiple of a round step.
        let every = nice_step(shown as f64 / 8.0).max(1.0) as usize;
        let xticks = (0..shown)
            .filter(|k| *k == 0 || (k + 1) % every == 0)
            .map(|k| (k, (k + 1).to_string()))
            .collect();
        let chart = Chart {
            class: name,
            title: format!("{title}: {} (the {} largest)", sizes.len(), shown),
            note: sizes_note(sizes),
            xlabel: "rank (configurations, log scale)",
            bars,
            xticks,
            log: true,
        };
        bar_chart(
            &mut svg,
            (16.0 + 542.0 * i as f64, 738.0, 526.0, 336.0),
            &chart,
        );
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bins_are_nice() {
        let (bars, _, width) = histogram(&[0, 1, 2, 150], 60, "#000000");
        assert_eq!(width, 5);
        assert_eq!(bars.len(), 31);
        assert_eq!(bars[0].0, 3.0);
        assert_eq!(bars[30].0, 1.0);
    }
}
