//! Borrowing the two mutable classes (`Controller`, `Simulator`) with an error a user can
//! act on.
//!
//! pyo3 keeps a borrow flag per object: `simulate(controller=ctrl)` holds `ctrl` mutably
//! for the whole run (with the GIL released, so another thread may call `ctrl`'s methods
//! meanwhile), and a call holds its object while it runs. pyo3's own refusal is
//! `RuntimeError("Already mutably borrowed")` (for a `&self` method) and a panic for
//! `Bound::borrow()`; every method of these classes instead takes `slf: &Bound<Self>` and
//! borrows through [`read`] / [`write`], which raise [`BusyError`] naming the class and
//! what to do. Methods convert their arguments (which may run Python code: `__float__`,
//! `__array__`) *before* borrowing, so such code may use the object freely.

use pyo3::prelude::*;
use pyo3::pyclass::boolean_struct::False;
use pyo3::{PyClass, PyRef, PyRefMut};

pyo3::create_exception!(
    omr,
    BusyError,
    pyo3::exceptions::PyRuntimeError,
    "An omr.Controller or omr.Simulator was called while another call is using it: \
     simulate(controller=ctrl) running in another thread, or Python code run by a call on \
     the object (a callback). A subclass of RuntimeError; the object is unchanged. Wait for \
     the other call to return, or use a copy (copy.copy(obj))."
);

/// A class whose instances can be busy (a mutable pyclass; its Python name is
/// `PyClass::NAME`).
pub(crate) trait Busy: PyClass<Frozen = False> {}

#[cold]
fn busy<T: Busy>() -> PyErr {
    BusyError::new_err(format!(
        "omr.{} is in use by another call (simulate(controller=...) in another thread, or a callback of \
         a call on it); wait for that call to return, or work on a copy (copy.copy)",
        <T as PyClass>::NAME
    ))
}

/// `slf` borrowed for reading, or [`BusyError`].
#[inline]
pub(crate) fn read<'py, T: Busy>(slf: &Bound<'py, T>) -> PyResult<PyRef<'py, T>> {
    slf.try_borrow().map_err(|_| busy::<T>())
}

/// `slf` borrowed for writing, or [`BusyError`].
#[inline]
pub(crate) fn write<'py, T: Busy>(slf: &Bound<'py, T>) -> PyResult<PyRefMut<'py, T>> {
    slf.try_borrow_mut().map_err(|_| busy::<T>())
}
