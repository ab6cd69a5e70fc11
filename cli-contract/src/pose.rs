//! Poses and their uncertainty on the command line, spelled alike by `planner` and
//! `gripper-bridge`: `BASE,X,Y,THETA` and `DX,DY,DTHETA` (lengths in the mesh's units, mm
//! for the shipped files; angles in radians, as in the export).

use std::str::FromStr;

use schemas::ipc::{Pose, PoseBox};
use serde_json::{json, Value};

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
    /// No uncertainty.
    pub const ZERO: Widths = Widths {
        dx: 0.0,
        dy: 0.0,
        dtheta: 0.0,
    };

    /// The box of these half-widths around `pose`, as the wire protocol spells it.
    pub fn around(self, pose: Pose) -> PoseBox {
        PoseBox {
            pose,
            dx: self.dx,
            dy: self.dy,
            dtheta: self.dtheta,
        }
    }

    /// The JSON shape every document uses: `{"x", "y", "theta"}`.
    pub fn doc(self) -> Value {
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
