//! The plant: a rapier2d-f64 world with the chassis, an optional payload, walls, and the
//! wheel-ground model that turns wheel torques into forces at the contact points.

use omr_core::nalgebra::Vector3;
use rapier2d_f64::prelude::{
    ColliderBuilder, FixedJointBuilder, GenericJoint, GenericJointBuilder, JointAxesMask, JointAxis, MassProperties,
    MotorModel, PhysicsWorld, Pose, RigidBodyBuilder, RigidBodyHandle, Rotation, Vector,
};
use serde::{Deserialize, Serialize};

use crate::disturbance::{Action, Disturbance, DisturbanceState, Event, WheelFault, derate_scale, total_wrench};
use crate::error::{SimError, finite, positive, within};
use crate::robot::{AnyLayout, GRAVITY, Ground, Layout, MAX_WHEELS, Mount, Payload, Robot};
use crate::sensors::{Measurement, SensorOptions, Sensors, Truth};
use crate::wheel_model::{
    Piece, inverse_spd3, inverse3, invert_free, motor_envelope, normal_loads, rolling_secant, solve_traction,
};

/// Largest magnitude accepted for a wheel torque (N m) or a wrench component (N, N m):
/// beyond it the input is refused as [`SimError::OutOfRange`]. Torques within it are then
/// clamped to the motor's limit as usual.
pub const INPUT_LIMIT: f64 = 1e9;

/// Largest magnitude accepted for a pose or velocity component in [`Plant::reset`].
pub const STATE_LIMIT: f64 = 1e6;

/// Version of [`Plant::snapshot`]'s format (the plant's fields and rapier's world).
pub const SNAPSHOT_VERSION: u32 = 1;

/// How many times one step may move a motor to the next piece of its envelope (full
/// torque, taper, off) when the end-of-step wheel speed lands on another piece than the one
/// the step was solved on; after the last, the step keeps its last solution.
pub const MOTOR_PIECE_TRIES: usize = 3;

/// What one step's traction solve gives the chassis and the wheel state (per wheel).
struct Traction {
    /// Rim force along the drive direction, N.
    force: [f64; MAX_WHEELS],
    /// Whether the wheel is at its friction limit.
    slipping: [bool; MAX_WHEELS],
    /// Rolling and roller losses, chassis frame, N.
    loss: [[f64; 2]; MAX_WHEELS],
    /// Friction coefficient under the wheel.
    mu: [f64; MAX_WHEELS],
}

/// A static wall: a rectangle in the world.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// Centre, m.
    pub center: [f64; 2],
    /// Half length and half width, m.
    pub half_extents: [f64; 2],
    /// Rotation, rad.
    #[serde(default)]
    pub angle: f64,
}

/// An axis-aligned floor region that scales the friction coefficient (ice, carpet).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorRegion {
    /// Lower-left corner, m.
    pub min: [f64; 2],
    /// Upper-right corner, m.
    pub max: [f64; 2],
    /// Factor on `mu` for wheels touching the floor inside (e.g. 0.1 for ice).
    pub mu_scale: f64,
}

impl FloorRegion {
    pub(crate) fn validate(&self, at: &str) -> Result<(), SimError> {
        for k in 0..2 {
            finite(&format!("{at}.min[{k}]"), self.min[k])?;
            finite(&format!("{at}.max[{k}]"), self.max[k])?;
            if self.max[k] <= self.min[k] {
                return Err(SimError::param(format!("{at}.max[{k}]"), "must be greater than min"));
            }
        }
        crate::error::non_negative(&format!("{at}.mu_scale"), self.mu_scale)
    }

    fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.min[0] && p[0] <= self.max[0] && p[1] >= self.min[1] && p[1] <= self.max[1]
    }
}

impl Wall {
    fn validate(&self, at: &str) -> Result<(), SimError> {
        for k in 0..2 {
            finite(&format!("{at}.center[{k}]"), self.center[k])?;
            positive(&format!("{at}.half_extents[{k}]"), self.half_extents[k])?;
        }
        finite(&format!("{at}.angle"), self.angle)
    }
}

/// How the plant runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantOptions {
    /// Physics step, s.
    pub dt: f64,
    /// `false`: ideal wheels (no losses, no traction limit; the wheel force is exactly
    /// `(t / r) d`, the wheel speed follows the ground).
    pub friction: bool,
    /// Seed of every random stream (disturbances, sensor noise).
    pub seed: u64,
    /// rapier's solver substeps per step (`num_solver_iterations`): more is more accurate
    /// (position error scales with `dt / substeps`) and slower.
    pub substeps: usize,
    /// Sensors.
    pub sensors: SensorOptions,
    /// Disturbance wrenches, summed.
    pub disturbances: Vec<Disturbance>,
    /// Timed events.
    pub events: Vec<Event>,
    /// Static walls.
    pub walls: Vec<Wall>,
    /// Floor regions; a later region wins where they overlap.
    pub floor: Vec<FloorRegion>,
}

impl Default for PlantOptions {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            friction: true,
            seed: 0,
            substeps: 1,
            sensors: SensorOptions::default(),
            disturbances: Vec::new(),
            events: Vec::new(),
            walls: Vec::new(),
            floor: Vec::new(),
        }
    }
}

impl PlantOptions {
    fn validate(&self, wheels: usize) -> Result<(), SimError> {
        within("dt", self.dt, crate::robot::limits::DT, "s")?;
        if !(1..=16).contains(&self.substeps) {
            return Err(SimError::param("substeps", "1 to 16"));
        }
        self.sensors.validate()?;
        for (i, d) in self.disturbances.iter().enumerate() {
            d.validate(&format!("disturbances[{i}]"))?;
        }
        for (i, e) in self.events.iter().enumerate() {
            e.validate(&format!("events[{i}]"), wheels)?;
        }
        for (i, w) in self.walls.iter().enumerate() {
            w.validate(&format!("walls[{i}]"))?;
        }
        for (i, f) in self.floor.iter().enumerate() {
            f.validate(&format!("floor[{i}]"))?;
        }
        Ok(())
    }
}

/// One wheel's state after a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WheelState {
    /// Torque commanded, N m.
    pub command: f64,
    /// Torque the motor delivered (limits, speed envelope, lag, faults applied), N m.
    pub torque: f64,
    /// Wheel speed, rad/s.
    pub speed: f64,
    /// Wheel angle, rad (integral of the speed).
    pub angle: f64,
    /// Slip: rim speed minus the ground speed along the drive direction (rim units), m/s.
    pub slip: f64,
    /// The traction force was at its friction limit during the step.
    pub slipping: bool,
    /// Normal load, N.
    pub normal: f64,
    /// Friction coefficient under the wheel (floor regions applied).
    pub mu: f64,
    /// Rim force the ground exerted through the wheel (`f` in omr-core's convention), N.
    pub force: f64,
    /// Fault.
    pub fault: WheelFault,
    /// The fault has been reported: the allocation leaves the wheel out.
    pub reported: bool,
}

