//! The gripper description (a TOML file, keys as in `model.md`).
//!
//! The file is read key by key rather than through serde alone, so that every refusal
//! names the key at fault: an unknown or missing key, a value of the wrong type, a
//! non-finite number (TOML allows `nan` and `inf`) or a value that breaks the model's
//! constraints (`model.md`, "Gripper").

use std::path::Path;

use serde::{Deserialize, Serialize};

/// Why a gripper file was refused. Every message starts with the file (or source) name and
/// names the key at fault.
#[derive(thiserror::Error, Debug)]
pub enum GripperError {
    /// The file could not be read.
    #[error("{file}: cannot read the gripper file: {error}")]
    Io {
        /// The file.
        file: String,
        /// The underlying error (in the message, so not also a `source`: a cause chain
        /// printed whole would repeat it).
        error: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{file}{}: invalid TOML: {message}", line_suffix(.line))]
    Syntax {
        /// The file.
        file: String,
        /// The line (1-based) where the TOML parser stopped, when it says.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// A key that `model.md` does not define (a typo, usually).
    #[error("{file}: unknown key `{key}`{}", did_you_mean(.suggestion))]
    UnknownKey {
        /// The file.
        file: String,
        /// The key found.
        key: String,
        /// The defined key it most resembles, if any is close.
        suggestion: Option<&'static str>,
    },
    /// A required key is absent (every key is required).
    #[error("{file}: missing key `{key}`")]
    MissingKey {
        /// The file.
        file: String,
        /// The key.
        key: &'static str,
    },
    /// A key's value has the wrong type.
    #[error("{file}: key `{key}` must be {expected}, found {found}")]
    WrongType {
        /// The file.
        file: String,
        /// The key.
        key: &'static str,
        /// The type required.
        expected: &'static str,
        /// What the file has instead.
        found: String,
    },
    /// A number is NaN or infinite.
    #[error("{file}: key `{key}` = {value} is not a finite number")]
    NonFinite {
        /// The file.
        file: String,
        /// The key.
        key: &'static str,
        /// The value.
        value: f64,
    },
    /// A value breaks one of the model's constraints.
    #[error("{file}: key `{key}` = {value} is out of range: {constraint} must hold")]
    OutOfRange {
        /// The file.
        file: String,
        /// The key.
        key: &'static str,
        /// The value, as written back.
        value: String,
        /// The constraint violated.
        constraint: String,
    },
}

fn line_suffix(line: &Option<usize>) -> String {
    line.map(|l| format!(":{l}")).unwrap_or_default()
}

fn did_you_mean(suggestion: &Option<&'static str>) -> String {
    suggestion
        .map(|s| format!(" (did you mean `{s}`?)"))
        .unwrap_or_default()
}

/// The keys of a gripper file, in `model.md`'s order (which is also the order in which
/// missing keys are reported).
const KEYS: [&str; 10] = [
    "grid",
    "pitch",
    "pin_radius",
    "height_step",
    "max_extension",
    "jaw_min",
    "jaw_max",
    "jaw_speed",
    "pin_speed",
    "approach_speed",
];

/// The reconfigurable gripper: pin grid, pin geometry, jaw range and speeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gripper {
    /// Pins along x and along y.
    pub grid: [u32; 2],
    /// Distance between neighbouring pins.
    pub pitch: f64,
    /// Radius ρ of each pin's tip sphere.
    pub pin_radius: f64,
    /// Length of one extension step.
    pub height_step: f64,
    /// Largest extension, in steps.
    pub max_extension: u32,
    /// Smallest jaw separation.
    pub jaw_min: f64,
    /// Largest jaw separation.
    pub jaw_max: f64,
    /// Jaw speed while no pin can touch the object (units per second).
    pub jaw_speed: f64,
    /// Pin speed (units per second).
    pub pin_speed: f64,
    /// Jaw speed while pins may touch the object (units per second).
    pub approach_speed: f64,
}

impl Gripper {
    /// Gripper coordinates (x, y) of pin (q, r).
    pub fn pin_xy(&self, q: i64, r: i64) -> (f64, f64) {
        (q as f64 * self.pitch, r as f64 * self.pitch)
    }

