//! The error type of the simulator.

/// Everything that can go wrong when building or running a simulation.
///
/// Each variant says what was wrong and with which value, so a caller can print it once.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A scenario or model parameter is outside its valid range.
    #[error("parameter `{name}` is {value}, expected {expected}")]
    InvalidParameter {
        /// The parameter's name, as in the scenario file (for example `"laser.range_max_m"`).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What a valid value looks like.
        expected: &'static str,
    },
    /// The scenario TOML could not be parsed or has unknown or ill-typed fields; the message
    /// names the field and, where known, the line and column.
    #[error("invalid scenario TOML: {message}")]
    Toml {
        /// The parser's message (with location).
        message: String,
    },
    /// Random placement gave up: too many rejected candidates.
    #[error("could not place {what}: {placed} of {wanted} placed after {attempts} attempts")]
    PlacementFailed {
        /// What was being placed (for example `"weed patches"`).
        what: &'static str,
        /// How many were placed.
        placed: usize,
        /// How many were wanted.
        wanted: usize,
        /// How many candidates were tried.
        attempts: usize,
    },
    /// A path or route has too few points or zero length.
    #[error("{what} is degenerate: {reason}")]
    DegeneratePath {
        /// Which path.
        what: &'static str,
        /// Why it cannot be used.
        reason: &'static str,
    },
    /// The core library rejected a value (grove layout, scan geometry).
    #[error(transparent)]
    Core(#[from] grovemap::Error),
}

impl From<toml::de::Error> for SimError {
    fn from(e: toml::de::Error) -> Self {
        SimError::Toml {
            message: e.to_string(),
        }
    }
}

/// Shorthand for results of the simulator.
pub type Result<T, E = SimError> = std::result::Result<T, E>;

/// `Ok(v)` if `v` is finite and `> 0`, else [`SimError::InvalidParameter`].
pub(crate) fn positive(name: &'static str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(SimError::InvalidParameter {
            name,
            value: v,
            expected: "a positive finite number",
        })
    }
}

/// `Ok(v)` if `v` is finite and `>= 0`, else [`SimError::InvalidParameter`].
pub(crate) fn non_negative(name: &'static str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(SimError::InvalidParameter {
            name,
            value: v,
            expected: "a finite number >= 0",
        })
    }
}

/// `Ok(v)` if `v` is finite, else [`SimError::InvalidParameter`].
pub(crate) fn finite(name: &'static str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SimError::InvalidParameter {
            name,
            value: v,
            expected: "a finite number",
        })
    }
}