/// The payload's state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PayloadState {
    /// Pose of its centre of mass, world frame.
    pub q: Vector3<f64>,
    /// Position of its centre of mass in the chassis frame, m.
    pub offset: [f64; 2],
    /// Mass, kg.
    pub mass: f64,
}

/// The plant's true state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Time, s.
    pub t: f64,
    /// Steps since the last reset.
    pub step: u64,
    /// Pose `[x, y, phi]`, world frame, heading unwrapped (continuous).
    pub q: Vector3<f64>,
    /// Body velocity `[vx, vy, omega]` of the chassis centre, chassis frame.
    pub v: Vector3<f64>,
    /// Wheel states (first `wheel_count`).
    pub wheels: [WheelState; MAX_WHEELS],
    /// Number of wheels.
    pub wheel_count: usize,
    /// Disturbance wrench applied during the last step, chassis frame.
    pub disturbance: Vector3<f64>,
    /// Wrench the wheel-ground contacts exerted during the last step (traction, rolling and
    /// roller losses), chassis frame.
    pub wheel_wrench: Vector3<f64>,
    /// Scale of the last wrench allocation (1: none; see [`Plant::step_wrench`]).
    pub allocation_scale: f64,
    /// The centre of mass is outside what the wheels can carry (some normal load clamped to 0).
    pub tipping: bool,
    /// The payload, if one rides.
    pub payload: Option<PayloadState>,
}

impl State {
    /// The wheels, `wheel_count` of them.
    pub fn wheels(&self) -> &[WheelState] {
        &self.wheels[..self.wheel_count]
    }
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct PayloadBody {
    body: RigidBodyHandle,
    params: Payload,
}

/// The simulated robot. See the crate docs for the model.
///
/// Serde gives the whole state, rapier's world included (its `serde-serialize` feature), so
/// a plant restored from [`Plant::snapshot`] continues bit for bit; only the wheel layout's
/// matrices are recomputed, from the stored geometry by the same code.
#[derive(Serialize, Deserialize)]
pub struct Plant {
    robot: Robot,
    opts: PlantOptions,
    layout: Layout,
    world: PhysicsWorld,
    chassis: RigidBodyHandle,
    payload: Option<PayloadBody>,
    floor: Vec<FloorRegion>,
    events: Vec<Event>,
    next_event: usize,
    dist: Vec<DisturbanceState>,
    sensors: Sensors,
    /// Wheel speed, angle, delivered torque, rim force (also the solver's warm start).
    w: [f64; MAX_WHEELS],
    angle: [f64; MAX_WHEELS],
    torque: [f64; MAX_WHEELS],
    force: [f64; MAX_WHEELS],
    faults: [WheelFault; MAX_WHEELS],
    /// Faults the motor drivers have reported, and reports still to come (time, wheel).
    reported: [bool; MAX_WHEELS],
    pending_reports: Vec<(f64, usize)>,
    /// The allocation with every wheel, for when reports are withdrawn.
    nominal: AnyLayout,
    /// Fraction of the rated motor torque the motors can deliver ([`Action::MotorDerate`]).
    torque_scale: f64,
    /// The floor under the wheels ([`Action::Ground`]; the robot's own after a reset).
    ground: Ground,
    /// `B_i^T M^-1 B_j` (chassis, plus a rigidly mounted payload).
    btmb: [[f64; MAX_WHEELS]; MAX_WHEELS],
    /// The traction solve's matrix for the current faults, which wheels it solves for, and
    /// the inverse of its free block (the fast path when no wheel reaches its limit).
    a_mat: [[f64; MAX_WHEELS]; MAX_WHEELS],
    a_inv: Option<[[f64; MAX_WHEELS]; MAX_WHEELS]>,
    /// Normal loads and the tipping flag, while they cannot change.
    loads: Option<([f64; MAX_WHEELS], bool)>,
    free: [bool; MAX_WHEELS],
    minv: [[f64; 3]; 3],
    /// `|d_i|`.
    dnorm: [f64; MAX_WHEELS],
    lag_alpha: f64,
    step: u64,
    /// Rapier's last heading (wrapped) and the unwrapped one.
    last_angle: f64,
    phi: f64,
    state: State,
    diverged: bool,
}

impl core::fmt::Debug for Plant {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Plant").field("robot", &self.robot.name).field("state", &self.state).finish_non_exhaustive()
    }
}

fn check_vec(what: &'static str, x: &[f64], limit: f64) -> Result<(), SimError> {
    for (index, &value) in x.iter().enumerate() {
        if !value.is_finite() {
            return Err(SimError::NonFinite { what, index });
        }
        if value.abs() > limit {
            return Err(SimError::OutOfRange { what, index, value, limit });
        }
    }
    Ok(())
}

impl Plant {
    /// Validates `robot` and `options` and builds the plant at rest at the origin.
    pub fn new(robot: Robot, options: PlantOptions) -> Result<Self, SimError> {
        robot.validate()?;
        let layout = Layout::new(&robot)?;
        options.validate(layout.n)?;
        let mut dnorm = [1.0; MAX_WHEELS];
        for i in 0..layout.n {
            dnorm[i] = layout.drive[i][0].hypot(layout.drive[i][1]);
        }
        let mut events = options.events.clone();
        events.sort_by(|a, b| a.at.total_cmp(&b.at));
        let lag_alpha = if robot.motor.lag > 0.0 { 1.0 - (-options.dt / robot.motor.lag).exp() } else { 1.0 };
        let sensors = Sensors::new(&options.sensors, options.seed, layout.n);
        let mut plant = Self {
            nominal: layout.core,
            reported: [false; MAX_WHEELS],
            pending_reports: Vec::new(),
            layout,
            world: PhysicsWorld::default(),
            chassis: RigidBodyHandle::invalid(),
            payload: None,
            floor: Vec::new(),
            events,
            next_event: 0,
            dist: Vec::new(),
            sensors,
            w: [0.0; MAX_WHEELS],
            angle: [0.0; MAX_WHEELS],
            torque: [0.0; MAX_WHEELS],
            force: [0.0; MAX_WHEELS],
            faults: [WheelFault::None; MAX_WHEELS],
            torque_scale: 1.0,
            ground: robot.ground,
            btmb: [[0.0; MAX_WHEELS]; MAX_WHEELS],
            a_mat: [[0.0; MAX_WHEELS]; MAX_WHEELS],
            a_inv: None,
            loads: None,
            free: [false; MAX_WHEELS],
            minv: [[0.0; 3]; 3],
            dnorm,
            lag_alpha,
            step: 0,
            last_angle: 0.0,
            phi: 0.0,
            state: State {
                t: 0.0,
                step: 0,
                q: Vector3::zeros(),
                v: Vector3::zeros(),
                wheels: [WheelState::default(); MAX_WHEELS],
                wheel_count: 0,
                disturbance: Vector3::zeros(),
                wheel_wrench: Vector3::zeros(),
                allocation_scale: 1.0,
                tipping: false,
                payload: None,
            },
            diverged: false,
            robot,
            opts: options,
        };
        plant.rebuild(&Vector3::zeros(), &Vector3::zeros());
        Ok(plant)
    }

