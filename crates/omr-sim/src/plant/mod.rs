//! The plant: a rapier2d-f64 world with the chassis, an optional payload, walls, and the
//! wheel-ground model that turns wheel torques into forces at the contact points.
//!
//! One room per stage of a step, the state apart from the solver caches:
//!
//! | file | what |
//! |---|---|
//! | `mod.rs` | [`Plant`]: construction, reset, the step (`advance_unguarded`: events, loads, traction, forces, rapier's step, the reported state, the sensors) |
//! | `options.rs` | [`PlantOptions`] and its validation |
//! | `state.rs` | [`State`], [`WheelState`], [`PayloadState`]: what a step reports |
//! | `wheels.rs` | the wheels' own state between steps (speeds, angles, torques, rim forces, faults, reports) |
//! | `world.rs` | the plant's reads and writes of its world: the payload on its joint, the loads, `mu` under each wheel |
//! | `traction.rs` | traction and wheel dynamics: pure functions over fixed arrays ([`MOTOR_PIECE_TRIES`]) |
//! | `cache.rs` | the solver caches (`M^-1`, `B^T M^-1 B`, the ideal path's traction matrix, the loads, the lag factor) |
//! | `body.rs` | the rapier world built from the robot and the options, the payload's body, the mass matrix |
//! | `schedule.rs` | the timed events of a run and the fault reports still to come |
//! | `events.rs` | applying them, and the setters for the same changes |
//! | `snapshot.rs` | [`Plant::snapshot`] / [`Plant::from_snapshot`] ([`SNAPSHOT_VERSION`]) |

use omr_core::nalgebra::Vector3;
use omr_core::wrap_angle;
use rapier2d_f64::prelude::{PhysicsWorld, RigidBodyHandle, Vector};
use serde::{Deserialize, Serialize};

use crate::disturbance::{DisturbanceState, WheelFault, total_wrench};
use crate::error::SimError;
use crate::robot::{AnyLayout, Ground, Layout, MAX_WHEELS, Mount, Payload, Robot};
use crate::sensors::{Measurement, Sensors, Truth};
use crate::terrain::FloorRegion;
use crate::wheel_model::normal_loads;

mod body;
mod cache;
mod events;
mod options;
mod schedule;
mod snapshot;
mod state;
mod traction;
mod wheels;
mod world;

use crate::wheel_model::dot3;
use body::PayloadBody;
use cache::SolverCache;
pub use options::PlantOptions;
use schedule::Events;
pub use state::{PayloadState, State, WheelState};
pub use traction::MOTOR_PIECE_TRIES;
use traction::{Setup, Traction};
use wheels::Wheels;

/// Version of [`Plant::snapshot`]'s format (the plant's fields and rapier's world). Version 2: the plant's
/// fields grouped by room (wheels, events, solver caches); version 1 snapshots are refused.
pub const SNAPSHOT_VERSION: u32 = 2;

/// Largest magnitude accepted for a wheel torque (N m) or a wrench component (N, N m):
/// beyond it the input is refused as [`SimError::OutOfRange`]. Torques within it are then
/// clamped to the motor's limit as usual.
pub const INPUT_LIMIT: f64 = 1e9;

/// Largest magnitude accepted for a pose or velocity component in [`Plant::reset`].
pub const STATE_LIMIT: f64 = 1e6;

