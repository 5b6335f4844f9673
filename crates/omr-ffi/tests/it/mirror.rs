//! The closed loop of `tests/c/closed_loop_body.h`, run through omr-core directly (not the
//! C ABI), writing the same text: the independent side of the bit-for-bit comparison.
//!
//! Every line mirrors one `emit_*` call of the C program, with the arithmetic of the plant
//! and the reference in the same order; statuses are written as the numbers the C ABI
//! documents for each outcome (`OMR_OK` 0, `OMR_STATE_BUFFER_TOO_SMALL` 10, ...), derived
//! here from omr-core's results, not from omr-ffi's mapping.

use std::fmt::Write;

use omr_core::nalgebra::Vector3;
use omr_core::wheels::Allocation;
use omr_core::{Config, Controller, Divergence, Dormancy, Input, Output, PdAssist, PersistError, Real, WheelLayout};

const STEPS: u64 = 1000;

/// `OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER`, as the C ABI documents them (1, 32768).
const BAD_POINTER_FAULTS: u64 = 1 | 32768;
/// `OMR_BAD_POINTER`.
const BAD_POINTER: u64 = 1;

#[derive(Default)]
pub struct Text(pub String);

impl Text {
    fn str(&mut self, s: &str) {
        self.0.push_str(s);
    }
    fn hex(&mut self, x: u64) {
        let _ = write!(self.0, " {x:016x}");
    }
    fn real<T: Real>(&mut self, x: T) {
        self.hex(x.to_f64().to_bits());
    }
    fn v3<T: Real>(&mut self, v: &Vector3<T>) {
        for x in v.iter() {
            self.real(*x);
        }
    }
    fn end(&mut self) {
        self.0.push('\n');
    }

    fn out<T: Real>(&mut self, label: &str, i: u64, o: &Output<T>) {
        self.str(label);
        self.hex(i);
        for v in [&o.tau, &o.network, &o.feedback, &o.robust, &o.pd, &o.e, &o.de, &o.s, &o.s_b] {
            self.v3(v);
        }
        self.real(o.w_norm);
        self.real(o.dt_used);
        self.hex(o.awake as u64);
        self.hex(u64::from(o.faults.bits()));
        self.end();
    }

    /// What the C ABI writes to `out` for a step refused for a bad pointer.
    fn bad_pointer_out<T: Real>(&mut self, label: &str, i: u64) {
        self.str(label);
        self.hex(i);
        for _ in 0..27 + 2 {
            self.real(T::zero());
        }
        self.hex(0);
        self.hex(BAD_POINTER_FAULTS);
        self.end();
    }

    fn alloc<T: Real>(&mut self, a: &Allocation<T, 4>) {
        self.str("alloc");
        for x in a.torques.iter() {
            self.real(*x);
        }
        self.v3(&a.wrench);
        self.real(a.scale);
        self.end();
    }

    fn status(&mut self, label: &str, s: u64, n: u64) {
        self.str(label);
        self.hex(s);
        self.hex(n);
        self.end();
    }
}

fn sincos<T: Real>(x: T) -> (T, T) {
    let t = T::of;
    let x2 = x * x;
    let s = x
        * (t(1.0)
            + x2 * (t(-1.0 / 6.0)
                + x2 * (t(1.0 / 120.0)
                    + x2 * (t(-1.0 / 5040.0) + x2 * (t(1.0 / 362880.0) + x2 * t(-1.0 / 39916800.0))))));
    let c = t(1.0)
        + x2 * (t(-0.5)
            + x2 * (t(1.0 / 24.0)
                + x2 * (t(-1.0 / 720.0)
                    + x2 * (t(1.0 / 40320.0) + x2 * (t(-1.0 / 3628800.0) + x2 * t(1.0 / 479001600.0))))));
    (s, c)
}

/// The C ABI's status number for a save or load result (only the outcomes the loop makes).
fn persist_status<X>(r: &Result<X, PersistError>) -> u64 {
    match r {
        Ok(_) => 0,
        Err(PersistError::BufferTooSmall { .. }) => 10,
        Err(PersistError::Truncated { .. } | PersistError::TrailingBytes { .. }) => 14,
        Err(PersistError::BadCrc { .. }) => 15,
        Err(e) => panic!("the mirror loop does not expect {e:?}"),
    }
}

/// The three configs of the C program: what its `CONFIG_TWEAK` does to the paper config.
pub fn configs() -> (Config<f32>, Config<f64>, Config<f32>) {
    let mut all = Config::<f64>::paper();
    all.pd = Some(PdAssist::default());
    all.divergence = Some(Divergence::default());
    all.dormancy = Some(Dormancy::default());
    let mut dormant = Config::<f32>::paper();
    dormant.dormancy = Some(Dormancy::default());
    (Config::paper(), all, dormant)
}

