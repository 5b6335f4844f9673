//! `Controller.step`, the hot call: its arguments checked (all before the controller is
//! touched), one step of the core, the wrench returned in a recycled array
//! (`src/results.rs`) or in `out`; installed with the fastcall convention (`src/fastcall.rs`).

use omr_core::Input;
use omr_core::nalgebra::Vector3;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;

use crate::controller::Controller;
use crate::convert::{positive, value_error, vec3};
use crate::fastcall::{self, FastMethod, Signature};

/// The five vectors of a step, each checked (shape, finite) with its argument named.
#[inline(always)]
pub(crate) fn step_input(a: [&Bound<'_, PyAny>; 5]) -> PyResult<Input<f64>> {
    if let Some([q, v, q_d, dq_d, ddq_d]) = crate::convert::vectors_fast(a) {
        return Ok(Input { q: q.into(), v: v.into(), q_d: q_d.into(), dq_d: dq_d.into(), ddq_d: ddq_d.into() });
    }
    let [q, v, q_d, dq_d, ddq_d] = a;
    Ok(Input {
        q: vec3(q, "q")?.into(),
        v: vec3(v, "v")?.into(),
        q_d: vec3(q_d, "q_d")?.into(),
        dq_d: vec3(dq_d, "dq_d")?.into(),
        ddq_d: vec3(ddq_d, "ddq_d")?.into(),
    })
}

/// `step`'s arguments checked, in order: the five vectors, `dt`, then `out` (all before the
/// controller is touched, so a refusal changes nothing).
#[inline(always)]
pub(crate) fn step_args<'py>(
    a: [&Bound<'py, PyAny>; 5],
    dt: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Input<f64>, f64, Option<crate::convert::Out3<'py>>)> {
    let input = step_input(a)?;
    let dt = positive(crate::convert::arg::dt(dt)?, "dt")?;
    Ok((input, dt, out.filter(|o| !o.is_none()).map(crate::convert::out3).transpose()?))
}

/// `Controller.step`'s docstring; its first line is the text signature `inspect.signature`
/// and stubtest read (the method is made by [`fastcall::install`], not by pyo3).
pub(crate) const STEP_DOC: &str = "step($self, q, v, q_d, dq_d, ddq_d, dt, out=None)\n--\n\n\
One control step over `dt` seconds (control-law.md): measured pose `q` (world) and body
velocity `v`, reference `q_d`, `dq_d`, `ddq_d` (world). Returns the body wrench
`[Fx, Fy, Mz]` as a (3,) float64 array: one no one else holds (an array an earlier
call returned and every holder has since dropped may be filled again), or `out` (a
writable (3,) float64 array, positional or keyword) filled and returned. Every parameter may be given by keyword. A wrong shape, a non-finite value or
`dt <= 0` raises `ValueError` naming the argument and changes nothing (`out` included).";

impl Controller {
    /// `step`'s work once the arguments are bound (shared by the fastcall method and the
    /// pyo3-generated benchmark twin `_step_pyo3`): the arguments are converted first (their
    /// `__float__` / `__array__` may use this controller), then the controller is borrowed
    /// ([`crate::busy`]) for the step alone.
    #[inline(always)]
    pub(crate) fn step<'py>(
        slf: &Bound<'py, Self>,
        vectors: [&Bound<'py, PyAny>; 5],
        dt: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (input, dt, out) = step_args(vectors, dt, out)?;
        let mut c = crate::busy::write(slf)?;
        let tau = c.checked_step(&input, dt)?;
        Ok(match out {
            Some(out) => out.write(&tau),
            None => c.results.give(slf.py(), &tau),
        })
    }

    /// One step of the core on checked inputs; a step the core refuses (overflow) raises
    /// `ValueError` and leaves the state as it was.
    #[inline(always)]
    pub(crate) fn checked_step(&mut self, input: &Input<f64>, dt: f64) -> PyResult<[f64; 3]> {
        let o = self.core.step(input, dt);
        if o.faults.is_rejected() {
            // Inputs were checked before: only finite values so large that an intermediate
            // would overflow get here. Name the argument holding the largest of them.
            let args =
                [("q", &input.q), ("v", &input.v), ("q_d", &input.q_d), ("dq_d", &input.dq_d), ("ddq_d", &input.ddq_d)];
            let big = |v: &Vector3<f64>| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let (name, _) =
                args.iter().fold(("q", -1.0), |(n, m), (a, v)| if big(v) > m { (a, big(v)) } else { (n, m) });
            return Err(value_error(
                name,
                format!("values so large that the step would overflow ({:?}); refused, state unchanged", o.faults),
            ));
        }
        self.last = o;
        Ok(o.tau)
    }
}

/// `Controller.step`'s parameters.
pub(crate) static STEP_SIGNATURE: Signature = Signature {
    qualname: "Controller.step",
    params: &["q", "v", "q_d", "dq_d", "ddq_d", "dt", "out"],
    required: 6,
    interned: PyOnceLock::new(),
};

/// `step`'s arguments: the five vectors, `dt`, `out`.
pub(crate) type StepParams<'a, 'py> =
    ([&'a Bound<'py, PyAny>; 5], &'a Bound<'py, PyAny>, Option<&'a Bound<'py, PyAny>>);

/// The arguments of a `step`-shaped call, bound by [`STEP_SIGNATURE`].
pub(crate) fn step_params<'a, 'py>(a: &'a fastcall::Args<'_, 'py>) -> PyResult<StepParams<'a, 'py>> {
    match a {
        [Some(q), Some(v), Some(q_d), Some(dq_d), Some(ddq_d), Some(dt), out, ..] => {
            Ok(([q, v, q_d, dq_d, ddq_d], dt, out.as_deref()))
        }
        // `Signature::bind` has refused a call missing any of them.
        _ => Err(pyo3::exceptions::PyTypeError::new_err("Controller.step(): missing arguments")),
    }
}

/// `Controller.step` with the fastcall convention (see [`fastcall`]).
pub(crate) struct Step;

impl FastMethod for Step {
    fn signature() -> &'static Signature {
        &STEP_SIGNATURE
    }
    fn call<'py>(slf: &Bound<'py, PyAny>, a: &fastcall::Args<'_, 'py>) -> PyResult<Bound<'py, PyAny>> {
        let (vectors, dt, out) = step_params(a)?;
        Controller::step(slf.cast::<Controller>()?, vectors, dt, out)
    }
}
