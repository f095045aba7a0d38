//! The RON scenario format: serde types with every default filled in, loading
//! with file positions in errors, and physical validation.
//!
//! Units are dimensionless: the mean grain diameter `d`, the grain density `ρ`
//! and the imposed wall pressure `P_w` are 1, so the time unit is `d √(ρ/P)`.

pub(crate) mod bodies;
pub mod fields;
mod limits;
mod locate;
mod types;
mod validate;

pub use bodies::{BodySpec, MotionSpec, PartSpec, ShapeSpec};
pub use fields::{ron_value, set_fields};
pub use limits::{Estimate, GRID_CELL_CAP, LimitsSpec, estimate, loose_height};
pub use locate::locate_field;
pub use types::*;
pub use validate::{Derived, check_positive, derive};

use crate::error::{GrainsError, Position};
use std::path::Path;

/// The default scenario built into the binary: the paper's frictional shear cell,
/// sized to run in about a minute on two cores.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/default.ron");

/// The RON dialect of scenarios: newtype variants may drop their inner
/// parentheses (`TimeSeries(every: 100)`), and `Some(..)` may be omitted.
pub fn ron_options() -> ron::Options {
    ron::Options::default().with_default_extension(
        ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES
            | ron::extensions::Extensions::IMPLICIT_SOME,
    )
}

/// A parsed, validated scenario together with the source it came from.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The scenario with every default filled in.
    pub scenario: Scenario,
    /// The numbers derived from it (t_c, dt, masses, …).
    pub derived: Derived,
    /// Where it came from (a path, or `<built-in default>`).
    pub origin: String,
    /// The RON source text, kept to locate fields in later error messages.
    pub source: String,
}

/// A scenario file's bytes as text: bytes that are not UTF-8 are bad input
/// (exit 2), named by their line, column and byte offset.
pub fn text_of(bytes: Vec<u8>, origin: &str) -> Result<String, GrainsError> {
    String::from_utf8(bytes).map_err(|e| {
        let bytes = e.as_bytes();
        let at = e.utf8_error().valid_up_to();
        let before = &bytes[..at];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let line_start = before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |k| k + 1);
        // columns count characters, as the parser's do
        let col = String::from_utf8_lossy(&before[line_start..])
            .chars()
            .count()
            + 1;
        GrainsError::Syntax {
            origin: origin.to_string(),
            position: Position {
                line: Some(line),
                col: Some(col),
            },
            message: format!(
                "the file is not UTF-8 text: byte {at} (0x{:02x}) does not start a valid \
                 character; scenario files are RON, UTF-8 encoded",
                bytes[at]
            ),
        }
    })
}

impl LoadedScenario {
    /// Parse and validate RON text; `origin` names the file in messages.
    pub fn from_str(source: &str, origin: &str) -> Result<Self, GrainsError> {
        let scenario: Scenario = ron_options()
            .from_str(source)
            .map_err(|e| GrainsError::from_ron(e, origin))?;
        let derived = validate::validate(&scenario, source, origin)?;
        Ok(Self {
            scenario,
            derived,
            origin: origin.to_string(),
            source: source.to_string(),
        })
    }

    /// Read, parse and validate a scenario file.
    pub fn from_file(path: &Path) -> Result<Self, GrainsError> {
        let origin = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| GrainsError::Io {
            message: format!("cannot read scenario file: {e}"),
            path: origin.clone(),
        })?;
        let source = text_of(bytes, &origin)?;
        Self::from_str(&source, &origin)
    }

    /// The built-in default scenario.
    pub fn builtin_default() -> Self {
        Self::from_str(DEFAULT_SCENARIO, "<built-in default>")
            .expect("the built-in default scenario is valid")
    }

    /// The scenario written back as RON with every default filled in.
    pub fn resolved_ron(&self) -> String {
        ron_options()
            .to_string_pretty(&self.scenario, ron::ser::PrettyConfig::default())
            .expect("a scenario always serialises")
    }

    /// The file position of a dotted field path (see [`locate_field`]).
    pub fn position_of(&self, path: &str) -> Position {
        locate_field(&self.source, path)
    }
}

/// Read μ_c from a calibration file: the first number in it (`#` starts a comment).
pub fn read_mu_c(path: &str) -> Result<f64, String> {
    let s = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    for line in s.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if let Some(tok) = line.split([',', ' ', '\t', '=']).find(|t| !t.is_empty()) {
            let v: f64 = tok
                .parse()
                .map_err(|_| format!("{path}: expected a number, got `{tok}`"))?;
            if v.is_finite() && v > 0.0 {
                return Ok(v);
            }
            return Err(format!("{path}: mu_c must be > 0, got {v}"));
        }
    }
    Err(format!("{path}: no number found"))
}