    /// Height above the bottom plate of a pin's tip centre at extension `k` (in steps,
    /// real-valued for interpolated motions) with the jaw at `jaw`.
    pub fn tip_height(&self, jaw: f64, k: f64) -> f64 {
        jaw - k * self.height_step
    }

    /// Whether a tip centre at height `z` keeps its sphere out of the bottom plate
    /// (model.md, condition 2: z >= ρ), within `tol`.
    pub fn clears_plate(&self, z: f64, tol: f64) -> bool {
        z >= self.pin_radius - tol
    }

    /// The bundled 5 x 5 gripper (`assets/gripper-5x5.toml`).
    pub fn bundled() -> Gripper {
        Gripper::from_toml_str(
            include_str!("../../assets/gripper-5x5.toml"),
            "assets/gripper-5x5.toml",
        )
        .expect("the bundled gripper file is valid (checked by the tests)")
    }

    /// Loads and validates a gripper file.
    pub fn load(path: &Path) -> Result<Gripper, GripperError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| GripperError::Io {
            file: file.clone(),
            error,
        })?;
        Gripper::from_toml_str(&text, &file)
    }

    /// Parses and validates gripper TOML; `source` names the text in error messages.
    /// Every key of `model.md` is required and no other is allowed; lengths and speeds
    /// may be written as integers.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Gripper, GripperError> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            GripperError::Syntax {
                file: source.to_string(),
                line: e.span().map(|span| line_of(text, span.start)),
                // One line, so that the message reads as `file:line: ...`.
                message: e.message().trim().lines().collect::<Vec<_>>().join("; "),
            }
        })?;
        if let Some(key) = table.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(GripperError::UnknownKey {
                file: source.to_string(),
                key: key.clone(),
                suggestion: closest_key(key),
            });
        }
        if let Some(key) = KEYS.iter().find(|k| !table.contains_key(**k)) {
            return Err(GripperError::MissingKey {
                file: source.to_string(),
                key,
            });
        }
        let read = Reader {
            table: &table,
            file: source,
        };
        let gripper = Gripper {
            grid: read.grid("grid")?,
            pitch: read.number("pitch")?,
            pin_radius: read.number("pin_radius")?,
            height_step: read.number("height_step")?,
            max_extension: read.count("max_extension")?,
            jaw_min: read.number("jaw_min")?,
            jaw_max: read.number("jaw_max")?,
            jaw_speed: read.number("jaw_speed")?,
            pin_speed: read.number("pin_speed")?,
            approach_speed: read.number("approach_speed")?,
        };
        gripper.validate(source)?;
        Ok(gripper)
    }

    /// Checks the constraints of `model.md` (the first one broken is reported, naming its
    /// key): finite numbers, grid entries >= 1, pitch > 0, pin_radius > 0,
    /// 2 pin_radius < pitch, height_step > 0, max_extension >= 1, 0 <= jaw_min < jaw_max,
    /// every speed > 0 and approach_speed <= jaw_speed. `source` names the gripper in
    /// error messages.
    pub fn validate(&self, source: &str) -> Result<(), GripperError> {
        let numbers = [
            ("pitch", self.pitch),
            ("pin_radius", self.pin_radius),
            ("height_step", self.height_step),
            ("jaw_min", self.jaw_min),
            ("jaw_max", self.jaw_max),
            ("jaw_speed", self.jaw_speed),
            ("pin_speed", self.pin_speed),
            ("approach_speed", self.approach_speed),
        ];
        if let Some(&(key, value)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
            return Err(GripperError::NonFinite {
                file: source.to_string(),
                key,
                value,
            });
        }
        // Every number is finite from here on, so plain comparisons decide each constraint.
        let out_of_range = |key: &'static str, value: String, constraint: String| {
            Err(GripperError::OutOfRange {
                file: source.to_string(),
                key,
                value,
                constraint,
            })
        };
        if self.grid.iter().any(|&n| n < 1) {
            return out_of_range(
                "grid",
                format!("{:?}", self.grid),
                "grid entries >= 1".to_string(),
            );
        }
        let positive = [
            ("pitch", self.pitch),
            ("pin_radius", self.pin_radius),
            ("height_step", self.height_step),
        ];
        if let Some(&(key, value)) = positive.iter().find(|(_, v)| *v <= 0.0) {
            return out_of_range(key, value.to_string(), format!("{key} > 0"));
        }
        if 2.0 * self.pin_radius >= self.pitch {
            // Neighbouring tips would overlap (`model.md`, "Gripper").
            return out_of_range(
                "pin_radius",
                self.pin_radius.to_string(),
                format!("2 * pin_radius < pitch (pitch = {})", self.pitch),
            );
        }
        if self.max_extension < 1 {
            return out_of_range(
                "max_extension",
                self.max_extension.to_string(),
                "max_extension >= 1".to_string(),
            );
        }
        if self.jaw_min < 0.0 {
            return out_of_range(
                "jaw_min",
                self.jaw_min.to_string(),
                "jaw_min >= 0".to_string(),
            );
        }
        if self.jaw_min >= self.jaw_max {
            return out_of_range(
                "jaw_min",
                self.jaw_min.to_string(),
                format!("jaw_min < jaw_max (jaw_max = {})", self.jaw_max),
            );
        }
        let speeds = [
            ("jaw_speed", self.jaw_speed),
            ("pin_speed", self.pin_speed),
            ("approach_speed", self.approach_speed),
        ];
        if let Some(&(key, value)) = speeds.iter().find(|(_, v)| *v <= 0.0) {
            return out_of_range(key, value.to_string(), format!("{key} > 0"));
        }
        if self.approach_speed > self.jaw_speed {
            return out_of_range(
                "approach_speed",
                self.approach_speed.to_string(),
                format!(
                    "approach_speed <= jaw_speed (jaw_speed = {})",
                    self.jaw_speed
                ),
            );
        }
        Ok(())
    }
}

