//! Scenarios: TOML files naming the robot, the reference, the run's timing, disturbances,
//! events, sensors and controller overrides. The built-in ones ([`BUILTIN`]) are embedded
//! in the crate from `crates/omr-sim/scenarios/`.
//!
//! ```toml
//! name = "example"
//! robot = "walker"            # a preset (see omr_sim::PRESETS), an inline [robot] table, or
//!                             # { preset = "walker", ground = { rolling_coulomb = 0.0 } }
//! duration = 60.0             # s
//! dt = 0.001                  # physics step, s (default 1 ms)
//! control_rate = 500.0        # Hz, physics rate / an integer (default: every step)
//! transient = 10.0            # s excluded from the "after" metrics (default 10 % of duration)
//! friction = true             # wheel-ground model (false: ideal wheels)
//! seed = 0                    # default seed (a run may override it)
//! reference = { type = "circle", radius = 1.0, period = 40.0 }
//! initial = { offset = [0.1, -0.1, 0.05] }  # start pose = q_d(0) + offset, at rest
//! controller = { kd = [200, 200, 100], lam = [0.5, 0.5, 0.5] }
//!
//! [[disturbances]]
//! kind = { type = "random-bounded", bound = [3, 3, 2], hold = 0.05 }
//!
//! [[events]]
//! at = 30.0
//! action = { type = "wheel-fault", wheel = 1, fault = "zero-torque" }
//! ```
//!
//! Also `payload` (replaces the robot's own payload), `substeps`, `sensors`, `walls` and
//! `floor`, in the shapes of [`PlantOptions`] and [`Payload`], and `timing` (control-loop
//! faults, [`Timing`]). Every table refuses unknown
//! keys. A bad file is refused with an error that names the line, the column and the field:
//!
//! ```text
//! line 4, column 1: unknown field `duraton`, expected one of ...
//! line 12, column 31: invalid `disturbances[0].kind.hold`: must be positive
//! ```
//!
//! for a typo and for a value out of its domain (values are checked after parsing and
//! traced back to the file).

use omr_core::nalgebra::Vector3;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

pub use crate::controllers::ControllerSettings;
use crate::controllers::{BuildError, Context};
use crate::disturbance::{Disturbance, Event};
use crate::error::SimError;
pub use crate::overrides::Override;
use crate::plant::{PlantOptions, STATE_LIMIT};
use crate::reference::Reference;
use crate::robot::{PRESETS, Payload, Robot};
use crate::sensors::SensorOptions;
use crate::terrain::{FloorRegion, Wall};
use crate::timing::Timing;

/// Names of the built-in scenarios.
pub const BUILTIN: [&str; 8] = [
    "paper-fig4",
    "paper-fig5",
    "circle",
    "figure-eight",
    "rounded-square",
    "payload-drop",
    "ice-patch",
    "wheel-fault",
];

/// The text of a built-in scenario.
pub fn builtin_source(name: &str) -> Option<&'static str> {
    Some(match name {
        "paper-fig4" => include_str!("../scenarios/paper-fig4.toml"),
        "paper-fig5" => include_str!("../scenarios/paper-fig5.toml"),
        "circle" => include_str!("../scenarios/circle.toml"),
        "figure-eight" => include_str!("../scenarios/figure-eight.toml"),
        "rounded-square" => include_str!("../scenarios/rounded-square.toml"),
        "payload-drop" => include_str!("../scenarios/payload-drop.toml"),
        "ice-patch" => include_str!("../scenarios/ice-patch.toml"),
        "wheel-fault" => include_str!("../scenarios/wheel-fault.toml"),
        _ => return None,
    })
}