    /// The whole plant as bytes (CBOR of every field, rapier's world included):
    /// [`Plant::from_snapshot`] gives back a plant that continues bit for bit as this one
    /// would. Version [`SNAPSHOT_VERSION`]; not meant as an archive format across versions.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 * 1024);
        out.extend_from_slice(&SNAPSHOT_VERSION.to_le_bytes());
        // Writing into a Vec cannot fail, and every field serializes (no maps with non-string
        // keys, no untagged data): an error here would be a bug, reported as an empty snapshot
        // that `from_snapshot` refuses rather than a panic.
        if ciborium::into_writer(self, &mut out).is_err() {
            out.clear();
        }
        out
    }

    /// A plant from [`Plant::snapshot`]'s bytes. Refused ([`SimError::Snapshot`]) if the
    /// bytes are not a snapshot of this version, are truncated, or describe a plant that
    /// [`Plant::new`] could not have built (the robot and options are validated again, and
    /// every index the plant uses is checked), or hold a physics world that cannot take a
    /// step (a trial step of a second copy, rapier's panics caught). A panic inside rapier
    /// in a later step becomes [`SimError::Diverged`] rather than unwinding.
    pub fn from_snapshot(bytes: &[u8]) -> Result<Self, SimError> {
        let bad = |m: String| SimError::Snapshot(m);
        let (version, body) = bytes.split_at_checked(4).ok_or_else(|| bad("truncated".into()))?;
        let version = u32::from_le_bytes([version[0], version[1], version[2], version[3]]);
        if version != SNAPSHOT_VERSION {
            return Err(bad(format!("version {version}, this build reads {SNAPSHOT_VERSION}")));
        }
        let mut p: Self = ciborium::from_reader(body).map_err(|e| bad(e.to_string()))?;
        // The allocation in use is the nominal one less the reported wheels (what
        // `reset` and `report_wheel_fault` make it), not the stored geometry's full layout.
        if p.reported.iter().any(|&r| r) {
            p.layout.core = p.nominal.with_available(&p.reported.map(|r| !r)).unwrap_or(p.nominal);
        } else {
            p.layout.core = p.nominal;
        }
        p.robot.validate()?;
        let n = Layout::new(&p.robot)?.n;
        p.opts.validate(n)?;
        let ok = p.layout.n == n
            && p.state.wheel_count == n
            && p.world.bodies.get(p.chassis).is_some()
            && p.payload.is_none_or(|b| p.world.bodies.get(b.body).is_some())
            && p.dist.len() == p.opts.disturbances.len()
            && p.next_event <= p.events.len()
            && p.sensors.consistent(n);
        if !ok {
            return Err(bad("inconsistent plant state".into()));
        }
        // rapier does not validate the world it deserializes (its arenas, islands, shapes),
        // and a structurally valid but inconsistent one panics inside rapier or parry on the
        // first step (tests/regression_snapshot_panic.rs found dozens among single-byte
        // corruptions). Checking all of rapier's invariants here is not possible from
        // outside, so a second copy takes one trial step, panics caught: a world that
        // cannot step is refused. A diverged plant is not stepped (it refuses to step).
        if !p.diverged {
            let mut probe: Self = ciborium::from_reader(body).map_err(|e| bad(e.to_string()))?;
            probe.layout.core = p.layout.core;
            let trial = crate::quiet_panic::catch(|| probe.advance_unguarded(&[0.0; MAX_WHEELS], 1.0));
            if trial.is_err() {
                return Err(bad("inconsistent physics world (a trial step panicked in rapier)".into()));
            }
        }
        Ok(p)
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The options.
    pub fn options(&self) -> &PlantOptions {
        &self.opts
    }

    /// Physics step, s.
    pub fn dt(&self) -> f64 {
        self.opts.dt
    }

    /// Number of wheels.
    pub fn wheel_count(&self) -> usize {
        self.layout.n
    }

    /// The true state after the last step.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The sensor frame delivered now (noise, quantization, delay and faults applied).
    /// Calling it does not consume randomness: the frame is produced by each step.
    pub fn measure(&self) -> &Measurement {
        self.sensors.output()
    }

    /// Kinetic energy of everything that moves, J: chassis, payload and wheels (the wheels'
    /// inertia takes part in the dynamics only with friction on; ideal wheels are massless).
    pub fn kinetic_energy(&self) -> f64 {
        // From the parameters: rapier's own mass properties are only updated by a step.
        let body = |h: RigidBodyHandle, m: f64, i: f64| {
            let b = &self.world.bodies[h];
            0.5 * m * b.linvel().length_squared() + 0.5 * i * b.angvel() * b.angvel()
        };
        let mut e = body(self.chassis, self.robot.mass, self.robot.inertia);
        if let Some(p) = self.payload {
            e += body(p.body, p.params.mass, p.params.inertia);
        }
        for i in 0..self.layout.n {
            e += 0.5 * self.robot.wheel.inertia * self.w[i] * self.w[i];
        }
        e
    }

    /// Puts the robot at pose `q` (world) with body velocity `v`, wheels rolling without
    /// slip, motors at zero torque, faults and derating cleared, the robot's own floor back, the robot's own payload back, floor
    /// patches removed, events and disturbances rewound and every random stream re-seeded:
    /// a run after `reset` repeats bit for bit. Refused (state unchanged) for non-finite or
    /// absurd values.
    pub fn reset(&mut self, q: &Vector3<f64>, v: &Vector3<f64>) -> Result<(), SimError> {
        check_vec("q", q.as_slice(), STATE_LIMIT)?;
        check_vec("v", v.as_slice(), STATE_LIMIT)?;
        self.rebuild(q, v);
        Ok(())
    }

    fn rebuild(&mut self, q: &Vector3<f64>, v: &Vector3<f64>) {
        let mut world = PhysicsWorld { gravity: Vector::ZERO, ..Default::default() };
        world.integration_parameters.dt = self.opts.dt;
        world.integration_parameters.num_solver_iterations = self.opts.substeps;
        let (s, c) = q[2].sin_cos();
        let linvel = Vector::new(c * v[0] - s * v[1], s * v[0] + c * v[1]);
        let body = RigidBodyBuilder::dynamic()
            .pose(Pose::new(Vector::new(q[0], q[1]), q[2]))
            .linvel(linvel)
            .angvel(v[2])
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(Vector::ZERO, self.robot.mass, self.robot.inertia));
        let [hx, hy] = self.robot.footprint;
        let collider = ColliderBuilder::cuboid(hx, hy).density(0.0).friction(0.3).restitution(0.0);
        let (chassis, _) = world.insert(body, collider);
        for wall in &self.opts.walls {
            let b = RigidBodyBuilder::fixed().pose(Pose::new(Vector::new(wall.center[0], wall.center[1]), wall.angle));
            world.insert(b, ColliderBuilder::cuboid(wall.half_extents[0], wall.half_extents[1]).friction(0.3));
        }
        self.world = world;
        self.chassis = chassis;
        self.payload = None;
        if let Some(p) = self.robot.payload {
            self.spawn_payload(p);
        }
        self.update_mass_matrix();
        self.floor = self.opts.floor.clone();
        self.next_event = 0;
        self.dist = (0..self.opts.disturbances.len()).map(|i| DisturbanceState::new(self.opts.seed, i)).collect();
        self.sensors = Sensors::new(&self.opts.sensors, self.opts.seed, self.layout.n);
        self.step = 0;
        self.last_angle = self.world.bodies[chassis].rotation().angle();
        self.phi = q[2];
        self.faults = [WheelFault::None; MAX_WHEELS];
        self.reported = [false; MAX_WHEELS];
        self.pending_reports.clear();
        self.layout.core = self.nominal;
        self.torque_scale = 1.0;
        self.ground = self.robot.ground;
        self.refresh_solver();
        self.torque = [0.0; MAX_WHEELS];
        self.force = [0.0; MAX_WHEELS];
        self.angle = [0.0; MAX_WHEELS];
        for i in 0..self.layout.n {
            self.w[i] = dot3(&self.layout.b[i], v) / self.layout.radius;
        }
        self.diverged = false;
        self.state.allocation_scale = 1.0;
        self.state.disturbance = Vector3::zeros();
        self.state.wheel_wrench = Vector3::zeros();
        self.refresh_state(&[0.0; MAX_WHEELS], &[0.0; MAX_WHEELS], &[0.0; MAX_WHEELS], &[false; MAX_WHEELS]);
        let wl = self.state.wheels;
        let mut speeds = [0.0; MAX_WHEELS];
        for i in 0..self.layout.n {
            speeds[i] = wl[i].speed;
        }
        let truth = Truth {
            t: 0.0,
            step: 0,
            q: self.state.q,
            v: self.state.v,
            wheel_angles: &self.angle,
            wheel_speeds: &speeds,
            wheel_ok: &[true; MAX_WHEELS],
        };
        self.sensors.prime(&truth, &self.layout, self.opts.dt);
    }

    fn spawn_payload(&mut self, p: Payload) {
        let ch = &self.world.bodies[self.chassis];
        let (pos, rot, lv, av) = (ch.translation(), *ch.rotation(), ch.linvel(), ch.angvel());
        let r = rot.transform_vector(Vector::new(p.offset[0], p.offset[1]));
        let body = RigidBodyBuilder::dynamic()
            .pose(Pose::new(pos + r, rot.angle()))
            .linvel(lv + Vector::new(-av * r.y, av * r.x))
            .angvel(av)
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(Vector::ZERO, p.mass, p.inertia));
        let h = self.world.insert_body(body);
        let anchor = Vector::new(p.offset[0], p.offset[1]);
        let joint: GenericJoint = match p.mount {
            Mount::Fixed => FixedJointBuilder::new()
                .local_anchor1(anchor)
                .local_anchor2(Vector::ZERO)
                .contacts_enabled(false)
                .into(),
            Mount::Spring { stiffness, damping } => {
                let mut j = GenericJointBuilder::new(JointAxesMask::empty())
                    .local_anchor1(anchor)
                    .local_anchor2(Vector::ZERO)
                    .contacts_enabled(false);
                for (k, axis) in [JointAxis::LinX, JointAxis::LinY, JointAxis::AngX].into_iter().enumerate() {
                    j = j.motor_model(axis, MotorModel::ForceBased).motor_position(axis, 0.0, stiffness[k], damping[k]);
                }
                j.build()
            }
        };
        self.world.insert_impulse_joint(self.chassis, h, joint);
        self.payload = Some(PayloadBody { body: h, params: p });
    }

    /// The mass matrix the traction solve predicts with (chassis frame): the chassis, plus
    /// a rigidly mounted payload at its offset (a swaying one is left to the joint).
    fn mass_matrix(&self) -> [[f64; 3]; 3] {
        let (m, i) = (self.robot.mass, self.robot.inertia);
        let mut mm = [[m, 0.0, 0.0], [0.0, m, 0.0], [0.0, 0.0, i]];
        if let Some(PayloadBody { params: p, .. }) = self.payload {
            if p.mount == Mount::Fixed {
                let ([cx, cy], mp) = (p.offset, p.mass);
                mm[0][0] += mp;
                mm[1][1] += mp;
                mm[0][2] -= mp * cy;
                mm[2][0] -= mp * cy;
                mm[1][2] += mp * cx;
                mm[2][1] += mp * cx;
                mm[2][2] += p.inertia + mp * (cx * cx + cy * cy);
            }
        }
        mm
    }

    /// Caches the inverse of [`Self::mass_matrix`] and the traction solve's matrices.
    fn update_mass_matrix(&mut self) {
        self.loads = None;
        let (m, i) = (self.robot.mass, self.robot.inertia);
        let mm = self.mass_matrix();
        // Positive definite by construction (masses and inertias are validated positive).
        self.minv = inverse3(&mm).unwrap_or([[1.0 / m, 0.0, 0.0], [0.0, 1.0 / m, 0.0], [0.0, 0.0, 1.0 / i]]);
        let n = self.layout.n;
        for a in 0..n {
            let mb = mat3_vec(&self.minv, &self.layout.b[a]);
            for b in 0..n {
                self.btmb[b][a] = dot3a(&self.layout.b[b], &mb);
            }
        }
        self.refresh_solver();
    }

    /// The ideal-wheel path's cached traction matrix: `A = dt B^T M^-1 B` over the stuck
    /// wheels (the only ones it solves for; a stuck rim has no wheel term), and the inverse
    /// of that block. The friction path builds its own `A` every step (it moves with the
    /// losses and the motor taper), so with friction no wheel is in the block.
    fn refresh_solver(&mut self) {
        let (n, dt) = (self.layout.n, self.opts.dt);
        for i in 0..n {
            self.free[i] = !self.opts.friction && self.faults[i] == WheelFault::Stuck;
        }
        self.a_mat = [[0.0; MAX_WHEELS]; MAX_WHEELS];
        for i in 0..n {
            for j in 0..n {
                if self.free[i] && self.free[j] {
                    self.a_mat[i][j] = dt * self.btmb[i][j];
                }
            }
        }
        self.a_inv = invert_free(n, &self.a_mat, &self.free);
    }

    /// Sets a wheel's fault (`WheelFault::None` repairs it). Refused for a wheel that does not exist.
    pub fn set_wheel_fault(&mut self, wheel: usize, fault: WheelFault) -> Result<(), SimError> {
        if wheel >= self.layout.n {
            return Err(SimError::NoSuchWheel { index: wheel, wheels: self.layout.n });
        }
        self.faults[wheel] = fault;
        // A report still due was about the fault this one replaces.
        self.pending_reports.retain(|&(_, w)| w != wheel);
        if fault == WheelFault::None && self.reported[wheel] {
            // Repaired: the driver withdraws its report and the wheel is allocated again.
            self.report_wheel_fault(wheel, false)?;
        }
        if fault == WheelFault::Stuck {
            self.w[wheel] = 0.0;
        }
        if fault != WheelFault::None {
            self.torque[wheel] = 0.0;
        }
        self.state.wheels[wheel].fault = fault;
        self.refresh_solver();
        Ok(())
    }

    /// The motor driver of `wheel` reports its fault (`reported = true`) or withdraws the
    /// report: the wrench allocation ([`Plant::step_wrench`]) leaves the reported wheels out
    /// (omr-core's `WheelLayout::with_available`), and the sensor frames carry the flags
    /// (`Measurement::wheel_ok`). If the remaining wheels cannot produce every body wrench
    /// (three omni wheels, two mecanum wheels on one diagonal), the allocation keeps every
    /// wheel: nothing better exists. Refused for a wheel that does not exist.
    pub fn report_wheel_fault(&mut self, wheel: usize, reported: bool) -> Result<(), SimError> {
        if wheel >= self.layout.n {
            return Err(SimError::NoSuchWheel { index: wheel, wheels: self.layout.n });
        }
        self.reported[wheel] = reported;
        self.state.wheels[wheel].reported = reported;
        self.layout.core = self.nominal.with_available(&self.reported.map(|r| !r)).unwrap_or(self.nominal);
        Ok(())
    }

    /// Puts a payload on the robot (replacing any) or, with `None`, takes it off. The new
    /// payload starts moving with the chassis. Refused (nothing changed) if invalid.
    pub fn set_payload(&mut self, payload: Option<Payload>) -> Result<(), SimError> {
        if let Some(p) = &payload {
            p.validate("payload")?;
        }
        if let Some(old) = self.payload.take() {
            self.world.remove_body(old.body);
        }
        if let Some(p) = payload {
            self.spawn_payload(p);
        }
        self.update_mass_matrix();
        Ok(())
    }

    /// Adds a floor region (it wins over earlier ones where they overlap) until the next reset.
    pub fn add_floor_region(&mut self, region: FloorRegion) -> Result<(), SimError> {
        region.validate("region")?;
        self.floor.push(region);
        Ok(())
    }

    /// Derates every motor to `scale` times its rated torque (1 restores it; see
    /// [`Action::MotorDerate`]) until the next call or a reset. Refused (nothing changed)
    /// for a `scale` that is not finite or outside `[0, 1]`.
    pub fn set_motor_derate(&mut self, scale: f64) -> Result<(), SimError> {
        derate_scale("scale", scale)?;
        self.torque_scale = scale;
        Ok(())
    }

    /// Replaces the floor under the wheels (see [`Action::Ground`]) until the next call or
    /// a reset. Refused (nothing changed) for a parameter out of its domain.
    pub fn set_ground(&mut self, ground: Ground) -> Result<(), SimError> {
        ground.validate("ground")?;
        self.ground = ground;
        Ok(())
    }

    /// The floor under the wheels now.
    pub fn ground(&self) -> &Ground {
        &self.ground
    }

    /// The motors' current fraction of their rated torque (1 unless derated).
    pub fn motor_derate(&self) -> f64 {
        self.torque_scale
    }

    /// The next `frames` sensor frames are NaN.
    pub fn inject_sensor_nan(&mut self, frames: u32) {
        self.sensors.nan_frames = self.sensors.nan_frames.max(frames);
    }

    /// The next `frames` sensor frames are dropped: the last frame delivered is repeated,
    /// marked [`crate::FrameStatus::Repeated`].
    pub fn inject_sensor_dropout(&mut self, frames: u32) {
        self.sensors.drop_frames = self.sensors.drop_frames.max(frames);
    }

    /// One physics step with the wheel torques `torques` (N m, one per wheel, in the
    /// layout's order).
    ///
    /// Refused, with the plant unchanged, if the length is wrong, a torque is not finite or
    /// beyond [`INPUT_LIMIT`], or the plant has diverged. Torques are clamped to the motor
    /// limit (that is the motor, not an error).
    pub fn step_torques(&mut self, torques: &[f64]) -> Result<(), SimError> {
        if torques.len() != self.layout.n {
            return Err(SimError::WrongLength { expected: self.layout.n, got: torques.len() });
        }
        check_vec("wheel torque", torques, INPUT_LIMIT)?;
        let mut cmd = [0.0; MAX_WHEELS];
        cmd[..torques.len()].copy_from_slice(torques);
        self.advance(&cmd, 1.0)
    }

    /// One physics step with the body-wrench demand `tau` (chassis frame, N, N, N m),
    /// allocated to the wheels by omr-core's minimum-norm allocation with direction-keeping
    /// saturation ([`State::allocation_scale`] tells how much it was scaled down).
    ///
    /// Refused, with the plant unchanged, if a component is not finite or beyond
    /// [`INPUT_LIMIT`], or the plant has diverged.
    pub fn step_wrench(&mut self, tau: &Vector3<f64>) -> Result<(), SimError> {
        check_vec("wrench", tau.as_slice(), INPUT_LIMIT)?;
        let mut cmd = [0.0; MAX_WHEELS];
        let scale = self.layout.allocate(tau, &mut cmd);
        self.advance(&cmd, scale)
    }

    fn apply_due_events(&mut self, t: f64) {
        // Half a step of tolerance so that `at = k dt` fires at step k despite round-off.
        while self.next_event < self.events.len() && self.events[self.next_event].at <= t + 0.5 * self.opts.dt {
            let (at, action) = (self.events[self.next_event].at, self.events[self.next_event].action.clone());
            self.next_event += 1;
            // Validated at construction: these cannot fail.
            let _ = match action {
                Action::WheelFault { wheel, fault, detected_after } => {
                    let r = self.set_wheel_fault(wheel, fault);
                    if let Some(d) = detected_after {
                        self.pending_reports.push((at + d, wheel));
                    }
                    r
                }
                Action::AddPayload { payload } => self.set_payload(Some(payload)),
                Action::DropPayload => self.set_payload(None),
                Action::FloorPatch { region } => self.add_floor_region(region),
                Action::SensorNan { frames } => {
                    self.inject_sensor_nan(frames);
                    Ok(())
                }
                Action::SensorDropout { frames } => {
                    self.inject_sensor_dropout(frames);
                    Ok(())
                }
                Action::MotorDerate { scale } => self.set_motor_derate(scale),
                Action::Ground { ground } => self.set_ground(ground),
            };
        }
        // Reports fall due like events (a later fault change of the wheel has dropped its report).
        let due = t + 0.5 * self.opts.dt;
        while let Some(k) = self.pending_reports.iter().position(|&(at, _)| at <= due) {
            let (_, wheel) = self.pending_reports.swap_remove(k);
            let _ = self.report_wheel_fault(wheel, true);
        }
    }

    fn mu_at(&self, p: [f64; 2]) -> f64 {
        let mut scale = 1.0;
        for r in &self.floor {
            if r.contains(p) {
                scale = r.mu_scale;
            }
        }
        self.ground.mu * scale
    }

    /// Weight and centre of mass (chassis frame) carried by the wheels, and the payload's
    /// current offset.
    fn load(&self) -> (f64, [f64; 2]) {
        let m = self.robot.mass;
        match self.payload {
            None => (m * GRAVITY, [0.0, 0.0]),
            Some(p) => {
                let o = self.payload_offset(p.body);
                let mt = m + p.params.mass;
                (mt * GRAVITY, [p.params.mass * o[0] / mt, p.params.mass * o[1] / mt])
            }
        }
    }

    fn payload_offset(&self, h: RigidBodyHandle) -> [f64; 2] {
        let ch = &self.world.bodies[self.chassis];
        let d = self.world.bodies[h].translation() - ch.translation();
        let l = ch.rotation().inverse_transform_vector(d);
        [l.x, l.y]
    }

    fn advance(&mut self, cmd: &[f64; MAX_WHEELS], scale: f64) -> Result<(), SimError> {
        if self.diverged {
            return Err(SimError::Diverged { t: self.state.t });
        }
        // The one place rapier's code runs on a world that may come from a snapshot:
        // `from_snapshot`'s trial step catches what shows at once, and a panic that shows
        // later becomes this error instead of unwinding into the caller (a Python
        // extension, a long campaign). The world may be half-stepped, so the plant counts as
        // diverged until `reset` rebuilds it.
        match crate::quiet_panic::catch(|| self.advance_unguarded(cmd, scale)) {
            Ok(r) => r,
            Err(_) => {
                self.diverged = true;
                Err(SimError::Diverged { t: self.state.t })
            }
        }
    }

    fn advance_unguarded(&mut self, cmd: &[f64; MAX_WHEELS], scale: f64) -> Result<(), SimError> {
        let dt = self.opts.dt;
        let k = self.step;
        self.apply_due_events(k as f64 * dt);
        let n = self.layout.n;
        let r = self.layout.radius;

        // Chassis state at the start of the step.
        let (pos, rot, lv, om) = {
            let b = &self.world.bodies[self.chassis];
            (b.translation(), *b.rotation(), b.linvel(), b.angvel())
        };
        let bl = rot.inverse_transform_vector(lv);
        let v = Vector3::new(bl.x, bl.y, om);
        let wd = total_wrench(&self.opts.disturbances, &mut self.dist, k, dt, rot.sin(), rot.cos());

        // The loads move only with a swaying payload; otherwise they are cached.
        let (normal, tipping) = match self.loads {
            Some(l) => l,
            None => {
                let (weight, com) = self.load();
                let mut normal = [0.0; MAX_WHEELS];
                let tipping = normal_loads(&self.layout.pos[..n], weight, com, &mut normal[..n]);
                if !matches!(
                    self.payload,
                    Some(PayloadBody { params: Payload { mount: Mount::Spring { .. }, .. }, .. })
                ) {
                    self.loads = Some((normal, tipping));
                }
                (normal, tipping)
            }
        };

        let Traction { force: f, slipping, loss, mu } = if self.opts.friction {
            self.traction_implicit(cmd, &v, &wd, pos, rot, &normal)
        } else {
            self.traction_ideal(cmd, &v, &wd, pos, rot)
        };
        // Forces on the chassis.
        let mut wheel_wrench = Vector3::zeros();
        {
            let body = &mut self.world.bodies[self.chassis];
            body.reset_forces(false);
            body.reset_torques(false);
            for i in 0..n {
                let (p, d) = (self.layout.pos[i], self.layout.drive[i]);
                let fb = [f[i] * d[0] + loss[i][0], f[i] * d[1] + loss[i][1]];
                wheel_wrench += Vector3::new(fb[0], fb[1], p[0] * fb[1] - p[1] * fb[0]);
                let fw = rot.transform_vector(Vector::new(fb[0], fb[1]));
                let pw = pos + rot.transform_vector(Vector::new(p[0], p[1]));
                body.add_force_at_point(fw, pw, true);
            }
            body.add_force(rot.transform_vector(Vector::new(wd[0], wd[1])), true);
            body.add_torque(wd[2], true);
        }
        self.world.step();

        self.force = f;
        self.step = k + 1;
        self.state.disturbance = wd;
        self.state.wheel_wrench = wheel_wrench;
        self.state.allocation_scale = scale;
        self.state.tipping = tipping;
        let angle_now = self.world.bodies[self.chassis].rotation().angle();
        let mut dphi = angle_now - self.last_angle;
        if dphi > core::f64::consts::PI {
            dphi -= 2.0 * core::f64::consts::PI;
        } else if dphi < -core::f64::consts::PI {
            dphi += 2.0 * core::f64::consts::PI;
        }
        self.phi += dphi;
        self.last_angle = angle_now;
        self.refresh_state(cmd, &normal, &mu, &slipping);
        if !self.opts.friction {
            // Ideal wheels roll with the ground.
            for i in 0..n {
                if self.faults[i] != WheelFault::Stuck {
                    self.w[i] = dot3(&self.layout.b[i], &self.state.v) / r;
                }
                self.state.wheels[i].speed = self.w[i];
                self.state.wheels[i].slip = r * self.w[i] - dot3(&self.layout.b[i], &self.state.v);
            }
        }
        for i in 0..n {
            self.angle[i] += dt * self.w[i];
            self.state.wheels[i].angle = self.angle[i];
        }
        let mut acc = 0.0;
        for k in 0..3 {
            acc += self.state.q[k] * 0.0 + self.state.v[k] * 0.0;
        }
        for i in 0..n {
            acc += self.w[i] * 0.0;
        }
        // `x * 0` is 0 for every finite x and NaN otherwise.
        let finite = acc == 0.0;
        if !finite {
            self.diverged = true;
            return Err(SimError::Diverged { t: self.state.t });
        }
        let truth = Truth {
            t: self.state.t,
            step: self.step,
            q: self.state.q,
            v: self.state.v,
            wheel_angles: &self.angle,
            wheel_speeds: &self.w,
            wheel_ok: &self.reported.map(|r| !r),
        };
        self.sensors.push(&truth, &self.layout, dt);
        Ok(())
    }

    /// The friction coefficient under each wheel now.
    fn wheel_mu(&self, pos: Vector, rot: Rotation) -> [f64; MAX_WHEELS] {
        let mut mu = [0.0; MAX_WHEELS];
        for i in 0..self.layout.n {
            let p = self.layout.pos[i];
            let pw = pos + rot.transform_vector(Vector::new(p[0], p[1]));
            mu[i] = self.mu_at([pw.x, pw.y]);
        }
        mu
    }

    /// Ideal wheels (`friction = false`): the motor envelope at the current wheel speed, no
    /// losses, no traction limit; only a stuck wheel's rim force is solved for (the others
    /// push with exactly `t / r`). Returns the rim forces, the slipping flags (none), the
    /// losses (none) and the friction coefficients.
    fn traction_ideal(
        &mut self,
        cmd: &[f64; MAX_WHEELS],
        v: &Vector3<f64>,
        wd: &Vector3<f64>,
        pos: Vector,
        rot: Rotation,
    ) -> Traction {
        let (n, dt, r, motor) = (self.layout.n, self.opts.dt, self.layout.radius, self.robot.motor);
        for i in 0..n {
            let target = match self.faults[i] {
                WheelFault::None => {
                    motor_envelope(cmd[i], self.w[i], motor.torque_max * self.torque_scale, motor.speed_max)
                }
                _ => 0.0,
            };
            self.torque[i] = if self.faults[i] == WheelFault::None {
                self.torque[i] + self.lag_alpha * (target - self.torque[i])
            } else {
                0.0
            };
        }
        let mu = self.wheel_mu(pos, rot);
        let mut fixed = [false; MAX_WHEELS];
        let mut f = self.force;
        for i in 0..n {
            fixed[i] = !self.free[i];
            if fixed[i] {
                f[i] = self.torque[i] / r;
            }
        }
        let mut known = *wd;
        for i in 0..n {
            if fixed[i] {
                let b = &self.layout.b[i];
                known += Vector3::new(b[0], b[1], b[2]) * f[i];
            }
        }
        let acc = mat3_vec(&self.minv, &[known[0], known[1], known[2]]);
        // Rotation of the chassis frame during the step (the C(v) v term).
        let vpred = [v[0] + dt * (acc[0] + v[2] * v[1]), v[1] + dt * (acc[1] - v[2] * v[0]), v[2] + dt * acc[2]];
        let mut rhs = [0.0; MAX_WHEELS];
        let mut any_free = false;
        for i in 0..n {
            if fixed[i] {
                continue;
            }
            any_free = true;
            // Only stuck wheels are solved for here: their rim does not turn.
            rhs[i] = -dot3a(&self.layout.b[i], &vpred);
        }
        if any_free {
            let limit = [f64::INFINITY; MAX_WHEELS];
            solve_traction(n, self.a_inv.as_ref(), &self.a_mat, &rhs, &limit, &fixed, &mut f);
        }
        for i in 0..n {
            if self.faults[i] == WheelFault::Stuck {
                self.w[i] = 0.0;
            }
        }
        Traction { force: f, slipping: [false; MAX_WHEELS], loss: [[0.0; 2]; MAX_WHEELS], mu }
    }

    /// Wheels with friction: the traction solve (rim forces such that every rolling wheel
    /// ends the step without slip, within the friction limit; see the crate docs), with the
    /// two stiff terms taken implicitly, at the end-of-step velocity, so that no accepted
    /// parameter makes the step overshoot:
    ///
    /// - the losses (rolling resistance along each drive direction, roller friction across
    ///   it) as `-C v'`, `C = sum_i s_i b_i b_i^T + c_roller g_i g_i^T` with `s_i` the secant
    ///   `rolling_resistance(u_i) / u_i` at the current ground speed (`>= 0`, so `C` is
    ///   positive semi-definite and the losses dissipate: `-v'^T C v' <= 0`); the chassis
    ///   then solves `(M + dt C) v' = M v + dt (F + B f)`;
    /// - the motor's speed taper at the end-of-step wheel speed `w'`: on each piece of the
    ///   envelope (full torque, taper, off) the torque is affine in `w'` and the wheel's
    ///   equation `J (w' - w) = dt (t(w') - r f)` is solved for `w'` exactly; the piece is
    ///   guessed from the current speed and moved toward the one the solution lands on, at
    ///   most [`MOTOR_PIECE_TRIES`] times.
    ///
    /// Returns the rim forces, the slipping flags, the losses (chassis frame, per wheel) and
    /// the friction coefficients.
    fn traction_implicit(
        &mut self,
        cmd: &[f64; MAX_WHEELS],
        v: &Vector3<f64>,
        wd: &Vector3<f64>,
        pos: Vector,
        rot: Rotation,
        normal: &[f64; MAX_WHEELS],
    ) -> Traction {
        let (n, dt, r, jw) = (self.layout.n, self.opts.dt, self.layout.radius, self.robot.wheel.inertia);
        let motor = self.robot.motor;
        let ground = self.ground;
        let t_max = motor.torque_max * self.torque_scale;
        let mu = self.wheel_mu(pos, rot);

        // Loss matrix C and the chassis' effective mass M + dt C.
        let mm = self.mass_matrix();
        let mut meff = mm;
        let mut secant = [0.0; MAX_WHEELS];
        let mut gv = [[0.0; 3]; MAX_WHEELS];
        for i in 0..n {
            let (b, p, d) = (self.layout.b[i], self.layout.pos[i], self.layout.drive[i]);
            secant[i] = rolling_secant(dot3(&b, v), normal[i], &ground);
            let e = [-d[1] / self.dnorm[i], d[0] / self.dnorm[i]];
            gv[i] = [e[0], e[1], p[0] * e[1] - p[1] * e[0]];
            for a in 0..3 {
                for c in 0..3 {
                    meff[a][c] += dt * (secant[i] * b[a] * b[c] + ground.roller_viscous * gv[i][a] * gv[i][c]);
                }
            }
        }
        let meff_inv = inverse_spd3(&meff).unwrap_or(self.minv);
        // The end-of-step velocity without rim forces, and the rim forces' effect on it.
        let vfree = [v[0] + dt * v[2] * v[1], v[1] - dt * v[2] * v[0], v[2]];
        let mv = mat3_vec(&mm, &vfree);
        let vpred = mat3_vec(&meff_inv, &[mv[0] + dt * wd[0], mv[1] + dt * wd[1], mv[2] + dt * wd[2]]);
        let mut mb = [[0.0; 3]; MAX_WHEELS];
        for j in 0..n {
            mb[j] = mat3_vec(&meff_inv, &self.layout.b[j]);
        }

        let mut limit = [f64::INFINITY; MAX_WHEELS];
        for i in 0..n {
            limit[i] = mu[i] * normal[i] / self.dnorm[i];
        }
        let working: [bool; MAX_WHEELS] = core::array::from_fn(|i| i < n && self.faults[i] == WheelFault::None);
        let stuck: [bool; MAX_WHEELS] = core::array::from_fn(|i| i < n && self.faults[i] == WheelFault::Stuck);
        let mut t_cmd = [0.0; MAX_WHEELS];
        let mut piece = [Piece::Full; MAX_WHEELS];
        for i in 0..n {
            if working[i] {
                t_cmd[i] = cmd[i].clamp(-t_max, t_max);
                piece[i] = Piece::of(t_cmd[i], self.w[i], motor.speed_max);
            }
        }
        let fixed = [false; MAX_WHEELS];
        let mut f = self.force;
        let mut w_end = [0.0; MAX_WHEELS];
        let mut torque = [0.0; MAX_WHEELS];
        for attempt in 1..=MOTOR_PIECE_TRIES {
            // Wheel i's torque on its piece: tau = ta + tb w' (tb <= 0), and its equation
            // J (w' - w) = dt (tau - r f) gives w' = (J w + dt ta - dt r f) / (J - dt tb).
            let mut ta = [0.0; MAX_WHEELS];
            let mut tb = [0.0; MAX_WHEELS];
            for i in 0..n {
                if working[i] {
                    let (alpha, beta) = piece[i].affine(t_cmd[i], motor.speed_max);
                    ta[i] = self.torque[i] + self.lag_alpha * (alpha - self.torque[i]);
                    tb[i] = self.lag_alpha * beta;
                }
            }
            let mut a = [[0.0; MAX_WHEELS]; MAX_WHEELS];
            let mut rhs = [0.0; MAX_WHEELS];
            for i in 0..n {
                for j in 0..n {
                    a[i][j] = dt * dot3a(&self.layout.b[i], &mb[j]);
                }
                let jd = jw - dt * tb[i];
                let rim = if stuck[i] {
                    0.0
                } else {
                    a[i][i] += dt * r * r / jd;
                    if tb[i] == 0.0 {
                        r * self.w[i] + dt * r * ta[i] / jw
                    } else {
                        r * (jw * self.w[i] + dt * ta[i]) / jd
                    }
                };
                rhs[i] = rim - dot3a(&self.layout.b[i], &vpred);
            }
            // Every wheel rolling: one solve. If some wheel would need more than friction
            // gives, projected Gauss-Seidel from that point.
            let inv = invert_free(n, &a, &[true; MAX_WHEELS]);
            solve_traction(n, inv.as_ref(), &a, &rhs, &limit, &fixed, &mut f);
            let mut settled = true;
            for i in 0..n {
                if stuck[i] {
                    w_end[i] = 0.0;
                    continue;
                }
                let jd = jw - dt * tb[i];
                w_end[i] = if tb[i] == 0.0 {
                    self.w[i] + dt * (ta[i] - r * f[i]) / jw
                } else {
                    (jw * self.w[i] + dt * ta[i] - dt * r * f[i]) / jd
                };
                torque[i] = if working[i] { ta[i] + tb[i] * w_end[i] } else { 0.0 };
                if working[i] {
                    let landed = Piece::of(t_cmd[i], w_end[i], motor.speed_max);
                    if landed != piece[i] {
                        settled = false;
                        if attempt < MOTOR_PIECE_TRIES {
                            piece[i] = piece[i].toward(landed);
                        }
                    }
                }
            }
            if settled {
                break;
            }
        }

        // The end-of-step velocity and the losses at it.
        let mut vend = vpred;
        for j in 0..n {
            for a in 0..3 {
                vend[a] += dt * mb[j][a] * f[j];
            }
        }
        let mut loss = [[0.0f64; 2]; MAX_WHEELS];
        let mut slipping = [false; MAX_WHEELS];
        for i in 0..n {
            let d = self.layout.drive[i];
            let along = -secant[i] * dot3a(&self.layout.b[i], &vend);
            let across = -ground.roller_viscous * dot3a(&gv[i], &vend);
            let e = [gv[i][0], gv[i][1]];
            loss[i] = [along * d[0] + across * e[0], along * d[1] + across * e[1]];
            self.w[i] = w_end[i];
            self.torque[i] = torque[i];
            slipping[i] = limit[i].is_finite() && f[i].abs() >= limit[i] * (1.0 - 1e-9);
        }
        Traction { force: f, slipping, loss, mu }
    }

    /// Fills `state` from rapier and the wheel arrays.
    fn refresh_state(
        &mut self,
        cmd: &[f64; MAX_WHEELS],
        normal: &[f64; MAX_WHEELS],
        mu: &[f64; MAX_WHEELS],
        slipping: &[bool; MAX_WHEELS],
    ) {
        let b = &self.world.bodies[self.chassis];
        let (pos, rot, lv, om) = (b.translation(), *b.rotation(), b.linvel(), b.angvel());
        let bl = rot.inverse_transform_vector(lv);
        let v = Vector3::new(bl.x, bl.y, om);
        self.state.t = self.step as f64 * self.opts.dt;
        self.state.step = self.step;
        self.state.q = Vector3::new(pos.x, pos.y, self.phi);
        self.state.v = v;
        self.state.wheel_count = self.layout.n;
        for i in 0..self.layout.n {
            let u = dot3(&self.layout.b[i], &v);
            self.state.wheels[i] = WheelState {
                command: cmd[i],
                torque: self.torque[i],
                speed: self.w[i],
                angle: self.angle[i],
                slip: self.layout.radius * self.w[i] - u,
                slipping: slipping[i],
                normal: normal[i],
                mu: mu[i],
                force: self.force[i],
                fault: self.faults[i],
                reported: self.reported[i],
            };
        }
        self.state.payload = self.payload.map(|p| {
            let pb = &self.world.bodies[p.body];
            let t = pb.translation();
            let dphi = pb.rotation().angle() - rot.angle();
            PayloadState {
                q: Vector3::new(t.x, t.y, self.phi + wrap(dphi)),
                offset: self.payload_offset(p.body),
                mass: p.params.mass,
            }
        });
    }
}

fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    a - two_pi * ((a + core::f64::consts::PI) / two_pi).floor()
}

#[inline]
fn dot3(b: &[f64; 3], v: &Vector3<f64>) -> f64 {
    b[0] * v[0] + b[1] * v[1] + b[2] * v[2]
}

#[inline]
fn dot3a(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn mat3_vec(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [dot3a(&m[0], v), dot3a(&m[1], v), dot3a(&m[2], v)]
}
