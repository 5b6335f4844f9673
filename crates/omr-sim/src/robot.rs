//! Robot parameters (serde, TOML-ready) and the built-in presets.
//!
//! Units are SI throughout: kg, m, s, rad, N, N m. Every struct refuses unknown fields, so
//! a misspelt key in a scenario file is an error rather than a silently ignored default.

use omr_core::nalgebra::Vector3;
use omr_core::{WheelError, WheelLayout};
use serde::{Deserialize, Serialize};

use crate::error::{SimError, finite, non_negative, positive, within};

/// Standard gravity, m/s^2: the normal loads are `m g` shared among the wheels.
pub const GRAVITY: f64 = 9.81;

/// The most wheels a robot may have.
pub const MAX_WHEELS: usize = 6;

/// A planar omni-directional robot: chassis, wheels, motors, ground contact, payload.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// A name for logs.
    pub name: String,
    /// Chassis mass (everything that moves rigidly with the chassis, the wheels included), kg.
    pub mass: f64,
    /// Chassis yaw inertia about its center (the origin of the wheel layout), kg m^2.
    pub inertia: f64,
    /// Half length and half width of the chassis footprint (its collider against walls), m.
    pub footprint: [f64; 2],
    /// Where the wheels are and which way they push.
    pub wheels: WheelGeometry,
    /// The wheels themselves.
    pub wheel: Wheel,
    /// The wheel motors.
    pub motor: Motor,
    /// Wheel-ground contact.
    pub ground: Ground,
    /// A payload carried from the start, if any.
    #[serde(default)]
    pub payload: Option<Payload>,
}

/// Wheel arrangement, in the conventions of [`omr_core::wheels`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WheelGeometry {
    /// Four mecanum wheels (rollers at 45 degrees, "X" seen from above) at `(±lx, ±ly)`,
    /// in the order front-left, front-right, rear-left, rear-right.
    Mecanum {
        /// Half the wheelbase (center to axle, along x), m.
        lx: f64,
        /// Half the track (center to wheel, along y), m.
        ly: f64,
    },
    /// Omni wheels on a circle, driving tangentially.
    Omni {
        /// Mounting angles, degrees counter-clockwise from x (3 to [`MAX_WHEELS`] wheels).
        angles_deg: Vec<f64>,
        /// Radius of the circle, m.
        distance: f64,
    },
}

/// One wheel (all wheels are alike).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wheel {
    /// Rolling radius, m.
    pub radius: f64,
    /// Rotational inertia about the axle, with the motor rotor reflected through the gearbox, kg m^2.
    pub inertia: f64,
}

/// A wheel motor (all alike): torque limit, speed limit, optional first-order lag.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Largest torque at the wheel, N m.
    pub torque_max: f64,
    /// Wheel speed limit, rad/s (`inf` for none). The drive delivers full torque up to
    /// 90 % of it; motoring torque (same sign as the speed) then tapers linearly to zero at
    /// the limit. Braking torque is never reduced.
    pub speed_max: f64,
    /// Time constant of the torque response, s (0: the torque follows the command at once).
    #[serde(default)]
    pub lag: f64,
}

/// Wheel-ground contact. "Rim force" is `f` in omr-core's convention: the wheel pushes the
/// body with `f d` where `d` is its drive vector (for mecanum wheels `|d| = sqrt 2`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ground {
    /// Friction coefficient between wheel and floor (floor regions scale it).
    pub mu: f64,
    /// Rolling resistance coefficient (dimensionless): a rim force `c_rr N tanh(u / v_smooth)`
    /// against the ground speed `u` along the drive direction.
    pub rolling_coulomb: f64,
    /// Viscous rolling loss along the drive direction, rim force per rim speed, N s/m per wheel.
    pub rolling_viscous: f64,
    /// Viscous roller friction across the drive direction, N s/m per wheel.
    pub roller_viscous: f64,
    /// Speed scale of the tanh that smooths Coulomb rolling resistance, m/s.
    pub v_smooth: f64,
}