/// Why a scenario was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file is not valid TOML, or does not have the scenario's shape (unknown or
    /// missing field, wrong type).
    #[error("{}{}", location(*line, *column), parse_message(field, message))]
    Parse {
        /// 1-based line, when known.
        line: Option<usize>,
        /// 1-based column (characters), when known.
        column: Option<usize>,
        /// Path of the value the error is in (`controller.kd`, `disturbances[0].kind`), when
        /// it is inside one (empty at the top level).
        field: String,
        /// What is wrong (an unknown field names itself).
        message: String,
    },
    /// A value is out of its domain.
    #[error("{}invalid `{field}`: {reason}", location(*line, *column))]
    Invalid {
        /// Path of the field, e.g. `duration`, `controller.kd` or `disturbances[0].kind.hold`.
        field: String,
        /// What is wrong with it.
        reason: String,
        /// 1-based line of the value (or of the nearest enclosing table present in the file).
        line: Option<usize>,
        /// 1-based column.
        column: Option<usize>,
    },
    /// No built-in scenario has this name.
    #[error("unknown scenario `{0}` (built-in: {list})", list = BUILTIN.join(", "))]
    UnknownScenario(String),
    /// No controller has this name.
    #[error("unknown controller `{0}` (known: {list})", list = crate::controllers::CONTROLLERS.join(", "))]
    UnknownController(String),
    /// The simulator refused something (not a field of the file).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// An override ([`Scenario::from_toml_with`], the command line's `--set`) was refused:
    /// not `key=value`, a key the scenario does not have (the message lists the keys it
    /// could have been), or a value out of its domain.
    #[error("override `{key}`: {message}")]
    Override {
        /// The override's key, as given.
        key: String,
        /// What is wrong.
        message: String,
    },
}

fn parse_message(field: &str, message: &str) -> String {
    // An unknown `[table]` is its own span: do not say it is in itself.
    let own = message.strip_prefix("unknown field `").and_then(|m| m.split('`').next());
    if field.is_empty() || own.is_some_and(|name| field == name || field.ends_with(&format!(".{name}"))) {
        message.to_string()
    } else if message.starts_with("unknown field") || message.starts_with("missing field") {
        format!("{message} (in `{field}`)")
    } else {
        format!("`{field}`: {message}")
    }
}

fn location(line: Option<usize>, column: Option<usize>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!("line {l}, column {c}: "),
        (Some(l), None) => format!("line {l}: "),
        _ => String::new(),
    }
}

impl From<BuildError> for ScenarioError {
    /// A controller's build error as the scenario's: an unknown name, a setting out of its
    /// domain (the field's path, `controller.kd`), the robot's model refused.
    fn from(e: BuildError) -> Self {
        match e {
            BuildError::UnknownController(name) => Self::UnknownController(name),
            BuildError::Invalid { field, reason } => Self::invalid(field, reason),
            BuildError::Sim(e) => Self::Sim(e),
        }
    }
}

impl<'a> Context<'a> {
    /// A controller's context for `scenario` (its friction, overrides and control period)
    /// with `robot` as the nominal robot (the scenario's own, or a perturbed copy).
    pub fn of(scenario: &'a Scenario, robot: &'a Robot) -> Self {
        Self { robot, friction: scenario.friction, settings: &scenario.controller, dt: scenario.control_dt() }
    }
}

impl ScenarioError {
    /// A value out of its domain, named by its path (`controller.kd`), without a location:
    /// the studies (omr-lab) refuse their own arguments with it.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid { field: field.into(), reason: reason.into(), line: None, column: None }
    }

    /// The field the error is about, when it is about one.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => Some(field),
            Self::Parse { field, .. } if !field.is_empty() => Some(field),
            Self::Sim(SimError::InvalidParameter { field, .. }) => Some(field),
            _ => None,
        }
    }

    /// The 1-based line, when known.
    pub fn line(&self) -> Option<usize> {
        match self {
            Self::Parse { line, .. } | Self::Invalid { line, .. } => *line,
            _ => None,
        }
    }
}

/// The robot of a scenario: a preset by name, or every parameter inline.
///
/// In a file, `robot = "walker"` is a preset; a `[robot]` table is inline, and with a
/// `preset` key it is that preset with the table's other fields changed (any subset; nested
/// tables merge, arrays replace: [`crate::overrides::merge`]), read as [`RobotSpec::Inline`].
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum RobotSpec {
    /// A name from [`PRESETS`].
    Preset(String),
    /// An inline robot table.
    Inline(Box<Robot>),
}

