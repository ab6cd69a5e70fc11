//! What `planner plan` (in process) and `planner query` (of a server) ask alike: the start
//! (an id, or an observed pose with its uncertainty), the goal (an id, the configuration
//! nearest a pose, or a region), the step limit and robustness; and the one JSON shape of
//! their answers.

use std::str::FromStr;

use anyhow::{bail, Result};
use clap::Args;
use cli_contract::doc::{graph_hash, Configuration, PoseDoc};
use schemas::ipc::{Goal, Pose, PoseBox, Start};
use serde_json::{json, Value};

/// A pose on the command line: `BASE,X,Y,THETA` (lengths in the mesh's units, mm for the
/// shipped files; θ in radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseArg(pub Pose);

impl FromStr for PoseArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let [base, x, y, theta] = parts.as_slice() else {
            return Err(format!("expected BASE,X,Y,THETA, got `{s}`"));
        };
        Ok(PoseArg(Pose {
            base_face: base
                .parse()
                .map_err(|_| format!("BASE `{base}` is not a face number"))?,
            x: number("X", x)?,
            y: number("Y", y)?,
            theta: number("THETA", theta)?,
        }))
    }
}

/// Half-widths on the command line: `DX,DY,DTHETA` (lengths, radians), each >= 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Widths {
    /// Half-width in x.
    pub dx: f64,
    /// Half-width in y.
    pub dy: f64,
    /// Half-width in θ.
    pub dtheta: f64,
}

impl FromStr for Widths {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let [dx, dy, dtheta] = parts.as_slice() else {
            return Err(format!("expected DX,DY,DTHETA, got `{s}`"));
        };
        let w = Widths {
            dx: number("DX", dx)?,
            dy: number("DY", dy)?,
            dtheta: number("DTHETA", dtheta)?,
        };
        if w.dx < 0.0 || w.dy < 0.0 || w.dtheta < 0.0 {
            return Err(format!("`{s}`: half-widths cannot be negative"));
        }
        if w.dtheta > std::f64::consts::PI {
            return Err(format!(
                "`{s}`: DTHETA above π (every orientation) makes no sense"
            ));
        }
        Ok(w)
    }
}

impl Widths {
    fn around(self, pose: Pose) -> PoseBox {
        PoseBox {
            pose,
            dx: self.dx,
            dy: self.dy,
            dtheta: self.dtheta,
        }
    }

    fn doc(self) -> Value {
        json!({"x": self.dx, "y": self.dy, "theta": self.dtheta})
    }
}

fn number(name: &str, v: &str) -> Result<f64, String> {
    let f: f64 = v
        .parse()
        .map_err(|_| format!("{name} `{v}` is not a number"))?;
    if f.is_finite() {
        Ok(f)
    } else {
        Err(format!("{name} must be finite"))
    }
}

/// The start, goal and manner of a plan question.
#[derive(Args, Debug, Clone)]
pub struct QuestionArgs {
    /// Start configuration id.
    #[arg(long, value_name = "ID", conflicts_with = "from_pose")]
    pub from: Option<u32>,
    /// Start from an observed pose instead, no pin set: the plan begins with the capture
    /// by a configuration whose inescapable region holds the whole uncertainty box.
    #[arg(long, value_name = "BASE,X,Y,THETA", allow_hyphen_values = true)]
    pub from_pose: Option<PoseArg>,
    /// The observed pose's uncertainty: half-widths in x and y (mm) and θ (radians).
    #[arg(
        long,
        value_name = "DX,DY,DTHETA",
        requires = "from_pose",
        default_value = "0,0,0"
    )]
    pub uncertainty: Widths,
    /// Goal configuration id.
    #[arg(long, value_name = "ID", conflicts_with = "goal_pose")]
    pub to: Option<u32>,
    /// Goal pose instead of an id: the configuration nearest to it, or with
    /// --goal-tolerance any configuration whose pose lies within the tolerance.
    #[arg(long, value_name = "BASE,X,Y,THETA", allow_hyphen_values = true)]
    pub goal_pose: Option<PoseArg>,
    /// Tolerance around the goal pose: half-widths in x and y (mm) and θ (radians).
    #[arg(long, value_name = "DX,DY,DTHETA", requires = "goal_pose")]
    pub goal_tolerance: Option<Widths>,
    /// Refuse plans longer than this many steps (after the capture); at least 1.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub max_steps: Option<u32>,
    /// Among the plans with the fewest steps, one whose least margin is the largest.
    #[arg(long)]
    pub robust: bool,
}