/// The simulated robot. See the crate docs for the model.
///
/// Serde gives the whole state, rapier's world included (its `serde-serialize` feature), so
/// a plant restored from [`Plant::snapshot`] continues bit for bit; only the wheel layout's
/// matrices are recomputed, from the stored geometry by the same code.
#[derive(Serialize, Deserialize)]
pub struct Plant {
    // What it was built from (validated once, by `new`).
    robot: Robot,
    opts: PlantOptions,
    layout: Layout,
    /// The allocation with every wheel, for when reports are withdrawn.
    nominal: AnyLayout,
    // The world and what is in it.
    world: PhysicsWorld,
    chassis: RigidBodyHandle,
    payload: Option<PayloadBody>,
    floor: Vec<FloorRegion>,
    // What happens to it.
    events: Events,
    dist: Vec<DisturbanceState>,
    sensors: Sensors,
    // State.
    wheels: Wheels,
    /// Fraction of the rated motor torque the motors can deliver ([`crate::Action::MotorDerate`]).
    torque_scale: f64,
    /// The floor under the wheels ([`crate::Action::Ground`]; the robot's own after a reset).
    ground: Ground,
    step: u64,
    /// Rapier's last heading (wrapped) and the unwrapped one.
    last_angle: f64,
    phi: f64,
    state: State,
    diverged: bool,
    // Derived from the above, rebuilt when it changes.
    cache: SolverCache,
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
        let sensors = Sensors::new(&options.sensors, options.seed, layout.n);
        let cache = SolverCache::new(&robot, &layout, options.dt);
        let mut plant = Self {
            nominal: layout.core,
            events: Events::new(&options.events),
            layout,
            world: PhysicsWorld::default(),
            chassis: RigidBodyHandle::invalid(),
            payload: None,
            floor: Vec::new(),
            dist: Vec::new(),
            sensors,
            wheels: Wheels::new(),
            torque_scale: 1.0,
            ground: robot.ground,
            cache,
            step: 0,
            last_angle: 0.0,
            phi: 0.0,
            state: State::zero(),
            diverged: false,
            robot,
            opts: options,
        };
        plant.rebuild(&Vector3::zeros(), &Vector3::zeros());
        Ok(plant)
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
            e += 0.5 * self.robot.wheel.inertia * self.wheels.w[i] * self.wheels.w[i];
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
        let (world, chassis) = body::build(&self.robot, &self.opts, q, v);
        self.world = world;
        self.chassis = chassis;
        self.payload = None;
        if let Some(p) = self.robot.payload {
            self.spawn_payload(p);
        }
        self.update_mass_matrix();
        self.floor = self.opts.floor.clone();
        self.events.next = 0;
        self.dist = (0..self.opts.disturbances.len()).map(|i| DisturbanceState::new(self.opts.seed, i)).collect();
        self.sensors = Sensors::new(&self.opts.sensors, self.opts.seed, self.layout.n);
        self.step = 0;
        self.last_angle = self.world.bodies[chassis].rotation().angle();
        self.phi = q[2];
        self.wheels.faults = [WheelFault::None; MAX_WHEELS];
        self.wheels.reported = [false; MAX_WHEELS];
        self.wheels.excluded = [false; MAX_WHEELS];
        self.events.pending_reports.clear();
        self.layout.core = self.nominal;
        self.torque_scale = 1.0;
        self.ground = self.robot.ground;
        self.refresh_solver();
        self.wheels.torque = [0.0; MAX_WHEELS];
        self.wheels.force = [0.0; MAX_WHEELS];
        self.wheels.angle = [0.0; MAX_WHEELS];
        for i in 0..self.layout.n {
            self.wheels.w[i] = dot3(&self.layout.b[i], v) / self.layout.radius;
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
            wheel_angles: &self.wheels.angle,
            wheel_speeds: &speeds,
            wheel_ok: &[true; MAX_WHEELS],
        };
        self.sensors.prime(&truth, &self.layout, self.opts.dt);
    }

    /// Caches the mass matrix, its inverse and the traction solve's matrices.
    fn update_mass_matrix(&mut self) {
        let mm = body::mass_matrix(&self.robot, self.payload.as_ref());
        self.cache.update_mass(&self.robot, &self.layout, &mm, self.opts.friction, self.opts.dt, &self.wheels.faults);
    }

    /// The traction matrix after a fault change.
    fn refresh_solver(&mut self) {
        self.cache.refresh(self.layout.n, self.opts.friction, self.opts.dt, &self.wheels.faults);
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
        self.step_wrench_with(tau, &[0.0; MAX_WHEELS])
    }

    /// [`Plant::step_wrench`] with the wheel torques `extra` (N m, the layout's order;
    /// entries past its wheel count ignored) added to the allocation's, before the motors
    /// clamp them: a wheel monitor's null-space probe ([`crate::Command::probe`]). Refused
    /// as `step_wrench` is, and for an `extra` torque that is not finite or beyond
    /// [`INPUT_LIMIT`].
    pub fn step_wrench_with(&mut self, tau: &Vector3<f64>, extra: &[f64; MAX_WHEELS]) -> Result<(), SimError> {
        check_vec("wrench", tau.as_slice(), INPUT_LIMIT)?;
        check_vec("wheel torque", extra, INPUT_LIMIT)?;
        let mut cmd = [0.0; MAX_WHEELS];
        let scale = self.layout.allocate(tau, &mut cmd);
        for (c, x) in cmd.iter_mut().zip(extra.iter()).take(self.layout.n) {
            *c += *x;
        }
        self.advance(&cmd, scale)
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
        let (normal, tipping) = match self.cache.loads {
            Some(l) => l,
            None => {
                let (weight, com) = self.load();
                let mut normal = [0.0; MAX_WHEELS];
                let tipping = normal_loads(&self.layout.pos[..n], weight, com, &mut normal[..n]);
                if !matches!(
                    self.payload,
                    Some(PayloadBody { params: Payload { mount: Mount::Spring { .. }, .. }, .. })
                ) {
                    self.cache.loads = Some((normal, tipping));
                }
                (normal, tipping)
            }
        };

        let mu = self.wheel_mu(pos, rot);
        let setup = Setup {
            layout: &self.layout,
            dt,
            motor: self.robot.motor,
            wheel_inertia: self.robot.wheel.inertia,
            ground: self.ground,
            torque_scale: self.torque_scale,
            cache: &self.cache,
        };
        let Traction { force: f, slipping, loss, mu } = if self.opts.friction {
            traction::implicit(&setup, &mut self.wheels, cmd, &v, &wd, &normal, &mu)
        } else {
            traction::ideal(&setup, &mut self.wheels, cmd, &v, &wd, &mu)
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

        self.wheels.force = f;
        self.step = k + 1;
        self.state.disturbance = wd;
        self.state.wheel_wrench = wheel_wrench;
        self.state.allocation_scale = scale;
        self.state.tipping = tipping;
        let angle_now = self.world.bodies[self.chassis].rotation().angle();
        self.phi += heading_step(self.last_angle, angle_now);
        self.last_angle = angle_now;
        self.refresh_state(cmd, &normal, &mu, &slipping);
        if !self.opts.friction {
            // Ideal wheels roll with the ground.
            for i in 0..n {
                if self.wheels.faults[i] != WheelFault::Stuck {
                    self.wheels.w[i] = dot3(&self.layout.b[i], &self.state.v) / r;
                }
                self.state.wheels[i].speed = self.wheels.w[i];
                self.state.wheels[i].slip = r * self.wheels.w[i] - dot3(&self.layout.b[i], &self.state.v);
            }
        }
        for i in 0..n {
            self.wheels.angle[i] += dt * self.wheels.w[i];
            self.state.wheels[i].angle = self.wheels.angle[i];
        }
        let mut acc = 0.0;
        for k in 0..3 {
            acc += self.state.q[k] * 0.0 + self.state.v[k] * 0.0;
        }
        for i in 0..n {
            acc += self.wheels.w[i] * 0.0;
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
            wheel_angles: &self.wheels.angle,
            wheel_speeds: &self.wheels.w,
            wheel_ok: &self.wheels.reported.map(|r| !r),
        };
        self.sensors.push(&truth, &self.layout, dt);
        Ok(())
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
                torque: self.wheels.torque[i],
                speed: self.wheels.w[i],
                angle: self.wheels.angle[i],
                slip: self.layout.radius * self.wheels.w[i] - u,
                slipping: slipping[i],
                normal: normal[i],
                mu: mu[i],
                force: self.wheels.force[i],
                fault: self.wheels.faults[i],
                reported: self.wheels.reported[i],
            };
        }
        self.state.payload = self.payload.map(|p| {
            let pb = &self.world.bodies[p.body];
            let t = pb.translation();
            let dphi = pb.rotation().angle() - rot.angle();
            PayloadState {
                q: Vector3::new(t.x, t.y, self.phi + wrap_angle(dphi)),
                offset: self.payload_offset(p.body),
                mass: p.params.mass,
            }
        });
    }
}

/// The change of rapier's heading (wrapped to (-pi, pi]) from `before` to `now` over one
/// step, the short way round: their difference is within (-2 pi, 2 pi), and one subtraction
/// of 2 pi brings it into (-pi, pi]. Not omr-core's `wrap_angle` (the law's wrap of any
/// angle, by `atan2`): that rounds differently here and would move the seeded results of
/// every run whose heading crosses +-pi (`circle`, in the 13th digit).
fn heading_step(before: f64, now: f64) -> f64 {
    let d = now - before;
    if d > core::f64::consts::PI {
        d - 2.0 * core::f64::consts::PI
    } else if d < -core::f64::consts::PI {
        d + 2.0 * core::f64::consts::PI
    } else {
        d
    }
}
