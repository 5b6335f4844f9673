//! What changes a plant during a run: its timed events (faults, payloads, floor patches,
//! sensor faults, derating, a new floor), the motor drivers' fault reports, and the setters
//! a user calls for the same changes between steps.

use super::Plant;
use crate::disturbance::{Action, WheelFault, derate_scale};
use crate::error::SimError;
use crate::robot::{Ground, MAX_WHEELS, Payload};
use crate::terrain::FloorRegion;

impl Plant {
    /// Sets a wheel's fault (`WheelFault::None` repairs it). Refused for a wheel that does not exist.
    pub fn set_wheel_fault(&mut self, wheel: usize, fault: WheelFault) -> Result<(), SimError> {
        if wheel >= self.layout.n {
            return Err(SimError::NoSuchWheel { index: wheel, wheels: self.layout.n });
        }
        self.wheels.faults[wheel] = fault;
        // A report still due was about the fault this one replaces.
        self.events.pending_reports.retain(|&(_, w)| w != wheel);
        if fault == WheelFault::None && self.wheels.reported[wheel] {
            // Repaired: the driver withdraws its report and the wheel is allocated again.
            self.report_wheel_fault(wheel, false)?;
        }
        if fault == WheelFault::Stuck {
            self.wheels.w[wheel] = 0.0;
        }
        if fault != WheelFault::None {
            self.wheels.torque[wheel] = 0.0;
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
        self.wheels.reported[wheel] = reported;
        self.state.wheels[wheel].reported = reported;
        self.reallocate();
        Ok(())
    }

    /// The controller takes the wheels marked `true` out of the wrench allocation (a
    /// failure it detected itself, with nobody reporting it: `Command::excluded`), or puts
    /// them back (`false`). The allocation uses the wheels neither reported nor excluded;
    /// as for a report, if those cannot produce every body wrench it keeps every wheel.
    /// Entries past the robot's wheel count are ignored.
    pub fn exclude_wheels(&mut self, excluded: &[bool; MAX_WHEELS]) {
        let n = self.layout.n;
        let mut e = [false; MAX_WHEELS];
        e[..n].copy_from_slice(&excluded[..n]);
        if e != self.wheels.excluded {
            self.wheels.excluded = e;
            self.reallocate();
        }
    }

    /// The wheels the allocation leaves out (reported or excluded).
    pub fn wheels_out(&self) -> [bool; MAX_WHEELS] {
        self.wheels.available().map(|a| !a)
    }

    /// The allocation over the wheels neither reported nor excluded.
    fn reallocate(&mut self) {
        self.layout.core = self.nominal.with_available(&self.wheels.available()).unwrap_or(self.nominal);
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

    pub(super) fn apply_due_events(&mut self, t: f64) {
        // Half a step of tolerance so that `at = k dt` fires at step k despite round-off.
        while self.events.next < self.events.list.len()
            && self.events.list[self.events.next].at <= t + 0.5 * self.opts.dt
        {
            let (at, action) =
                (self.events.list[self.events.next].at, self.events.list[self.events.next].action.clone());
            self.events.next += 1;
            // Validated at construction: these cannot fail.
            let _ = match action {
                Action::WheelFault { wheel, fault, detected_after } => {
                    let r = self.set_wheel_fault(wheel, fault);
                    if let Some(d) = detected_after {
                        self.events.pending_reports.push((at + d, wheel));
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
        while let Some(k) = self.events.pending_reports.iter().position(|&(at, _)| at <= due) {
            let (_, wheel) = self.events.pending_reports.swap_remove(k);
            let _ = self.report_wheel_fault(wheel, true);
        }
    }
}