/// A load riding on the chassis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Mass, kg.
    pub mass: f64,
    /// Yaw inertia about its own center of mass, kg m^2.
    pub inertia: f64,
    /// Position of its center of mass in the chassis frame, m.
    pub offset: [f64; 2],
    /// How it is held.
    #[serde(default)]
    pub mount: Mount,
}

/// How a payload is attached to the chassis.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Mount {
    /// Rigidly (a rapier fixed joint).
    #[default]
    Fixed,
    /// Through a spring-damper in x, y and yaw about the mount point: a load that sways.
    Spring {
        /// Stiffness `[N/m, N/m, N m/rad]`.
        stiffness: [f64; 3],
        /// Damping `[N s/m, N s/m, N m s/rad]`.
        damping: [f64; 3],
    },
}

/// The accepted range of each robot parameter and of the plant's step, `(min, max)`
/// inclusive: the ranges in which the plant is tested physically sane (a constant push
/// never reverses the robot or makes energy, a coasting robot never speeds up or turns
/// back: `tests/it/physical_sanity.rs`, each end of each range and random combinations).
/// They are wide (a 10 g toy to a 10 t cart); a value outside is refused by
/// [`Robot::validate`] and [`crate::Plant::new`] with [`SimError::InvalidParameter`], which
/// names the field, the value and the range.
pub mod limits {
    /// Chassis mass, kg.
    pub const MASS: (f64, f64) = (1e-2, 1e4);
    /// Chassis yaw inertia, kg m^2.
    pub const INERTIA: (f64, f64) = (1e-6, 1e4);
    /// Footprint half-extents and wheel offsets, m.
    pub const LENGTH: (f64, f64) = (1e-3, 10.0);
    /// Wheel radius, m.
    pub const WHEEL_RADIUS: (f64, f64) = (1e-3, 1.0);
    /// Wheel inertia, kg m^2.
    pub const WHEEL_INERTIA: (f64, f64) = (1e-8, 10.0);
    /// Motor torque limit, N m.
    pub const TORQUE_MAX: (f64, f64) = (1e-4, 1e4);
    /// Motor speed limit, rad/s (or `inf`: none).
    pub const SPEED_MAX: (f64, f64) = (0.1, 1e4);
    /// Motor lag, s.
    pub const LAG: (f64, f64) = (0.0, 10.0);
    /// Friction coefficient (before floor regions scale it).
    pub const MU: (f64, f64) = (0.0, 10.0);
    /// Rolling resistance coefficient.
    pub const ROLLING_COULOMB: (f64, f64) = (0.0, 1.0);
    /// Viscous rolling loss and roller friction, N s/m per wheel.
    pub const VISCOUS: (f64, f64) = (0.0, 1e6);
    /// Speed scale of the Coulomb term's tanh, m/s.
    pub const V_SMOOTH: (f64, f64) = (1e-6, 1.0);
    /// Physics step, s.
    pub const DT: (f64, f64) = (1e-6, 0.1);
}

/// The names [`Robot::preset`] knows.
pub const PRESETS: [&str; 4] = ["walker", "paper", "youbot", "rosbot-xl"];

