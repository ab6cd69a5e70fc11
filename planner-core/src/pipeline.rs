//! The offline pipeline: enumerate, compute δ*, build the edges, and hand the result to the
//! graph file writer.

use crate::budget::{estimate, human_bytes, Estimate};
use crate::budget::{BASE_BYTES, BYTES_PER_CONFIGURATION};
use crate::dominance::{brute_force_edges, dominance_edges, edge_sites};
use crate::graph_file::{GraphMeta, ObjectMeta};
use crate::grasp::survey::{survey, Survey, SURVEY_SAMPLE};
use crate::grasp::{
    check_limits, prototypes, reach, EnumStats, Enumeration, Limits, Prototypes, TooLarge,
};
use crate::mesh::Polyhedron;
use crate::Gripper;
use std::time::Instant;

/// How the edges are found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeMethod {
    /// 3D dominance per pair of layers (§3.2).
    Dominance,
    /// Every ordered pair tested: the reference.
    Brute,
}

impl EdgeMethod {
    /// The name stored in the graph file and accepted on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EdgeMethod::Dominance => "dominance",
            EdgeMethod::Brute => "brute",
        }
    }
}

pub use crate::progress::{Progress, Quiet};

/// What a build may take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildLimits {
    /// The enumeration's own limits.
    pub enumeration: Limits,
    /// Most bytes of peak memory (`None`: no limit).
    pub max_bytes: Option<u64>,
    /// Bytes the distance labels may take (counted into the estimate).
    pub label_bytes: u64,
}

impl BuildLimits {
    /// No limits, no labels counted.
    pub const NONE: BuildLimits = BuildLimits {
        enumeration: Limits::NONE,
        max_bytes: None,
        label_bytes: 0,
    };
}

/// Why a build was refused before its costly part.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The enumeration alone would take too long.
    #[error(transparent)]
    TooLarge(#[from] TooLarge),
    /// The configurations alone, as a survey of the prototype search estimates them
    /// before the search starts, would not fit in the memory allowed.
    #[error(
        "the build would need about {} configurations ({} prototypes on {} layers, \
         from {:.3e} candidate face triples: about {:.0} s of search here), at least {} of \
         memory before its edges, but may use {}: simplify the mesh (fewer faces), use a \
         smaller gripper (grid or extension range), or raise the limit (--max-memory)",
        survey.configurations, survey.prototypes, survey.layers, survey.candidates as f64,
        survey.seconds, human_bytes(*bytes), human_bytes(*max_bytes)
    )]
    SurveyOverMemory {
        /// What the survey found.
        survey: Survey,
        /// The least memory the build would take.
        bytes: u64,
        /// The limit.
        max_bytes: u64,
    },
    /// The graph would not fit in the memory allowed.
    #[error(
        "the build would need {estimate} but may use {}: simplify the mesh, use a smaller \
         gripper (grid or extension range), {}or raise the limit (--max-memory)",
        human_bytes(*max_bytes),
        if *with_labels { "build without distance labels (--no-labels), " } else { "" }
    )]
    OverMemory {
        /// What the build would take.
        estimate: Estimate,
        /// The limit.
        max_bytes: u64,
        /// Whether the estimate counts distance labels (advice to leave them out is only
        /// given when it does).
        with_labels: bool,
    },
}

/// A built graph, ready to be written.
pub struct Built {
    /// The configurations and their layers.
    pub enumeration: Enumeration,
    /// Edges, sorted, without duplicates.
    pub edges: Vec<(u32, u32)>,
    /// Metadata for the graph file.
    pub meta: GraphMeta,
    /// Seconds spent on the edges.
    pub edge_seconds: f64,
    /// What the build was expected to take, before it placed the configurations.
    pub estimate: Estimate,
}

impl Built {
    /// The enumeration's counts and timings.
    pub fn stats(&self) -> &EnumStats {
        &self.enumeration.stats
    }
}

/// Enumerate the configurations of `poly` on `gripper` and build the transition graph,
/// without limits.
pub fn build(
    poly: &Polyhedron,
    gripper: &Gripper,
    sources: (&str, &str),
    method: EdgeMethod,
    progress: &dyn Progress,
) -> Built {
    let protos = prototypes(poly, gripper, progress);
    let estimate = estimate(&protos, gripper, 0);
    finish(poly, gripper, sources, method, protos, estimate, progress)
}

