//! The scenario file: everything one run needs, in one TOML document.
//!
//! Two steps, as ripgrep does with its flags: [`ScenarioSpec`] is the raw form
//! that serde reads (unknown keys are errors), and [`Scenario`] is a spec that
//! passed [`ScenarioSpec::validate`]. Only a `Scenario` is handed to the plant
//! and the controller, so every number they see has been checked.
//!
//! Every validation error names the key, the value and the rule, for example
//! ``invalid value for `arm.m1`: -0.1 (must be > 0 kg)``.
//!
//! A crate of its own so that pure users (the arm model, the control laws)
//! read the scenario without building iceoryx2; `shared::scenario` re-exports
//! it. Its only I/O is reading the scenario file.
#![deny(missing_docs)]

mod arm;
mod channel;
mod control;
mod fixed;
mod locate;
mod plain;
mod plant;
mod runtime;
mod safety;
mod surface;
mod timing;
mod trajectory;
mod validate;

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use arm::*;
pub use channel::*;
pub use control::*;
pub use plant::*;
pub use runtime::*;
pub use safety::*;
pub use surface::*;
pub use timing::*;
pub use trajectory::*;
pub use validate::{FieldError, Validator};

/// Largest scenario file accepted, in bytes. A scenario is a few kilobytes; a
/// bigger file is a mistake (or an attack) and is refused before parsing.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file `{path}`: {source}")]
    Io {
        /// The path as given.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_SCENARIO_BYTES`].
    #[error("scenario file `{path}` is {size} bytes; at most {max} bytes are allowed")]
    TooLarge {
        /// The path as given.
        path: String,
        /// Its size in bytes.
        size: u64,
        /// The limit.
        max: u64,
    },
    /// The file is not UTF-8 text.
    #[error("scenario file `{path}` is not UTF-8 text (a TOML file is expected)")]
    NotText {
        /// The path as given.
        path: String,
    },
    /// The text is not TOML, has an unknown key, a missing key or a wrong type.
    #[error("scenario `{origin}` is not a valid scenario: {message}")]
    Parse {
        /// Where the text came from (a path, or `<string>`).
        origin: String,
        /// The parser's message, which names the key and the line.
        message: String,
    },
    /// The values parsed but break a rule.
    #[error("scenario `{origin}` has {} invalid value(s):\n{}", .errors.len(), FieldError::list(.errors))]
    Invalid {
        /// Where the text came from.
        origin: String,
        /// Every rule broken, in file order.
        errors: Vec<FieldError>,
    },
}

/// The raw scenario file, as serde reads it. See `scenarios/paper.toml` for a
/// commented example and `docs/MODEL.md` for the meaning of every value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// A short name for reports.
    #[serde(default)]
    pub name: String,
    /// A free-text description.
    #[serde(default)]
    pub description: String,
    /// Arm parameters (Table 1 of the paper by default).
    #[serde(default)]
    pub arm: ArmParams,
    /// Initial joint state.
    pub initial: InitialState,
    /// The contact surface.
    pub surface: SurfaceParams,
    /// The force sensor.
    #[serde(default)]
    pub sensor: SensorParams,
    /// External disturbances, as a schedule of steps.
    #[serde(default, rename = "disturbance")]
    pub disturbances: Vec<Disturbance>,
    /// Control period, integrator substeps, run length.
    pub timing: Timing,
    /// The reference the end-effector follows.
    pub trajectory: TrajectorySpec,
    /// The control law and its parameters.
    pub controller: ControllerSpec,
    /// Real-time and fault-handling settings of the processes.
    #[serde(default)]
    pub runtime: RuntimeSpec,
    /// How the simulated device applies commands (command delay).
    #[serde(default, skip_serializing_if = "is_default_device")]
    pub device: DeviceSpec,
    /// The safety envelope the controller (and the device) enforce.
    #[serde(default)]
    pub safety: SafetySpec,
}

/// serde's default of the switches that are on unless the file says `false`.
fn yes() -> bool {
    true
}

fn is_default_device(d: &DeviceSpec) -> bool {
    *d == DeviceSpec::default()
}

