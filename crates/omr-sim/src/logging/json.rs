//! The JSON of the messages written every log tick (and of the paths), by hand.
//!
//! serde's derive spent most of the writer thread's time on these few fixed shapes: a
//! `log10`, a power and a division per number for the rounding, then a shortest-digits
//! search for the rounded double, and an escape scan of every key. Here the keys are byte
//! literals and a number's nine digits come from one scaling by an exact power of ten
//! ([`decimal`]), the same scaling [`round_sig`] uses, so a number reads back as
//! the double `round_sig` gives. The readers (the tests, Foxglove) see the same JSON
//! values serde wrote; the schemas check the shapes.

use serde::Serialize;

use crate::disturbance::WheelFault;
use crate::robot::MAX_WHEELS;

/// Significant digits of the logged numbers: relative error below 5e-9, far below anything
/// a plot shows, and about half the JSON of full precision (17 digits), which compresses
/// several times better: the log's cost is mostly zstd on those bytes.
pub const DIGITS: i32 = 9;

/// `x` rounded to [`DIGITS`] significant digits (the nearest double to that decimal, so
/// serde_json prints at most [`DIGITS`] digits); left alone where that needs a power of ten
/// beyond 10^22 (|x| from about 1e31 up or below about 1e-14: rare here).
pub(super) fn round_sig(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let Some((m, e)) = decimal(x.abs()) else {
        return x;
    };
    // m and the power are exact: one rounding, to the double nearest the decimal. `decimal`
    // found the scaling by 10^(DIGITS - 1 - e) in the table, so its inverse is there too.
    scale(f64::from(m), e - (DIGITS - 1)).map_or(x, |r| r.copysign(x))
}

/// A logged number: serialized rounded to [`DIGITS`] significant digits ([`round_sig`]),
/// so the rounding costs the writer thread, not the simulation's.
#[derive(Clone, Copy, Debug)]
pub(super) struct Num(pub(super) f64);

impl Serialize for Num {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(round_sig(self.0))
    }
}

/// Simulated time in nanoseconds (negative and non-finite times are 0).
pub(super) fn nanos(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 { (t * 1e9).round() as u64 } else { 0 }
}

#[derive(Clone, Copy, Debug, Serialize)]
pub(super) struct Time {
    sec: u64,
    nsec: u32,
}

impl Time {
    pub(super) fn at(t: f64) -> Self {
        let ns = nanos(t);
        Self { sec: ns / 1_000_000_000, nsec: (ns % 1_000_000_000) as u32 }
    }
}

/// One wheel of `/wheels`.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct WheelRow {
    pub(super) command: f64,
    pub(super) torque: f64,
    pub(super) speed: f64,
    pub(super) slip: f64,
    pub(super) slipping: bool,
    pub(super) normal: f64,
    pub(super) mu: f64,
    pub(super) force: f64,
    pub(super) fault: WheelFault,
}

/// The numbers of one log tick's messages (`/tf`, the poses, `/controller/state`,
/// `/wheels`, `/disturbance`), every one finite.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Tick {
    pub(super) t: f64,
    pub(super) q: [f64; 3],
    pub(super) q_d: [f64; 3],
    pub(super) e: [f64; 3],
    pub(super) position_error: f64,
    pub(super) s: [f64; 3],
    pub(super) s_norm: f64,
    pub(super) tau: [f64; 3],
    pub(super) network: [f64; 3],
    pub(super) feedback: [f64; 3],
    pub(super) robust: [f64; 3],
    pub(super) pd: [f64; 3],
    pub(super) model: [f64; 3],
    pub(super) allocation_scale: f64,
    pub(super) w_norm: f64,
    pub(super) awake: usize,
    pub(super) faults: u16,
    pub(super) rejected: bool,
    pub(super) wheels: [WheelRow; MAX_WHEELS],
    pub(super) wheel_count: usize,
    pub(super) disturbance: [f64; 3],
    pub(super) disturbance_norm: f64,
}

/// A wheel fault as `/wheels` names it (the schema's enum; serde's names).
pub(super) fn fault_str(f: WheelFault) -> &'static str {
    match f {
        WheelFault::None => "none",
        WheelFault::ZeroTorque => "zero-torque",
        WheelFault::Stuck => "stuck",
    }
}

/// Exact powers of ten as doubles (10^22 is the last one a double holds exactly).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// `10^(DIGITS - 1)` and `10^DIGITS`: the range of the digits of [`decimal`].
const LOW: f64 = 1e8;
const HIGH: f64 = 1e9;
const _: () = assert!(DIGITS == 9, "LOW and HIGH are 10^(DIGITS - 1) and 10^DIGITS");

/// `a * 10^k` with one rounding (an exact power, multiplied or divided), `None` for |k| > 22.
pub(super) fn scale(a: f64, k: i32) -> Option<f64> {
    let p = *POW10.get(k.unsigned_abs() as usize)?;
    Some(if k >= 0 { a * p } else { a / p })
}