impl Robot {
    /// A preset by name (see [`PRESETS`]).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "walker" => Some(Self::walker()),
            "paper" => Some(Self::paper()),
            "youbot" => Some(Self::youbot()),
            "rosbot-xl" => Some(Self::rosbot_xl()),
            _ => None,
        }
    }

    /// A walker-class mecanum robot carrying a user, for the paper's scenarios. The numbers
    /// are chosen, not measured: see the crate docs ("Presets") for the reasoning.
    pub fn walker() -> Self {
        Self {
            name: "walker".into(),
            mass: 90.0,
            inertia: 7.0,
            footprint: [0.35, 0.30],
            wheels: WheelGeometry::Mecanum { lx: 0.25, ly: 0.22 },
            wheel: Wheel { radius: 0.0762, inertia: 0.01 },
            motor: Motor { torque_max: 7.0, speed_max: 20.0, lag: 0.0 },
            ground: Ground::indoor(),
            payload: None,
        }
    }

    /// The plant of the paper's eq. 1: inertia, Coriolis and a viscous friction matrix
    /// `D`, nothing else. The paper gives none of its numbers (mass, inertia, geometry,
    /// motors, `D`); this is the [`walker`](Self::walker) with its Coulomb rolling
    /// resistance (`ground.rolling_coulomb`, about 18 N at speed) set to zero, so that its
    /// only wheel-ground losses are viscous (`rolling_viscous` 1 N s/m and `roller_viscous`
    /// 2 N s/m per wheel, which make eq. 1's `D` positive definite). The wheels still slip
    /// above `mu`, which the paper's speeds never reach.
    pub fn paper() -> Self {
        Self { name: "paper".into(), ground: Ground { rolling_coulomb: 0.0, ..Ground::indoor() }, ..Self::walker() }
    }

    /// The KUKA youBot base (mecanum).
    pub fn youbot() -> Self {
        Self {
            name: "youbot".into(),
            mass: 22.0,
            inertia: 3.683,
            footprint: [0.285, 0.18],
            wheels: WheelGeometry::Mecanum { lx: 0.228, ly: 0.158 },
            wheel: Wheel { radius: 0.0475, inertia: 0.005 },
            motor: Motor { torque_max: 30.0, speed_max: 10.0, lag: 0.0 },
            ground: Ground::indoor(),
            payload: None,
        }
    }

    /// The Husarion ROSbot XL with its mecanum wheels.
    pub fn rosbot_xl() -> Self {
        Self {
            name: "rosbot-xl".into(),
            mass: 5.0,
            inertia: 0.09,
            footprint: [0.166, 0.142],
            wheels: WheelGeometry::Mecanum { lx: 0.085, ly: 0.135 },
            wheel: Wheel { radius: 0.05, inertia: 4e-4 },
            motor: Motor { torque_max: 1.5, speed_max: 30.0, lag: 0.0 },
            ground: Ground::indoor(),
            payload: None,
        }
    }

    /// The preset `name` with some of its fields changed: `fields`, any subset of a robot
    /// table (`{ ground = { rolling_coulomb = 0.0 } }`), merged into the preset's own table
    /// (nested tables merge, arrays replace: [`crate::overrides::merge`]) and read as a robot.
    /// Not validated (call [`Robot::validate`]); an unknown preset or a field a robot does not
    /// have is an error naming it.
    pub fn with_fields(name: &str, fields: toml::Table) -> Result<Self, toml::de::Error> {
        let base = Self::preset(name).ok_or_else(|| {
            <toml::de::Error as serde::de::Error>::custom(format!(
                "unknown robot preset `{name}`, expected one of {}",
                PRESETS.join(", ")
            ))
        })?;
        let mut table =
            toml::Table::try_from(&base).map_err(|e| <toml::de::Error as serde::de::Error>::custom(e.to_string()))?;
        crate::overrides::merge(&mut table, fields);
        toml::Value::Table(table).try_into()
    }

    /// Number of wheels.
    pub fn wheel_count(&self) -> usize {
        match &self.wheels {
            WheelGeometry::Mecanum { .. } => 4,
            WheelGeometry::Omni { angles_deg, .. } => angles_deg.len(),
        }
    }

    /// Checks every parameter; the error names the first one out of its domain, and for a
    /// value outside [`limits`] the accepted range.
    pub fn validate(&self) -> Result<(), SimError> {
        use limits as l;
        within("mass", self.mass, l::MASS, "kg")?;
        within("inertia", self.inertia, l::INERTIA, "kg m^2")?;
        within("footprint[0]", self.footprint[0], l::LENGTH, "m")?;
        within("footprint[1]", self.footprint[1], l::LENGTH, "m")?;
        match &self.wheels {
            WheelGeometry::Mecanum { lx, ly } => {
                within("wheels.lx", *lx, l::LENGTH, "m")?;
                within("wheels.ly", *ly, l::LENGTH, "m")?;
            }
            WheelGeometry::Omni { angles_deg, distance } => {
                if !(3..=MAX_WHEELS).contains(&angles_deg.len()) {
                    return Err(SimError::param("wheels.angles_deg", "needs 3 to 6 wheels"));
                }
                for a in angles_deg {
                    finite("wheels.angles_deg", *a)?;
                }
                within("wheels.distance", *distance, l::LENGTH, "m")?;
            }
        }
        within("wheel.radius", self.wheel.radius, l::WHEEL_RADIUS, "m")?;
        within("wheel.inertia", self.wheel.inertia, l::WHEEL_INERTIA, "kg m^2")?;
        within("motor.torque_max", self.motor.torque_max, l::TORQUE_MAX, "N m")?;
        if self.motor.speed_max.is_nan() || self.motor.speed_max <= 0.0 {
            return Err(SimError::param("motor.speed_max", "must be positive (inf for no limit)"));
        }
        if self.motor.speed_max.is_finite() {
            within("motor.speed_max", self.motor.speed_max, l::SPEED_MAX, "rad/s (or inf for no limit)")?;
        }
        within("motor.lag", self.motor.lag, l::LAG, "s")?;
        self.ground.validate("ground")?;
        if let Some(p) = &self.payload {
            p.validate("payload")?;
        }
        Layout::new(self).map_err(|e| match e {
            SimError::Layout(WheelError::Singular) => SimError::param("wheels", "cannot produce every body wrench"),
            e => e,
        })?;
        Ok(())
    }
}

