//! The recycled result arrays of `Controller.step`.

use numpy::PyArray1;
use pyo3::prelude::*;

/// The (3,) arrays `Controller.step` returns its wrench in when no `out` is given.
///
/// A new numpy array and its deallocation cost about 70 ns, most of a call's budget
/// (BENCHMARKS.md, "Fastcall `Controller.step`"). An array that only this object references
/// (reference count 1: the caller has dropped what an earlier call returned) can be seen by
/// no one, so filling it again is indistinguishable from allocating a new one -- the trick
/// CPython's `zip` and `enumerate` play with their result tuples -- provided it is still a
/// writable (3,) float64 array (a caller may have changed its flags, shape or dtype in
/// place before dropping it; such an array is simply replaced). Two slots cover
/// `tau = ctrl.step(...)` in a loop, where the previous result is still bound while the
/// next call runs.
#[derive(Debug, Default)]
pub(crate) struct Results {
    slots: [Option<Py<PyArray1<f64>>>; 2],
    /// The slot a new array goes into when neither is free.
    next: usize,
}

impl Results {
    #[inline(always)]
    pub(crate) fn give<'py>(&mut self, py: Python<'py>, tau: &[f64; 3]) -> Bound<'py, PyAny> {
        for a in self.slots.iter().flatten() {
            // SAFETY: a live object (the slot holds a reference), GIL held.
            if unsafe { pyo3::ffi::Py_REFCNT(a.as_ptr()) } == 1
                && let Ok(out) = crate::convert::out3(a.bind(py).as_any())
            {
                return out.write(tau);
            }
        }
        let a = PyArray1::from_slice(py, tau);
        // The array this replaces is released through `Bound` (a direct decref): `step`
        // runs in the fastcall trampoline, where pyo3 does not count the thread as attached
        // and would queue a dropped `Py` for later instead.
        if let Some(old) = self.slots.get_mut(self.next).and_then(|s| s.replace(a.clone().unbind())) {
            drop(old.into_bound(py));
        }
        self.next = (self.next + 1) % self.slots.len();
        a.into_any()
    }
}