impl ScenarioSpec {
    /// Checks every value; returns all broken rules at once.
    pub fn validate(&self) -> Result<(), Vec<FieldError>> {
        let mut v = Validator::default();
        self.arm.validate(&mut v);
        self.initial.validate(&mut v);
        self.timing.validate(&mut v);
        self.sensor.validate(&mut v);
        self.surface.validate(&mut v, &self.arm, &self.initial);
        timing::validate_step_size(&mut v, &self.arm, &self.surface, &self.timing);
        for (i, d) in self.disturbances.iter().enumerate() {
            d.validate(&mut v, i, &self.timing);
        }
        self.trajectory.validate(&mut v, &self.arm, &self.timing);
        self.controller.validate(&mut v);
        self.runtime.validate(&mut v, &self.timing);
        self.device.validate(&mut v);
        self.safety.validate(&mut v, self.controller.force_setpoint);
        v.finish()
    }

    /// Number of control ticks in the run: `round(duration / period)`.
    /// Validation keeps `duration / period` within
    /// [`WHOLE_PERIODS_TOLERANCE`] of a whole number, so the rounding only
    /// removes floating-point noise.
    pub fn ticks(&self) -> u64 {
        (self.timing.duration_s / self.timing.period_s).round() as u64
    }
}

/// A scenario whose every value passed validation. Read it through `Deref`.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    spec: ScenarioSpec,
}

impl std::ops::Deref for Scenario {
    type Target = ScenarioSpec;
    fn deref(&self) -> &ScenarioSpec {
        &self.spec
    }
}

/// The validator's rule for `key`, whose value at `span` of `text` did not
/// parse (a number too large for its field, a fraction where a whole number
/// goes): the text is parsed once more with 0 there, and the rule 0 breaks,
/// if any, is the one to give. The rule has one home, the validator; `None`
/// when 0 parses and is allowed, or does not parse either.
fn rule_of(text: &str, span: std::ops::Range<usize>, key: &str) -> Option<String> {
    let probe = format!("{}0{}", text.get(..span.start)?, text.get(span.end..)?);
    let spec: ScenarioSpec = toml::from_str(&probe).ok()?;
    let errors = spec.validate().err()?;
    errors.into_iter().find(|e| e.key == key).map(|e| e.rule)
}

impl Scenario {
    /// Validates a spec (for example one changed by a sweep).
    pub fn from_spec(spec: ScenarioSpec, origin: &str) -> Result<Self, ScenarioError> {
        spec.validate().map_err(|errors| ScenarioError::Invalid {
            origin: origin.to_string(),
            errors,
        })?;
        Ok(Self { spec })
    }

    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let spec: ScenarioSpec = toml::from_str(text).map_err(|e| {
            // toml shows the line of the error but not the table it is in:
            // name the dotted key too (`initial.q`, `controller.force.gain_max`).
            let mut message = plain::plain_types(&e.to_string());
            if let Some((key, span)) = e
                .span()
                .and_then(|s| locate::key_at(text, s.clone()).map(|k| (k, s)))
            {
                if !message.ends_with('\n') {
                    message.push('\n');
                }
                message.push_str(&format!("in `{key}`"));
                if let Some(rule) = rule_of(text, span, &key) {
                    message.push_str(&format!("; the rule for `{key}`: {rule}"));
                }
            }
            ScenarioError::Parse {
                origin: origin.to_string(),
                message,
            }
        })?;
        Self::from_spec(spec, origin)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let io = |source| ScenarioError::Io {
            path: shown.clone(),
            source,
        };
        let size = std::fs::metadata(path).map_err(io)?.len();
        if size > MAX_SCENARIO_BYTES {
            return Err(ScenarioError::TooLarge {
                path: shown,
                size,
                max: MAX_SCENARIO_BYTES,
            });
        }
        let bytes = std::fs::read(path).map_err(io)?;
        let text = String::from_utf8(bytes).map_err(|_| ScenarioError::NotText {
            path: shown.clone(),
        })?;
        Self::parse(&text, &shown)
    }

    /// The validated spec.
    pub fn spec(&self) -> &ScenarioSpec {
        &self.spec
    }

    /// The scenario as TOML, exactly as it will run (all defaults filled in).
    pub fn to_toml(&self) -> String {
        // Serializing plain structs of numbers, strings and arrays cannot fail.
        toml::to_string_pretty(&self.spec).unwrap_or_else(|e| format!("# cannot serialize: {e}\n"))
    }
}