/// A positive finite `a` as `m * 10^(e - DIGITS + 1)` with `m` the [`DIGITS`] significant
/// digits rounded to nearest (`10^8 <= m < 10^9`) and `e = floor(log10(a))` of the rounded
/// value; `None` where the scaling needs a power beyond 10^22 (|a| from about 1e31 up, below
/// about 1e-14, subnormals), which the callers handle another way.
pub(super) fn decimal(a: f64) -> Option<(u32, i32)> {
    // floor(log10(a)) from the binary exponent: floor(e2 * log10(2)) is it or one less.
    let e2 = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    if e2 == -1023 {
        return None;
    }
    let mut e = (e2 * 78_913) >> 18;
    // At most one correction each way: the estimate's own, and a rounding that carries.
    for _ in 0..3 {
        let k = DIGITS - 1 - e;
        let Some(scaled) = scale(a, k) else {
            // An estimate one short just past the table's end: try the next exponent.
            if k == POW10.len() as i32 {
                e += 1;
                continue;
            }
            return None;
        };
        let m = scaled.round();
        if m >= HIGH {
            e += 1;
        } else if m < LOW {
            e -= 1;
        } else {
            return Some((m as u32, e));
        }
    }
    None
}

/// A finite number to [`DIGITS`] significant digits (`0.0` for zero, trailing zeros
/// dropped, plain notation from 1e-5 to 1e15, else an exponent). Reads back as
/// `round_sig(x)`.
pub(super) fn sig(out: &mut Vec<u8>, x: f64) {
    if x == 0.0 {
        out.extend_from_slice(if x.is_sign_negative() { b"-0.0" } else { b"0.0" });
        return;
    }
    let Some((m, e)) = decimal(x.abs()) else {
        // Out of the table's range (rare): left as it is, as `round_sig` leaves it.
        return exact(out, x);
    };
    if x < 0.0 {
        out.push(b'-');
    }
    let mut buf = itoa::Buffer::new();
    let d = buf.format(m).as_bytes();
    // Without the trailing zeros (at least one digit).
    let n = d.iter().rposition(|&c| c != b'0').map_or(1, |i| i + 1);
    let d = &d[..n];
    match e {
        0..=15 => {
            let int = e as usize + 1;
            if d.len() <= int {
                out.extend_from_slice(d);
                out.extend(core::iter::repeat_n(b'0', int - d.len()));
                out.extend_from_slice(b".0");
            } else {
                out.extend_from_slice(&d[..int]);
                out.push(b'.');
                out.extend_from_slice(&d[int..]);
            }
        }
        -5..=-1 => {
            out.extend_from_slice(b"0.");
            out.extend(core::iter::repeat_n(b'0', (-e - 1) as usize));
            out.extend_from_slice(d);
        }
        _ => {
            out.push(d[0]);
            if d.len() > 1 {
                out.push(b'.');
                out.extend_from_slice(&d[1..]);
            }
            out.push(b'e');
            out.extend_from_slice(itoa::Buffer::new().format(e).as_bytes());
        }
    }
}

/// A finite number with the shortest digits that read back exactly (the simulated time),
/// as serde_json writes it (it uses the same formatter).
pub(super) fn exact(out: &mut Vec<u8>, x: f64) {
    let x = if x.is_finite() { x } else { 0.0 };
    out.extend_from_slice(zmij::Buffer::new().format_finite(x).as_bytes());
}

fn uint(out: &mut Vec<u8>, n: u64) {
    out.extend_from_slice(itoa::Buffer::new().format(n).as_bytes());
}

fn boolean(out: &mut Vec<u8>, b: bool) {
    out.extend_from_slice(if b { b"true" } else { b"false" });
}

/// `{"sec":..,"nsec":..}`.
fn time(out: &mut Vec<u8>, t: f64) {
    let ts = Time::at(t);
    out.extend_from_slice(b"{\"sec\":");
    uint(out, ts.sec);
    out.extend_from_slice(b",\"nsec\":");
    uint(out, u64::from(ts.nsec));
    out.push(b'}');
}

/// `[a,b,c]`.
fn vec3(out: &mut Vec<u8>, v: &[f64; 3]) {
    out.push(b'[');
    sig(out, v[0]);
    out.push(b',');
    sig(out, v[1]);
    out.push(b',');
    sig(out, v[2]);
    out.push(b']');
}

/// Keys (with their leading comma or brace) and numbers, in order.
fn nums(out: &mut Vec<u8>, fields: &[(&[u8], f64)]) {
    for &(key, x) in fields {
        out.extend_from_slice(key);
        sig(out, x);
    }
}