impl<'de> Deserialize<'de> for RobotSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RobotSpec;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "a robot preset name ({}) or a robot table", PRESETS.join(", "))
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<RobotSpec, E> {
                match Robot::preset(s) {
                    Some(_) => Ok(RobotSpec::Preset(s.to_owned())),
                    None => Err(E::custom(unknown_preset(s))),
                }
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RobotSpec, A::Error> {
                let mut table = toml::Table::deserialize(de::value::MapAccessDeserializer::new(map))?;
                let robot = match table.remove("preset") {
                    None => toml::Value::Table(table).try_into::<Robot>(),
                    Some(toml::Value::String(name)) => {
                        if Robot::preset(&name).is_none() {
                            return Err(de::Error::custom(unknown_preset(&name)));
                        }
                        if table.is_empty() {
                            return Ok(RobotSpec::Preset(name));
                        }
                        Robot::with_fields(&name, table)
                    }
                    Some(other) => {
                        return Err(de::Error::custom(format!(
                            "`preset` must be a preset name ({}), got {other}",
                            PRESETS.join(", ")
                        )));
                    }
                };
                robot.map(|r| RobotSpec::Inline(Box::new(r))).map_err(|e| de::Error::custom(e.message().trim_end()))
            }
        }
        d.deserialize_any(V)
    }
}

/// What was wrong with an overridden scenario, without the line (of a text the user never
/// saw), and for an unknown key the closest of the keys it could have been.
fn override_message(e: ScenarioError, key: &str) -> String {
    match e {
        ScenarioError::Parse { field, message, .. } => {
            let hint = message
                .strip_prefix("unknown field `")
                .and_then(|rest| rest.split_once('`'))
                .and_then(|(word, rest)| {
                    let expected = rest.split('`').skip(1).step_by(2);
                    crate::overrides::closest(word, expected)
                })
                .map(|c| format!(" (did you mean `{c}`?)"))
                .unwrap_or_default();
            let at = if field.is_empty() || field == key { String::new() } else { format!("in `{field}`: ") };
            format!("{at}{message}{hint}")
        }
        ScenarioError::Invalid { field, reason, .. } => format!("invalid `{field}`: {reason}"),
        other => other.to_string(),
    }
}

fn unknown_preset(name: &str) -> String {
    format!("unknown robot preset `{name}`, expected one of {}", PRESETS.join(", "))
}

/// Where the robot starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Initial {
    /// Start pose minus the reference pose at `t = 0`, world frame, m, m, rad.
    pub offset: [f64; 3],
    /// Start body velocity, m/s, m/s, rad/s (default at rest).
    pub velocity: [f64; 3],
}

fn default_dt() -> f64 {
    1e-3
}
fn yes() -> bool {
    true
}
fn one() -> usize {
    1
}

/// A scenario, as read from TOML (see the module docs). [`Scenario::from_toml`] parses
/// and validates; the fields are public for programs that build or edit one (call
/// [`Scenario::validate`] after editing).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// The robot.
    pub robot: RobotSpec,
    /// A payload replacing the robot's own (a preset has none).
    #[serde(default)]
    pub payload: Option<Payload>,
    /// Simulated time, s.
    pub duration: f64,
    /// Physics step, s.
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Control rate, Hz (default `1 / dt`); the physics rate must be an integer multiple of it.
    #[serde(default)]
    pub control_rate: Option<f64>,
    /// Start of the "after the transient" metrics, s (default 10 % of the duration).
    #[serde(default)]
    pub transient: Option<f64>,
    /// Wheel-ground model on (`false`: ideal wheels).
    #[serde(default = "yes")]
    pub friction: bool,
    /// rapier solver substeps.
    #[serde(default = "one")]
    pub substeps: usize,
    /// Default seed of the disturbances and sensor noise.
    #[serde(default)]
    pub seed: u64,
    /// The reference trajectory.
    pub reference: Reference,
    /// Start state.
    #[serde(default)]
    pub initial: Initial,
    /// Controller overrides.
    #[serde(default)]
    pub controller: ControllerSettings,
    /// Sensors.
    #[serde(default)]
    pub sensors: SensorOptions,
    /// Disturbance wrenches.
    #[serde(default)]
    pub disturbances: Vec<Disturbance>,
    /// Timed events.
    #[serde(default)]
    pub events: Vec<Event>,
    /// Walls.
    #[serde(default)]
    pub walls: Vec<Wall>,
    /// Floor regions present from the start.
    #[serde(default)]
    pub floor: Vec<FloorRegion>,
    /// Control-loop timing: jitter, missed deadlines, repeated calls (default nominal).
    #[serde(default)]
    pub timing: Timing,
}