/// Enumerate the configurations of `poly` on `gripper` and build the transition graph,
/// refusing before the costly part when it would pass `limits`.
pub fn build_within(
    poly: &Polyhedron,
    gripper: &Gripper,
    sources: (&str, &str),
    method: EdgeMethod,
    limits: &BuildLimits,
    progress: &dyn Progress,
) -> Result<Built, BuildError> {
    check_limits(poly, &limits.enumeration)?;
    survey_within(poly, gripper, limits, progress)?;
    let protos = prototypes(poly, gripper, progress);
    let estimate = estimate(&protos, gripper, limits.label_bytes);
    if let Some(max_bytes) = limits.max_bytes {
        if estimate.bytes > max_bytes {
            return Err(BuildError::OverMemory {
                estimate,
                max_bytes,
                with_labels: limits.label_bytes > 0,
            });
        }
    }
    Ok(finish(
        poly, gripper, sources, method, protos, estimate, progress,
    ))
}

/// Before a prototype search too large to be cheap, estimates what it will find from a
/// sample; refuses when the configurations alone would pass the memory limit, and tells
/// `progress` how long the search will take when that is more than a few seconds.
fn survey_within(
    poly: &Polyhedron,
    gripper: &Gripper,
    limits: &BuildLimits,
    progress: &dyn Progress,
) -> Result<(), BuildError> {
    let candidates = reach::candidate_triples(&reach::pin_faces(poly));
    if candidates <= SURVEY_SAMPLE as u128 {
        // At most a fraction of a second of search: the estimate after it decides.
        return Ok(());
    }
    let survey = survey(poly, gripper);
    let bytes = BASE_BYTES
        .saturating_add(survey.enumeration_bytes())
        .saturating_add(
            survey
                .configurations
                .saturating_mul(BYTES_PER_CONFIGURATION),
        );
    if let Some(max_bytes) = limits.max_bytes {
        if bytes > max_bytes {
            return Err(BuildError::SurveyOverMemory {
                survey,
                bytes,
                max_bytes,
            });
        }
    }
    if survey.seconds > 5.0 {
        progress.note(&format!(
            "searching {:.3e} candidate face triples for about {} prototypes (about {} \
             configurations): about {:.0} s here",
            survey.candidates as f64, survey.prototypes, survey.configurations, survey.seconds
        ));
    }
    Ok(())
}

fn meta(
    poly: &Polyhedron,
    gripper: &Gripper,
    sources: (&str, &str),
    method: EdgeMethod,
    layers: usize,
) -> GraphMeta {
    GraphMeta {
        object: ObjectMeta::of(poly),
        gripper: gripper.clone(),
        object_source: sources.0.to_string(),
        gripper_source: sources.1.to_string(),
        method: method.name().to_string(),
        layers: layers as u32,
    }
}

/// Places the prototypes, finds the edges and describes the result.
fn finish(
    poly: &Polyhedron,
    gripper: &Gripper,
    sources: (&str, &str),
    method: EdgeMethod,
    protos: Prototypes,
    estimate: Estimate,
    progress: &dyn Progress,
) -> Built {
    let enumeration = protos.place(gripper, progress);
    let start = Instant::now();
    let sites = edge_sites(&enumeration, gripper);
    let edges = match method {
        EdgeMethod::Dominance => {
            progress.start("edges (dominance)", enumeration.layers.len() as u64);
            dominance_edges(&enumeration, &sites, &|n| progress.advance(n))
        }
        EdgeMethod::Brute => {
            progress.start("edges (brute force)", sites.len() as u64);
            brute_force_edges(&sites, &|n| progress.advance(n))
        }
    };
    progress.finish();
    let edge_seconds = start.elapsed().as_secs_f64();
    let meta = meta(poly, gripper, sources, method, enumeration.layers.len());
    Built {
        enumeration,
        edges,
        meta,
        edge_seconds,
        estimate,
    }
}