impl Ground {
    /// Rubber or polyurethane rollers on a hard indoor floor: `mu = 0.6`, `c_rr = 0.02`,
    /// 1 N s/m viscous rolling loss and 2 N s/m roller friction per wheel, tanh scale 1 cm/s.
    pub fn indoor() -> Self {
        Self { mu: 0.6, rolling_coulomb: 0.02, rolling_viscous: 1.0, roller_viscous: 2.0, v_smooth: 0.01 }
    }

    pub(crate) fn validate(&self, at: &str) -> Result<(), SimError> {
        use limits as l;
        within(&format!("{at}.mu"), self.mu, l::MU, "")?;
        within(&format!("{at}.rolling_coulomb"), self.rolling_coulomb, l::ROLLING_COULOMB, "")?;
        within(&format!("{at}.rolling_viscous"), self.rolling_viscous, l::VISCOUS, "N s/m")?;
        within(&format!("{at}.roller_viscous"), self.roller_viscous, l::VISCOUS, "N s/m")?;
        within(&format!("{at}.v_smooth"), self.v_smooth, l::V_SMOOTH, "m/s")
    }
}

impl Payload {
    pub(crate) fn validate(&self, at: &str) -> Result<(), SimError> {
        within(&format!("{at}.mass"), self.mass, limits::MASS, "kg")?;
        within(&format!("{at}.inertia"), self.inertia, limits::INERTIA, "kg m^2")?;
        let reach = (-limits::LENGTH.1, limits::LENGTH.1);
        within(&format!("{at}.offset[0]"), self.offset[0], reach, "m")?;
        within(&format!("{at}.offset[1]"), self.offset[1], reach, "m")?;
        if let Mount::Spring { stiffness, damping } = &self.mount {
            for k in 0..3 {
                positive(&format!("{at}.mount.stiffness[{k}]"), stiffness[k])?;
                non_negative(&format!("{at}.mount.damping[{k}]"), damping[k])?;
            }
        }
        Ok(())
    }
}

/// omr-core's layout for the robot's wheel count.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(try_from = "LayoutData", into = "LayoutData")]
pub(crate) enum AnyLayout {
    W3(WheelLayout<f64, 3>),
    W4(WheelLayout<f64, 4>),
    W5(WheelLayout<f64, 5>),
    W6(WheelLayout<f64, 6>),
}