/// Longest accepted scenario, s (a week of simulated time).
pub const MAX_DURATION: f64 = 7.0 * 86400.0;

/// Most physics steps a scenario may ask for (`duration / dt`): a week at the default
/// 1 ms step (6.05e8) fits; `dt = 1e-300`, which would never finish, is refused up front.
pub const MAX_STEPS: f64 = 1e9;

/// Longest accepted scenario `name`, characters.
pub const MAX_NAME_LEN: usize = 64;

/// Checks a scenario `name`: it becomes a directory name (`omr-sim run` writes into
/// `OUT/<name>/`), so it must be a plain file-name component: 1 to [`MAX_NAME_LEN`]
/// characters from `A-Z a-z 0-9 . _ -`, not starting with `.` (so neither `.`, `..` nor a
/// hidden name). Returns why not, for the error message.
pub fn check_name(name: &str) -> Result<(), String> {
    const RULE: &str = "must be 1 to 64 characters from A-Z a-z 0-9 . _ - (a plain file name), not starting with `.`";
    if name.is_empty() {
        return Err(format!("empty; {RULE}"));
    }
    if name.chars().count() > MAX_NAME_LEN {
        return Err(format!("{} characters long; {RULE}", name.chars().count()));
    }
    if let Some(c) = name.chars().find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))) {
        return Err(format!("{:?} contains {:?}; {RULE}", name, c));
    }
    if name.starts_with('.') {
        return Err(format!("{name:?} starts with `.`; {RULE}"));
    }
    Ok(())
}