impl QuestionArgs {
    /// The question's start and goal as the service spells them.
    pub fn wire(&self) -> Result<(Start, Goal)> {
        Ok((self.start()?, self.goal()?))
    }

    /// The question's start as the service spells it.
    pub fn start(&self) -> Result<Start> {
        Ok(match (self.from, self.from_pose) {
            (Some(id), None) => Start::Config(id),
            (None, Some(PoseArg(p))) => Start::Observed(self.uncertainty.around(p)),
            _ => bail!("give the start as --from ID or as --from-pose BASE,X,Y,THETA"),
        })
    }

    /// The question's goal as the service spells it.
    pub fn goal(&self) -> Result<Goal> {
        Ok(match (self.to, self.goal_pose, self.goal_tolerance) {
            (Some(id), None, _) => Goal::Config(id),
            (None, Some(PoseArg(p)), None) => Goal::Pose(p),
            (None, Some(PoseArg(p)), Some(w)) => Goal::Region(w.around(p)),
            _ => bail!("give the goal as --to ID or as --goal-pose BASE,X,Y,THETA"),
        })
    }

    /// The JSON fields that echo the question (`pose`, `uncertainty`; `goal_pose`,
    /// `goal_tolerance`), as every answer document carries them.
    pub fn echo(&self, doc: &mut serde_json::Map<String, Value>) {
        if let Some(PoseArg(p)) = self.from_pose {
            doc.insert("pose".into(), json!(PoseDoc::from(&p)));
            doc.insert("uncertainty".into(), self.uncertainty.doc());
        }
        if let Some(PoseArg(p)) = self.goal_pose {
            doc.insert("goal_pose".into(), json!(PoseDoc::from(&p)));
            if let Some(w) = self.goal_tolerance {
                doc.insert("goal_tolerance".into(), w.doc());
            }
        }
    }
}

/// The answer document of a plan (`docs/api.md`, "plan"): the question echoed, the path,
/// its margins (one per transition, led by the box's margin for a plan from a pose), the
/// robustness and every configuration.
pub fn answer_doc(
    q: &QuestionArgs,
    configurations: &[Configuration],
    margins: &[f64],
    hash: u64,
) -> Value {
    let mut doc = serde_json::Map::new();
    doc.insert("status".into(), json!("ok"));
    q.echo(&mut doc);
    let path: Vec<u32> = configurations.iter().map(|c| c.id).collect();
    let from_pose = q.from_pose.is_some();
    if from_pose {
        doc.insert("capture".into(), json!(path.first()));
    } else {
        doc.insert("from".into(), json!(q.from));
    }
    doc.insert("to".into(), json!(path.last()));
    doc.insert("steps".into(), json!(path.len().saturating_sub(1)));
    doc.insert("path".into(), json!(path));
    // The start's margin is +∞ from an id (nothing to capture): not a number for JSON.
    let shown: Vec<f64> = if from_pose {
        margins.to_vec()
    } else {
        margins.iter().skip(1).copied().collect()
    };
    let least = shown.iter().copied().fold(f64::INFINITY, f64::min);
    doc.insert("margins".into(), json!(shown));
    doc.insert(
        "robustness".into(),
        if least.is_finite() {
            json!(least)
        } else {
            Value::Null
        },
    );
    doc.insert("robust".into(), json!(q.robust));
    doc.insert("graph_hash".into(), json!(graph_hash(hash)));
    doc.insert("configurations".into(), json!(configurations));
    Value::Object(doc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_and_width_arguments_parse_and_refuse_garbage() {
        let p: PoseArg = "2, 1.5,-3,0.25".parse().expect("valid");
        assert_eq!(p.0.base_face, 2);
        assert_eq!(p.0.y, -3.0);
        for bad in ["1,2,3", "x,1,2,3", "1,nan,2,3", "1,inf,2,3", "1,1e400,2,3"] {
            assert!(bad.parse::<PoseArg>().is_err(), "{bad}");
        }
        let w: Widths = "0.5, 0.25, 0.03".parse().expect("valid");
        assert_eq!((w.dx, w.dy, w.dtheta), (0.5, 0.25, 0.03));
        for bad in ["1,2", "-1,0,0", "0,0,4", "0,nan,0", "a,b,c"] {
            assert!(bad.parse::<Widths>().is_err(), "{bad}");
        }
    }
}