/// Keys and 3-vectors, in order.
fn vecs(out: &mut Vec<u8>, fields: &[(&[u8], &[f64; 3])]) {
    for &(key, v) in fields {
        out.extend_from_slice(key);
        vec3(out, v);
    }
}

/// `"x":..,"y":..,"z":0.0` of a point in the plane.
fn xy0(out: &mut Vec<u8>, x: f64, y: f64) {
    out.extend_from_slice(b"{\"x\":");
    sig(out, x);
    out.extend_from_slice(b",\"y\":");
    sig(out, y);
    out.extend_from_slice(b",\"z\":0.0}");
}

/// The quaternion of a rotation by `yaw` about z.
fn yaw(out: &mut Vec<u8>, yaw: f64) {
    let (s, c) = (0.5 * yaw).sin_cos();
    out.extend_from_slice(b"{\"x\":0.0,\"y\":0.0,\"z\":");
    sig(out, s);
    out.extend_from_slice(b",\"w\":");
    sig(out, c);
    out.push(b'}');
}

/// A foxglove.Pose of a planar pose `[x, y, yaw]`.
fn pose(out: &mut Vec<u8>, q: &[f64; 3]) {
    out.extend_from_slice(b"{\"position\":");
    xy0(out, q[0], q[1]);
    out.extend_from_slice(b",\"orientation\":");
    yaw(out, q[2]);
    out.push(b'}');
}

/// foxglove.FrameTransform `world -> child` at `t`.
pub(super) fn frame_transform(out: &mut Vec<u8>, t: f64, child: &str, q: &[f64; 3]) {
    out.extend_from_slice(b"{\"timestamp\":");
    time(out, t);
    out.extend_from_slice(b",\"parent_frame_id\":\"world\",\"child_frame_id\":\"");
    // Our own frame names: no characters to escape.
    out.extend_from_slice(child.as_bytes());
    out.extend_from_slice(b"\",\"translation\":");
    xy0(out, q[0], q[1]);
    out.extend_from_slice(b",\"rotation\":");
    yaw(out, q[2]);
    out.push(b'}');
}

/// foxglove.PoseInFrame in `world`.
pub(super) fn pose_in_frame(out: &mut Vec<u8>, t: f64, q: &[f64; 3]) {
    out.extend_from_slice(b"{\"timestamp\":");
    time(out, t);
    out.extend_from_slice(b",\"frame_id\":\"world\",\"pose\":");
    pose(out, q);
    out.push(b'}');
}

/// foxglove.PosesInFrame in `world`.
pub(super) fn poses_in_frame(out: &mut Vec<u8>, t: f64, poses: &[[f64; 3]]) {
    out.extend_from_slice(b"{\"timestamp\":");
    time(out, t);
    out.extend_from_slice(b",\"frame_id\":\"world\",\"poses\":[");
    for (i, q) in poses.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        pose(out, q);
    }
    out.extend_from_slice(b"]}");
}

/// omr.ControllerState.
pub(super) fn controller_state(out: &mut Vec<u8>, k: &Tick) {
    out.extend_from_slice(b"{\"timestamp\":");
    time(out, k.t);
    out.extend_from_slice(b",\"t\":");
    exact(out, k.t);
    vecs(out, &[(b",\"q\":", &k.q), (b",\"q_d\":", &k.q_d), (b",\"e\":", &k.e)]);
    nums(out, &[(b",\"position_error\":", k.position_error)]);
    vecs(out, &[(b",\"s\":", &k.s)]);
    nums(out, &[(b",\"s_norm\":", k.s_norm)]);
    vecs(
        out,
        &[
            (b",\"tau\":", &k.tau),
            (b",\"network\":", &k.network),
            (b",\"feedback\":", &k.feedback),
            (b",\"robust\":", &k.robust),
            (b",\"pd\":", &k.pd),
            (b",\"model\":", &k.model),
        ],
    );
    nums(out, &[(b",\"allocation_scale\":", k.allocation_scale), (b",\"w_norm\":", k.w_norm)]);
    out.extend_from_slice(b",\"awake\":");
    uint(out, k.awake as u64);
    out.extend_from_slice(b",\"faults\":");
    uint(out, u64::from(k.faults));
    out.extend_from_slice(b",\"rejected\":");
    boolean(out, k.rejected);
    out.push(b'}');
}

/// omr.Wheels.
pub(super) fn wheels(out: &mut Vec<u8>, k: &Tick) {
    out.extend_from_slice(b"{\"timestamp\":");
    time(out, k.t);
    out.extend_from_slice(b",\"wheels\":[");
    for (i, w) in k.wheels[..k.wheel_count].iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        nums(
            out,
            &[
                (b"{\"command\":", w.command),
                (b",\"torque\":", w.torque),
                (b",\"speed\":", w.speed),
                (b",\"slip\":", w.slip),
            ],
        );
        out.extend_from_slice(b",\"slipping\":");
        boolean(out, w.slipping);
        nums(out, &[(b",\"normal\":", w.normal), (b",\"mu\":", w.mu), (b",\"force\":", w.force)]);
        out.extend_from_slice(b",\"fault\":\"");
        out.extend_from_slice(fault_str(w.fault).as_bytes());
        out.extend_from_slice(b"\"}");
    }
    out.extend_from_slice(b"]}");
}