impl Scenario {
    /// Parses and validates a scenario file. Errors carry the line and column.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        let sc: Self = toml::from_str(text).map_err(|e| {
            let message = e.message().trim_end();
            let (line, column, field) = match e.span() {
                Some(span) => {
                    let root = toml::de::DeTable::parse(text).ok();
                    let field = root.as_ref().map(|root| path_at(root.get_ref(), span.start)).unwrap_or_default();
                    // Inside a tagged table (`kind = { type = ... }`) serde reports the
                    // whole table: point at the value inside it that the message is about.
                    let (at, field) = root
                        .as_ref()
                        .and_then(|root| refine(root.get_ref(), &span, message))
                        .unwrap_or((span.start, field));
                    let (l, c) = line_col(text, at);
                    (Some(l), Some(c), field)
                }
                None => (None, None, String::new()),
            };
            ScenarioError::Parse { line, column, field, message: message.to_string() }
        })?;
        check_lengths(text, &sc)?;
        sc.validate().map_err(|e| locate(e, text))?;
        Ok(sc)
    }

    /// Parses `text`, then applies `overrides` in order (each to the scenario's table, as
    /// [`Override::apply`] says) and parses and validates the result again after each, so an
    /// override is checked exactly as the same change written in the file would be. An
    /// error in the file itself carries its line; an override's error names its key
    /// ([`ScenarioError::Override`]).
    pub fn from_toml_with(text: &str, overrides: &[Override]) -> Result<Self, ScenarioError> {
        let mut sc = Self::from_toml(text)?;
        if overrides.is_empty() {
            return Ok(sc);
        }
        let mut table: toml::Table = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            line: None,
            column: None,
            field: String::new(),
            message: e.to_string(),
        })?;
        for o in overrides {
            let refused = |message: String| ScenarioError::Override { key: o.key.clone(), message };
            o.apply(&mut table).map_err(|e| refused(e.to_string()))?;
            let text = toml::to_string(&table).map_err(|e| refused(e.to_string()))?;
            sc = Self::from_toml(&text).map_err(|e| refused(override_message(e, &o.key)))?;
        }
        Ok(sc)
    }

    /// The scenario as TOML text, every override and preset change applied (what
    /// `omr-sim show` prints).
    pub fn to_toml(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError::Parse {
            line: None,
            column: None,
            field: String::new(),
            message: e.to_string(),
        })
    }

    /// A built-in scenario by name (see [`BUILTIN`]).
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        let text = builtin_source(name).ok_or_else(|| ScenarioError::UnknownScenario(name.to_string()))?;
        Self::from_toml(text)
    }

    /// The robot, with the scenario's payload if it gives one.
    pub fn robot(&self) -> Robot {
        let mut r = match &self.robot {
            RobotSpec::Preset(name) => Robot::preset(name).unwrap_or_else(Robot::walker),
            RobotSpec::Inline(r) => (**r).clone(),
        };
        if self.payload.is_some() {
            r.payload = self.payload;
        }
        r
    }

    /// The plant options for a run with `seed`.
    pub fn plant_options(&self, seed: u64) -> PlantOptions {
        PlantOptions {
            dt: self.dt,
            friction: self.friction,
            seed,
            substeps: self.substeps,
            sensors: self.sensors.clone(),
            disturbances: self.disturbances.clone(),
            events: self.events.clone(),
            walls: self.walls.clone(),
            floor: self.floor.clone(),
        }
    }

    /// Physics steps per control step (zero-order hold in between).
    pub fn control_ratio(&self) -> usize {
        match self.control_rate {
            Some(rate) => ((1.0 / (rate * self.dt)).round() as usize).max(1),
            None => 1,
        }
    }

    /// The control period, s: [`Self::control_ratio`] physics steps (what a controller
    /// built for this scenario is told its `dt` is).
    pub fn control_dt(&self) -> f64 {
        self.control_ratio() as f64 * self.dt
    }

    /// Number of physics steps of the whole run.
    pub fn steps(&self) -> u64 {
        (self.duration / self.dt).round() as u64
    }

    /// Start of the "after the transient" window, s.
    pub fn transient_end(&self) -> f64 {
        self.transient.unwrap_or(0.1 * self.duration)
    }

    /// Start pose and body velocity.
    pub fn initial_state(&self) -> (Vector3<f64>, Vector3<f64>) {
        let q0 = self.reference.at(0.0).q;
        let o = self.initial.offset;
        let v = self.initial.velocity;
        (q0 + Vector3::new(o[0], o[1], o[2]), Vector3::new(v[0], v[1], v[2]))
    }

    /// Checks every value; the error names the field (without a line: see [`Scenario::from_toml`]).
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let bad = |f: &str, r: &str| Err(ScenarioError::invalid(f, r));
        check_name(&self.name).map_err(|r| ScenarioError::invalid("name", r))?;
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return bad("duration", "must be positive and finite");
        }
        if self.duration > MAX_DURATION {
            return bad("duration", "at most a week (604800 s)");
        }
        if !(self.dt.is_finite() && self.dt > 0.0 && self.dt <= 0.1) {
            return bad("dt", "must be positive, at most 0.1 s");
        }
        if self.duration < self.dt {
            return bad("duration", "shorter than one step");
        }
        if self.duration / self.dt > MAX_STEPS {
            return Err(ScenarioError::invalid(
                "dt",
                format!(
                    "duration / dt = {:e} physics steps, at most {MAX_STEPS:e}: make `dt` at least duration / {MAX_STEPS:e} = {:e} s or `duration` shorter",
                    self.duration / self.dt,
                    self.duration / MAX_STEPS
                ),
            ));
        }
        if let Some(rate) = self.control_rate {
            if !(rate.is_finite() && rate > 0.0) {
                return bad("control_rate", "must be positive and finite");
            }
            let ratio = 1.0 / (rate * self.dt);
            if ratio < 1.0 - 1e-9 {
                return bad("control_rate", "above the physics rate 1 / dt");
            }
            if (ratio - ratio.round()).abs() > 1e-6 * ratio {
                return bad("control_rate", "the physics rate 1 / dt must be an integer multiple of it");
            }
        }
        if let Some(t) = self.transient {
            if !(t.is_finite() && t >= 0.0 && t < self.duration) {
                return bad("transient", "must be in [0, duration)");
            }
        }
        for (k, x) in self.initial.offset.iter().enumerate() {
            if !(x.is_finite() && x.abs() <= STATE_LIMIT) {
                return bad(&format!("initial.offset[{k}]"), "must be finite and at most 1e6");
            }
        }
        for (k, x) in self.initial.velocity.iter().enumerate() {
            if !(x.is_finite() && x.abs() <= STATE_LIMIT) {
                return bad(&format!("initial.velocity[{k}]"), "must be finite and at most 1e6");
            }
        }
        self.reference.validate().map_err(sim_to_field)?;
        self.timing.validate().map_err(sim_to_field)?;
        self.controller.validate()?;
        // The robot and the plant options, through the plant's own checks.
        let robot = self.robot();
        let inline = matches!(self.robot, RobotSpec::Inline(_));
        robot.validate().map_err(|e| match e {
            SimError::InvalidParameter { field, reason } => {
                let own = if field.starts_with("payload") { self.payload.is_none() } else { true };
                let prefix = if inline && own { "robot." } else { "" };
                ScenarioError::invalid(format!("{prefix}{field}"), reason)
            }
            e => ScenarioError::Sim(e),
        })?;
        crate::Plant::new(robot, self.plant_options(self.seed)).map_err(sim_to_field)?;
        // The start state, as the plant's reset checks it.
        let (q, v) = self.initial_state();
        if !(q.iter().chain(v.iter()).all(|x| x.is_finite() && x.abs() <= STATE_LIMIT)) {
            return bad("initial", "start state out of range");
        }
        Ok(())
    }
}