impl AnyLayout {
    /// Direction-keeping allocation of a body wrench (omr-core's `allocate`): the torques
    /// into the first `N` entries of `out`, and the scale.
    pub fn allocate(&self, tau: &Vector3<f64>, out: &mut [f64; MAX_WHEELS]) -> f64 {
        fn go<const N: usize>(l: &WheelLayout<f64, N>, tau: &Vector3<f64>, out: &mut [f64; MAX_WHEELS]) -> f64 {
            let a = l.allocate(tau);
            for (o, t) in out.iter_mut().zip(a.torques.iter()) {
                *o = *t;
            }
            a.scale
        }
        match self {
            AnyLayout::W3(l) => go(l, tau, out),
            AnyLayout::W4(l) => go(l, tau, out),
            AnyLayout::W5(l) => go(l, tau, out),
            AnyLayout::W6(l) => go(l, tau, out),
        }
    }

    /// [`WheelLayout::with_available`] with the first `N` entries of `available`.
    pub fn with_available(&self, available: &[bool; MAX_WHEELS]) -> Result<AnyLayout, WheelError> {
        fn go<const N: usize>(
            l: &WheelLayout<f64, N>,
            a: &[bool; MAX_WHEELS],
        ) -> Result<WheelLayout<f64, N>, WheelError> {
            l.with_available(core::array::from_fn(|i| a[i]))
        }
        Ok(match self {
            AnyLayout::W3(l) => AnyLayout::W3(go(l, available)?),
            AnyLayout::W4(l) => AnyLayout::W4(go(l, available)?),
            AnyLayout::W5(l) => AnyLayout::W5(go(l, available)?),
            AnyLayout::W6(l) => AnyLayout::W6(go(l, available)?),
        })
    }
}

/// The wheel geometry the plant works with: positions and drive vectors from
/// [`omr_core::WheelLayout`], padded to [`MAX_WHEELS`].
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(try_from = "LayoutData", into = "LayoutData")]
pub(crate) struct Layout {
    pub n: usize,
    pub radius: f64,
    pub pos: [[f64; 2]; MAX_WHEELS],
    pub drive: [[f64; 2]; MAX_WHEELS],
    /// Columns of B: `[dx, dy, px dy - py dx]`.
    pub b: [[f64; 3]; MAX_WHEELS],
    pub core: AnyLayout,
}

/// What a [`Layout`] is made from, for plant snapshots: the matrices are rebuilt from it by
/// omr-core's `WheelLayout::new` (the constructor `Layout::new` ends in too), so they are
/// the same bits.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub(crate) struct LayoutData {
    n: usize,
    radius: f64,
    torque_max: f64,
    pos: [[f64; 2]; MAX_WHEELS],
    drive: [[f64; 2]; MAX_WHEELS],
}

impl From<Layout> for LayoutData {
    fn from(l: Layout) -> Self {
        l.core.into()
    }
}

impl From<AnyLayout> for LayoutData {
    fn from(core: AnyLayout) -> Self {
        let l = Layout::from_core(core, 0.0);
        let (radius, torque_max) = match &core {
            AnyLayout::W3(c) => (c.radius(), c.torque_max()),
            AnyLayout::W4(c) => (c.radius(), c.torque_max()),
            AnyLayout::W5(c) => (c.radius(), c.torque_max()),
            AnyLayout::W6(c) => (c.radius(), c.torque_max()),
        };
        Self { n: l.n, radius, torque_max, pos: l.pos, drive: l.drive }
    }
}

impl TryFrom<LayoutData> for Layout {
    type Error = String;
    fn try_from(d: LayoutData) -> Result<Self, String> {
        let r = d.radius;
        Ok(Self::from_core(AnyLayout::try_from(d)?, r))
    }
}