/// omr.Disturbance (chassis frame).
pub(super) fn disturbance(out: &mut Vec<u8>, k: &Tick) {
    out.extend_from_slice(b"{\"timestamp\":");
    time(out, k.t);
    out.extend_from_slice(b",\"frame_id\":\"base_link\",\"wrench\":");
    vec3(out, &k.disturbance);
    out.extend_from_slice(b",\"norm\":");
    sig(out, k.disturbance_norm);
    out.push(b'}');
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(x: f64) -> String {
        let mut v = Vec::new();
        sig(&mut v, x);
        String::from_utf8(v).unwrap()
    }

    /// Numbers of both signs spread over 64 decades (the crate's own generator).
    fn numbers(n: usize) -> impl Iterator<Item = f64> {
        use rand_core::Rng;
        let mut rng = crate::random::stream_rng(7, 0);
        (0..n).map(move |_| {
            let z = rng.next_u64();
            let mantissa = crate::random::uniform(&mut rng);
            let decade = ((z & 0x3f) as i32) - 32;
            let sign = if z & 0x40 != 0 { -1.0 } else { 1.0 };
            sign * (1.0 + 9.0 * mantissa) * 10f64.powi(decade)
        })
    }

    /// The significant digits of a JSON number's text.
    fn significant(s: &str) -> usize {
        let mantissa = s.split('e').next().unwrap().trim_start_matches('-').replace('.', "");
        mantissa.trim_start_matches('0').trim_end_matches('0').len()
    }

    #[test]
    fn nine_digits_read_back_within_half_a_unit_of_the_ninth() {
        for x in numbers(200_000) {
            let s = text(x);
            let back: f64 = s.parse().unwrap();
            // Half a unit of the 9th significant digit, at most 5e-9 of the value (with a
            // margin for the parse's own rounding).
            let e = x.abs().log10().floor();
            let half_unit = 0.5 * 10f64.powf(e - 8.0);
            assert!((back - x).abs() <= half_unit * (1.0 + 1e-7), "{x} -> {s}");
            assert!((back - x).abs() <= 5e-9 * x.abs() * (1.0 + 1e-7), "{x} -> {s}");
            if decimal(x.abs()).is_some() {
                assert!(significant(&s) <= 9, "{x} -> {s}: more than 9 significant digits");
            } else {
                assert!(!(1e-14..1e30).contains(&x.abs()), "{x}: in range, not rounded");
                // Beyond the exact powers of ten: left as it is, shortest digits.
                assert_eq!(back.to_bits(), x.to_bits(), "{x} -> {s}");
            }
            // A JSON number that serde_json parses to the same double.
            let json: f64 = serde_json::from_str(&s).unwrap();
            assert_eq!(json.to_bits(), back.to_bits(), "{s}");
        }
    }

    #[test]
    fn the_text_reads_back_as_the_rounded_double() {
        for x in numbers(50_000) {
            let back: f64 = text(x).parse().unwrap();
            assert_eq!(back.to_bits(), super::round_sig(x).to_bits(), "{x} -> {}", text(x));
        }
    }

    #[test]
    fn closed_forms() {
        for (x, s) in [
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (1.234567890123e20, "1.23456789e20"),
            (-2.5, "-2.5"),
            (0.1, "0.1"),
            (123456789.0, "123456789.0"),
            (1234567891.0, "1234567890.0"),
            (0.123456789123, "0.123456789"),
            (9.9999999996, "10.0"),
            (0.000012345, "0.000012345"),
            (0.0000012345, "1.2345e-6"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e16"),
            (-3.0e-9, "-3e-9"),
        ] {
            assert_eq!(text(x), s, "{x}");
        }
        // Out of the exact powers' range: as serde_json writes the double.
        for x in [f64::MAX, -f64::MAX, 5e-324, 1.234567890123e35, 1.234567890123e-20] {
            assert_eq!(text(x), serde_json::to_string(&x).unwrap(), "{x}");
        }
    }

    #[test]
    fn exact_time_keeps_every_digit() {
        for t in [0.0, 0.01, 12.34, 99.99, 1.0, 100.0, 0.1 + 0.2] {
            let mut v = Vec::new();
            exact(&mut v, t);
            let s = String::from_utf8(v).unwrap();
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), f64::to_bits(t), "{s}");
            assert_eq!(s, serde_json::to_string(&t).unwrap());
        }
    }
}