fn sim_to_field(e: SimError) -> ScenarioError {
    match e {
        SimError::InvalidParameter { field, reason } => ScenarioError::invalid(field, reason),
        e => ScenarioError::Sim(e),
    }
}

/// Refuses an array of the file longer or shorter than the fixed-length array it was read
/// into (serde fills `[f64; 3]` from the first three values and ignores the rest). The
/// scenario as read is serialized again and every array of the file compared with the
/// array at the same path: one rule for every fixed-length field (gains, offsets, bounds,
/// wheel positions, regions), present or future.
fn check_lengths(text: &str, sc: &Scenario) -> Result<(), ScenarioError> {
    use toml::de::DeValue;
    fn walk(
        input: &DeValue<'_>,
        start: usize,
        read: &toml::Value,
        path: &str,
        text: &str,
    ) -> Result<(), ScenarioError> {
        match (input, read) {
            (DeValue::Table(t), toml::Value::Table(r)) => {
                for (k, v) in t.iter() {
                    let key: &str = k.get_ref();
                    if let Some(rv) = r.get(key) {
                        let p = if path.is_empty() { key.to_string() } else { format!("{path}.{key}") };
                        walk(v.get_ref(), v.span().start, rv, &p, text)?;
                    }
                }
            }
            (DeValue::Array(a), toml::Value::Array(r)) => {
                if a.len() != r.len() {
                    // At the first value too many, or at the array when too short.
                    let at = a.get(r.len()).map_or(start, |v| v.span().start);
                    let (line, column) = line_col(text, at);
                    return Err(ScenarioError::Invalid {
                        field: path.to_string(),
                        reason: format!("{} values given, expected exactly {}", a.len(), r.len()),
                        line: Some(line),
                        column: Some(column),
                    });
                }
                for (i, (v, rv)) in a.iter().zip(r).enumerate() {
                    walk(v.get_ref(), v.span().start, rv, &format!("{path}[{i}]"), text)?;
                }
            }
            _ => {}
        }
        Ok(())
    }
    let (Ok(root), Ok(read)) = (toml::de::DeTable::parse(text), toml::Value::try_from(sc)) else {
        // Not reachable for a file toml just parsed into a scenario that serializes.
        return Ok(());
    };
    let root = DeValue::Table(root.into_inner());
    walk(&root, 0, &read, "", text)
}