/// The whole text of `closed_loop_output`.
pub fn closed_loop_text() -> String {
    let (a, b, c) = configs();
    let mut t = Text::default();
    run::<f32, 25>(&mut t, "instantiation f32k25 paper", a);
    run::<f64, 25>(&mut t, "instantiation f64k25 pd+divergence+dormancy", b);
    run::<f32, 100>(&mut t, "instantiation f32k100 dormancy", c);
    t.0
}

fn run<T: Real, const K: usize>(t: &mut Text, label: &str, cfg: Config<T>) {
    let r = T::of;
    t.str(label);
    t.end();
    let mut ctrl = Controller::<T, K>::new(cfg).expect("the mirror's config is valid");
    t.status("init", 0, 0);
    let wheels = WheelLayout::<T, 4>::mecanum(r(0.228), r(0.158), r(0.0475), r(30.0)).expect("valid wheels");
    t.status("wheels", 0, 0);

    let (mass, inertia, friction, dt) = (r(10.0), r(1.0), r(2.0), r(0.001));
    let w = r(2.0 * core::f64::consts::PI / 10.0);
    let rad = r(0.5);
    let mut q = [r(0.1), r(-0.1), r(0.05)];
    let mut v = [T::zero(); 3];
    for k in 0..STEPS {
        let time = r(k as f64) * dt;
        let (sn, cs) = sincos(w * time);
        let input = Input {
            q: Vector3::from(q),
            v: Vector3::from(v),
            q_d: Vector3::new(rad * cs - rad, rad * sn, r(0.1) * time),
            dq_d: Vector3::new(-rad * w * sn, rad * w * cs, r(0.1)),
            ddq_d: Vector3::new(-rad * w * w * cs, -rad * w * w * sn, r(0.0)),
        };
        let (o, al) = ctrl.step_with_wheels(&input, dt, &wheels);
        t.out("step", k, &o);
        t.alloc(&al);
        let (vx, vy, om) = (v[0], v[1], v[2]);
        let ax = (al.wrench[0] - friction * vx) / mass + om * vy;
        let ay = (al.wrench[1] - friction * vy) / mass - om * vx;
        let aw = (al.wrench[2] - friction * om) / inertia;
        let (s, c) = sincos(q[2]);
        q[0] += (c * vx - s * vy) * dt;
        q[1] += (s * vx + c * vy) * dt;
        q[2] += om * dt;
        v[0] = vx + ax * dt;
        v[1] = vy + ay * dt;
        v[2] = om + aw * dt;
    }

    let mut input = Input::zeros();
    input.q[0] = r(f64::NAN);
    t.out("nan", 0, &ctrl.step(&input, dt));
    let mut input = Input::zeros();
    t.out("dt0", 0, &ctrl.step(&input, r(0.0)));
    input.q_d[0] = r(0.02);
    t.out("dtbig", 0, &ctrl.step(&input, r(0.2)));
    t.bad_pointer_out::<T>("nullctrl", BAD_POINTER_FAULTS);
    t.status("nullin", 0, BAD_POINTER_FAULTS);
    t.status("nullsave", BAD_POINTER, 0);

    let state_bytes = Controller::<T, K>::STATE_BYTES;
    let mut state = vec![0u8; state_bytes + 16];
    // A refused save leaves `*written` as it was: 0 from the C program's initialiser.
    let short = ctrl.save(&mut state[..state_bytes - 1]);
    t.status("saveshort", persist_status(&short), 0);
    let saved = ctrl.save(&mut state);
    let n = *saved.as_ref().expect("save into a large enough buffer");
    t.status("save", persist_status(&saved), n as u64);
    t.str("state");
    for (m, b) in state[..n].iter().enumerate() {
        if m % 64 == 0 {
            t.end();
            t.str("bytes");
        }
        let _ = write!(t.0, "{b:02x}");
    }
    t.end();
    let mut fresh = Controller::<T, K>::new(*ctrl.config()).expect("valid config");
    t.status("load", persist_status(&fresh.load(&state[..n])), n as u64);
    let mut input = Input::zeros();
    input.q_d[0] = r(0.05);
    input.dq_d[1] = r(0.1);
    for k in 0..10 {
        ctrl.step(&input, dt);
        t.out("loaded", k, &fresh.step(&input, dt));
    }

    let n = fresh.save(&mut state).expect("save");
    state[n / 2] ^= 0x10;
    t.status("corrupt", persist_status(&fresh.load(&state[..n])), n as u64);
    t.status("truncated", persist_status(&fresh.load(&state[..n - 1])), (n - 1) as u64);
    t.status("nullload", BAD_POINTER, n as u64);
    ctrl.step(&input, dt);
    t.out("kept", 0, &fresh.step(&input, dt));

    ctrl.reset();
    t.status("reset", 0, 0);
    t.out("afterreset", 0, &ctrl.step(&input, dt));
}