/// Typed access to the keys of a parsed gripper table; presence was checked before.
struct Reader<'a> {
    table: &'a toml::Table,
    file: &'a str,
}

impl Reader<'_> {
    fn wrong_type(&self, key: &'static str, expected: &'static str) -> GripperError {
        let found = match self.table.get(key) {
            Some(value) => format!("{} `{value}`", value.type_str()),
            None => "nothing".to_string(),
        };
        GripperError::WrongType {
            file: self.file.to_string(),
            key,
            expected,
            found,
        }
    }

    fn out_of_range(&self, key: &'static str, value: String, constraint: &str) -> GripperError {
        GripperError::OutOfRange {
            file: self.file.to_string(),
            key,
            value,
            constraint: constraint.to_string(),
        }
    }

    fn number(&self, key: &'static str) -> Result<f64, GripperError> {
        match self.table.get(key) {
            Some(toml::Value::Float(x)) => Ok(*x),
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            _ => Err(self.wrong_type(key, "a number")),
        }
    }

    fn count(&self, key: &'static str) -> Result<u32, GripperError> {
        match self.table.get(key) {
            Some(toml::Value::Integer(i)) => u32::try_from(*i).map_err(|_| {
                self.out_of_range(key, i.to_string(), &format!("0 <= {key} <= {}", u32::MAX))
            }),
            _ => Err(self.wrong_type(key, "an integer")),
        }
    }

    fn grid(&self, key: &'static str) -> Result<[u32; 2], GripperError> {
        let expected = "an array of two integers";
        let Some(toml::Value::Array(items)) = self.table.get(key) else {
            return Err(self.wrong_type(key, expected));
        };
        let [toml::Value::Integer(q), toml::Value::Integer(r)] = items.as_slice() else {
            return Err(self.wrong_type(key, expected));
        };
        let entry = |n: i64| {
            u32::try_from(n).ok().filter(|&n| n >= 1).ok_or_else(|| {
                self.out_of_range(
                    key,
                    format!("[{q}, {r}]"),
                    &format!("grid entries >= 1 and <= {}", u32::MAX),
                )
            })
        };
        Ok([entry(*q)?, entry(*r)?])
    }
}