/// A parse error that serde reports on a whole table (the fields of an internally tagged
/// enum such as `kind = { type = "step", wrench = [...] }` are buffered, and lose their
/// place): the value inside `span` that `message` is about, as (offset, path), when the
/// message identifies it: an array of the wrong length (`invalid length N`), a value of
/// the wrong type (`invalid type: string "x"`, `sequence`, ...), an unknown key. The
/// deepest such value, the first in the file among equals; `None` when the error is not
/// on a table or nothing in it matches.
fn refine(root: &toml::de::DeTable<'_>, span: &core::ops::Range<usize>, message: &str) -> Option<(usize, String)> {
    use toml::de::DeValue;
    enum Want<'m> {
        Len(usize),
        Kind(&'static str, Option<&'m str>),
        Key(&'m str),
    }
    let want = if let Some(rest) = message.strip_prefix("invalid length ") {
        Want::Len(rest.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok()?)
    } else if let Some(rest) = message.strip_prefix("invalid type: ") {
        let kinds = ["string", "integer", "floating point", "boolean", "sequence", "map"];
        let kind = kinds.into_iter().find(|k| rest.starts_with(k))?;
        // serde writes a string as `string "x"` (Debug-quoted): keep the quoted text.
        let quoted =
            (kind == "string").then(|| rest["string ".len().min(rest.len())..].split(", expected").next()).flatten();
        Want::Kind(kind, quoted)
    } else if let Some(rest) = message.strip_prefix("unknown field `") {
        Want::Key(rest.split('`').next()?)
    } else {
        return None;
    };
    fn kind_of(v: &DeValue<'_>) -> &'static str {
        match v {
            DeValue::String(_) => "string",
            DeValue::Integer(_) => "integer",
            DeValue::Float(_) => "floating point",
            DeValue::Boolean(_) => "boolean",
            DeValue::Array(_) => "sequence",
            DeValue::Table(_) => "map",
            DeValue::Datetime(_) => "datetime",
        }
    }
    struct Search<'w, 'm> {
        span: core::ops::Range<usize>,
        want: &'w Want<'m>,
        /// The table the error is reported on was found (only then is it refined).
        on_table: bool,
        best: Option<(usize, usize, String)>,
    }
    impl Search<'_, '_> {
        fn consider(&mut self, depth: usize, at: usize, path: &str) {
            if self.best.as_ref().is_none_or(|b| depth > b.0) {
                self.best = Some((depth, at, path.to_string()));
            }
        }
        /// `within`: below the table the error is reported on. A table opened by a
        /// `[header]` spans only its header, so its body is searched by structure, not
        /// by span.
        fn walk(&mut self, v: &toml::Spanned<DeValue<'_>>, path: &str, depth: usize, within: bool) {
            let s = v.span();
            let reported = s == self.span && matches!(v.get_ref(), DeValue::Table(_));
            if reported {
                self.on_table = true;
            }
            let inside = (within || s.start >= self.span.start && s.end <= self.span.end) && !reported;
            let within = within || reported;
            if inside {
                match (self.want, v.get_ref()) {
                    (Want::Len(n), DeValue::Array(a)) if a.len() == *n => self.consider(depth, s.start, path),
                    (Want::Kind(k, quoted), val) if kind_of(val) == *k => {
                        let same = match (quoted, val) {
                            (Some(q), DeValue::String(st)) => format!("{:?}", st.as_ref()) == *q,
                            _ => true,
                        };
                        if same {
                            self.consider(depth, s.start, path);
                        }
                    }
                    _ => {}
                }
            }
            match v.get_ref() {
                DeValue::Table(t) => {
                    for (k, c) in t.iter() {
                        let p =
                            if path.is_empty() { k.get_ref().to_string() } else { format!("{path}.{}", k.get_ref()) };
                        let ks = k.span();
                        if let Want::Key(name) = self.want {
                            let key_inside = within || ks.start >= self.span.start && ks.end <= self.span.end;
                            if k.get_ref() == name && key_inside {
                                self.consider(depth + 1, ks.start, &p);
                            }
                        }
                        self.walk(c, &p, depth + 1, within);
                    }
                }
                DeValue::Array(a) => {
                    for (i, c) in a.iter().enumerate() {
                        self.walk(c, &format!("{path}[{i}]"), depth + 1, within);
                    }
                }
                _ => {}
            }
        }
    }
    let mut search = Search { span: span.clone(), want: &want, on_table: false, best: None };
    for (k, v) in root.iter() {
        search.walk(v, k.get_ref(), 1, false);
    }
    if !search.on_table {
        return None;
    }
    search.best.map(|(_, at, path)| (at, path))
}

/// 1-based line and column (in characters) of byte offset `at`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = &text.as_bytes()[..at];
    let line = before.iter().filter(|b| **b == b'\n').count() + 1;
    let start = before.iter().rposition(|b| *b == b'\n').map_or(0, |p| p + 1);
    let col = text.get(start..at).map_or(at - start, |s| s.chars().count()) + 1;
    (line, col)
}