impl TryFrom<LayoutData> for AnyLayout {
    type Error = String;
    fn try_from(d: LayoutData) -> Result<Self, String> {
        fn take<const N: usize>(a: &[[f64; 2]; MAX_WHEELS]) -> [[f64; 2]; N] {
            core::array::from_fn(|i| a[i])
        }
        let (p, dr, r, t) = (&d.pos, &d.drive, d.radius, d.torque_max);
        let e = |e: WheelError| format!("wheel layout: {e:?}");
        let core = match d.n {
            3 => AnyLayout::W3(WheelLayout::new(take(p), take(dr), r, t).map_err(e)?),
            4 => AnyLayout::W4(WheelLayout::new(take(p), take(dr), r, t).map_err(e)?),
            5 => AnyLayout::W5(WheelLayout::new(take(p), take(dr), r, t).map_err(e)?),
            6 => AnyLayout::W6(WheelLayout::new(take(p), take(dr), r, t).map_err(e)?),
            n => return Err(format!("wheel layout: {n} wheels (3 to 6)")),
        };
        Ok(core)
    }
}

impl Layout {
    pub fn new(robot: &Robot) -> Result<Self, SimError> {
        let (r, tmax) = (robot.wheel.radius, robot.motor.torque_max);
        let core = match &robot.wheels {
            WheelGeometry::Mecanum { lx, ly } => AnyLayout::W4(WheelLayout::mecanum(*lx, *ly, r, tmax)?),
            WheelGeometry::Omni { angles_deg, distance } => {
                let a = |i: usize| angles_deg[i].to_radians();
                match angles_deg.len() {
                    3 => AnyLayout::W3(WheelLayout::omni([a(0), a(1), a(2)], *distance, r, tmax)?),
                    4 => AnyLayout::W4(WheelLayout::omni([a(0), a(1), a(2), a(3)], *distance, r, tmax)?),
                    5 => AnyLayout::W5(WheelLayout::omni([a(0), a(1), a(2), a(3), a(4)], *distance, r, tmax)?),
                    6 => AnyLayout::W6(WheelLayout::omni([a(0), a(1), a(2), a(3), a(4), a(5)], *distance, r, tmax)?),
                    _ => return Err(SimError::param("wheels.angles_deg", "needs 3 to 6 wheels")),
                }
            }
        };
        Ok(Self::from_core(core, r))
    }

    /// The padded copy of omr-core's layout `core` (wheel radius `r`).
    fn from_core(core: AnyLayout, r: f64) -> Self {
        let (p, d): (&[[f64; 2]], &[[f64; 2]]) = match &core {
            AnyLayout::W3(l) => (l.positions(), l.drive()),
            AnyLayout::W4(l) => (l.positions(), l.drive()),
            AnyLayout::W5(l) => (l.positions(), l.drive()),
            AnyLayout::W6(l) => (l.positions(), l.drive()),
        };
        let n = p.len();
        let mut out = Self {
            n,
            radius: r,
            pos: [[0.0; 2]; MAX_WHEELS],
            drive: [[0.0; 2]; MAX_WHEELS],
            b: [[0.0; 3]; MAX_WHEELS],
            core,
        };
        for i in 0..n {
            out.pos[i] = p[i];
            out.drive[i] = d[i];
            let ([px, py], [dx, dy]) = (p[i], d[i]);
            out.b[i] = [dx, dy, px * dy - py * dx];
        }
        out
    }

    /// Direction-keeping allocation of a body wrench (omr-core's `allocate`): torques and scale.
    pub fn allocate(&self, tau: &Vector3<f64>, out: &mut [f64; MAX_WHEELS]) -> f64 {
        self.core.allocate(tau, out)
    }

    /// Least-squares odometry (omr-core's `body_velocity`).
    pub fn body_velocity(&self, w: &[f64; MAX_WHEELS]) -> Vector3<f64> {
        macro_rules! go {
            ($l:expr, $n:literal) => {{
                let mut v = omr_core::nalgebra::SVector::<f64, $n>::zeros();
                for i in 0..$n {
                    v[i] = w[i];
                }
                $l.body_velocity(&v)
            }};
        }
        match &self.core {
            AnyLayout::W3(l) => go!(l, 3),
            AnyLayout::W4(l) => go!(l, 4),
            AnyLayout::W5(l) => go!(l, 5),
            AnyLayout::W6(l) => go!(l, 6),
        }
    }
}