/// The 1-based line of byte offset `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    let offset = offset.min(text.len());
    1 + text.as_bytes()[..offset]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// The defined key closest to an unknown one, if it is a plausible typo: equal once case
/// and separators are ignored, or within two edits.
fn closest_key(key: &str) -> Option<&'static str> {
    let squash = |s: &str| -> String {
        s.chars()
            .filter(|c| c.is_alphanumeric())
            .map(|c| c.to_ascii_lowercase())
            .collect()
    };
    let wanted = squash(key);
    KEYS.iter()
        .map(|&k| (edit_distance(&wanted, &squash(k)), k))
        .filter(|&(d, _)| d <= 2)
        .min_by_key(|&(d, _)| d)
        .map(|(_, k)| k)
}

/// Levenshtein distance.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(diagonal + 1);
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    const BUNDLED: &str = include_str!("../../assets/gripper-5x5.toml");

    /// The bundled file with the line of `key` replaced (or removed, for `None`).
    fn with(key: &str, line: Option<&str>) -> String {
        let prefix = format!("{key} =");
        let mut out: Vec<&str> = Vec::new();
        let mut found = false;
        for l in BUNDLED.lines() {
            if l.starts_with(&prefix) {
                found = true;
                out.extend(line);
            } else {
                out.push(l);
            }
        }
        assert!(found, "no key {key} in the bundled file");
        out.join("\n") + "\n"
    }

    fn refuse(text: &str) -> (GripperError, String) {
        let err = Gripper::from_toml_str(text, "test-gripper.toml").unwrap_err();
        let message = err.to_string();
        assert!(message.starts_with("test-gripper.toml"), "{message}");
        (err, message)
    }

    #[test]
    fn bundled_file_loads() {
        let g = Gripper::bundled();
        assert_eq!(g.grid, [5, 5]);
        assert_eq!(g.pitch, 10.0);
        assert_eq!(g.pin_radius, 1.0);
        assert_eq!(g.max_extension, 40);
        assert!(g.approach_speed <= g.jaw_speed);
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/gripper-5x5.toml");
        assert_eq!(Gripper::load(&path).unwrap(), g);
        assert_eq!(g.pin_xy(2, 3), (20.0, 30.0));
    }

    #[test]
    fn serialised_gripper_loads_back() {
        let g = Gripper::bundled();
        let text = toml::to_string(&g).unwrap();
        assert_eq!(Gripper::from_toml_str(&text, "round-trip").unwrap(), g);
    }

    #[test]
    fn integer_lengths_are_accepted() {
        let g = Gripper::from_toml_str(&with("pitch", Some("pitch = 12")), "int").unwrap();
        assert_eq!(g.pitch, 12.0);
    }

    #[test]
    fn unknown_key_is_named_with_a_suggestion() {
        let text = format!("{BUNDLED}pinradius = 1.0\n");
        let (err, message) = refuse(&text);
        assert!(
            matches!(&err, GripperError::UnknownKey { key, suggestion: Some("pin_radius"), .. } if key == "pinradius"),
            "{message}"
        );
        assert!(message.contains("`pinradius`"), "{message}");
        assert!(message.contains("`pin_radius`"), "{message}");

        let text = format!("{BUNDLED}[extra]\ncolour = 1\n");
        let (err, message) = refuse(&text);
        assert!(
            matches!(&err, GripperError::UnknownKey { key, suggestion: None, .. } if key == "extra"),
            "{message}"
        );
    }

    #[test]
    fn missing_key_is_named() {
        let (err, message) = refuse(&with("pitch", None));
        assert!(
            matches!(err, GripperError::MissingKey { key: "pitch", .. }),
            "{message}"
        );
        assert!(message.contains("`pitch`"), "{message}");
    }

    #[test]
    fn non_finite_values_are_refused() {
        for value in ["nan", "inf", "-inf"] {
            let (err, message) = refuse(&with("pitch", Some(&format!("pitch = {value}"))));
            assert!(
                matches!(err, GripperError::NonFinite { key: "pitch", .. }),
                "{message}"
            );
            assert!(message.contains("`pitch`"), "{message}");
        }
    }

    #[test]
    fn out_of_range_values_are_refused_with_the_constraint() {
        let cases = [
            ("pitch", "pitch = -1", "pitch > 0"),
            ("pin_radius", "pin_radius = 6", "2 * pin_radius < pitch"),
            ("pin_radius", "pin_radius = 0", "pin_radius > 0"),
            ("height_step", "height_step = 0.0", "height_step > 0"),
            ("max_extension", "max_extension = 0", "max_extension >= 1"),
            ("max_extension", "max_extension = -3", "max_extension"),
            ("jaw_min", "jaw_min = 200.0", "jaw_min < jaw_max"),
            ("jaw_min", "jaw_min = -1.0", "jaw_min >= 0"),
            ("jaw_speed", "jaw_speed = 0", "jaw_speed > 0"),
            ("pin_speed", "pin_speed = -10", "pin_speed > 0"),
            (
                "approach_speed",
                "approach_speed = 30.0",
                "approach_speed <= jaw_speed",
            ),
            ("grid", "grid = [0, 5]", "grid entries >= 1"),
        ];
        for (key, line, constraint) in cases {
            let text = with(line.split(' ').next().unwrap(), Some(line));
            let (err, message) = refuse(&text);
            assert!(
                matches!(&err, GripperError::OutOfRange { key: k, .. } if *k == key),
                "{line}: {message}"
            );
            assert!(message.contains(&format!("`{key}`")), "{message}");
            assert!(message.contains(constraint), "{message}");
        }
    }

    #[test]
    fn wrong_types_are_refused() {
        let cases = [
            ("pitch", "pitch = \"ten\""),
            ("max_extension", "max_extension = 40.0"),
            ("grid", "grid = [5]"),
            ("grid", "grid = [5, 5.5]"),
            ("grid", "grid = 5"),
            ("jaw_speed", "jaw_speed = true"),
        ];
        for (key, line) in cases {
            let (err, message) = refuse(&with(key, Some(line)));
            assert!(
                matches!(&err, GripperError::WrongType { key: k, .. } if *k == key),
                "{line}: {message}"
            );
            assert!(message.contains(&format!("`{key}`")), "{message}");
        }
    }

    #[test]
    fn syntax_errors_give_the_line() {
        let (err, message) = refuse(&with("pin_radius", Some("pin_radius = = 1")));
        assert!(
            matches!(err, GripperError::Syntax { line: Some(4), .. }),
            "{message}"
        );
        assert!(message.starts_with("test-gripper.toml:4:"), "{message}");

        let (err, message) = refuse(&format!("{BUNDLED}pitch = 3.0\n"));
        assert!(matches!(err, GripperError::Syntax { .. }), "{message}");
        assert!(message.contains("pitch"), "{message}");
    }

    #[test]
    fn load_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("narrow-pins.toml");
        std::fs::write(&path, with("pin_radius", Some("pin_radius = 5.0"))).unwrap();
        let err = Gripper::load(&path).unwrap_err();
        assert!(
            matches!(
                err,
                GripperError::OutOfRange {
                    key: "pin_radius",
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("narrow-pins.toml"), "{err}");

        let err = Gripper::load(&dir.path().join("absent.toml")).unwrap_err();
        assert!(matches!(err, GripperError::Io { .. }), "{err}");
        assert!(err.to_string().contains("absent.toml"), "{err}");
    }

    #[test]
    fn validate_checks_a_hand_built_gripper() {
        let mut g = Gripper::bundled();
        assert!(g.validate("ok").is_ok());
        g.grid = [5, 0];
        let err = g.validate("hand-built").unwrap_err();
        assert!(
            matches!(err, GripperError::OutOfRange { key: "grid", .. }),
            "{err}"
        );
        assert!(err.to_string().starts_with("hand-built:"), "{err}");
    }
}