/// Adds the line and column of `field` in `text` to an `Invalid` error: the value's, or
/// that of the nearest enclosing key present in the file.
fn locate(e: ScenarioError, text: &str) -> ScenarioError {
    let ScenarioError::Invalid { field, reason, .. } = e else { return e };
    let span = toml::de::DeTable::parse(text).ok().and_then(|root| find_span(&root, &field));
    let (line, column) = match span {
        Some(at) => {
            let (l, c) = line_col(text, at);
            (Some(l), Some(c))
        }
        None => (None, None),
    };
    ScenarioError::Invalid { field, reason, line, column }
}

/// Byte offset of the deepest part of `path` (`a.b[2].c`) found in the document.
fn find_span(root: &toml::Spanned<toml::de::DeTable<'_>>, path: &str) -> Option<usize> {
    use toml::de::DeValue;
    enum Seg<'a> {
        Key(&'a str),
        Index(usize),
    }
    let mut segs = Vec::new();
    for part in path.split('.') {
        let mut it = part.split('[');
        if let Some(k) = it.next().filter(|k| !k.is_empty()) {
            segs.push(Seg::Key(k));
        }
        for idx in it {
            match idx.trim_end_matches(']').parse::<usize>() {
                Ok(i) => segs.push(Seg::Index(i)),
                Err(_) => break,
            }
        }
    }
    let mut table = Some(root.get_ref());
    let mut array: Option<&toml::de::DeArray<'_>> = None;
    let mut best = None;
    for seg in segs {
        let value = match (seg, table, array) {
            (Seg::Key(k), Some(t), _) => t.get(k),
            (Seg::Index(i), _, Some(a)) => a.get(i),
            _ => None,
        };
        let Some(value) = value else { break };
        best = Some(value.span().start);
        table = None;
        array = None;
        match value.get_ref() {
            DeValue::Table(t) => table = Some(t),
            DeValue::Array(a) => array = Some(a),
            _ => {}
        }
    }
    best
}

/// Path (`a.b[2].c`) of the innermost value whose span contains byte offset `at`. Every
/// value is searched: a table opened by a `[header]` does not span its body.
fn path_at(table: &toml::de::DeTable<'_>, at: usize) -> String {
    use toml::de::DeValue;
    /// Best (deepest) match below `v`, whose own path is `path`.
    fn walk(v: &toml::Spanned<DeValue<'_>>, at: usize, path: &str, depth: usize, best: &mut (usize, String)) {
        if v.span().contains(&at) && depth >= best.0 {
            *best = (depth, path.to_string());
        }
        match v.get_ref() {
            DeValue::Table(t) => {
                for (k, c) in t.iter() {
                    walk(c, at, &format!("{path}.{}", k.get_ref()), depth + 1, best);
                }
            }
            DeValue::Array(a) => {
                for (i, c) in a.iter().enumerate() {
                    walk(c, at, &format!("{path}[{i}]"), depth + 1, best);
                }
            }
            _ => {}
        }
    }
    let mut best = (0, String::new());
    for (k, v) in table.iter() {
        walk(v, at, k.get_ref(), 1, &mut best);
    }
    best.1
}
