//! Hot methods (`Controller.step`, `Simulator.step`) called with CPython's `METH_FASTCALL |
//! METH_KEYWORDS` convention although the wheel is built for the stable ABI of Python 3.9.
//!
//! Why: with `abi3-py39` pyo3 0.30 generates every method with arguments as `METH_VARARGS |
//! METH_KEYWORDS` (`maybe_define_fastcall_function_with_keywords!` in `pyo3::impl_::pymethods`
//! falls back to it when `Py_LIMITED_API` is set without `Py_3_10`), because the limited-API
//! *headers* declare `METH_FASTCALL` only from 3.10. So each call packs its arguments into a
//! new tuple (and a dict for keywords) that pyo3 then unpacks. The *calling convention*
//! itself is older: CPython has called `METH_FASTCALL | METH_KEYWORDS` functions (an array of
//! arguments, their count and a tuple of keyword names) since 3.7, the flag's value (0x0080)
//! has never changed, and the method descriptors `PyDescr_NewMethod` makes (stable ABI) call
//! them without building anything on every version this wheel supports (3.9+). The 3.10
//! limited API only made official what 3.9's runtime already does; so a method defined here
//! by hand with that flag works on 3.9 and later with the one abi3 wheel.
//!
//! What is hand-written is only the argument binding ([`Signature::bind`], which keeps
//! pyo3's error messages) and the trampoline ([`trampoline`]: GIL token, `catch_unwind` so
//! that no panic crosses the FFI boundary, the error set as the Python exception). The
//! methods' bodies are ordinary Rust on `Bound` values, borrowing the pyclass through pyo3's
//! public API; [`install`] puts such a method on a class at module init, replacing nothing
//! that pyo3 generated (the fast methods are not in `#[pymethods]`).

use std::ffi::{CString, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::exceptions::PyTypeError;
use pyo3::ffi;
use pyo3::panic::PanicException;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyString, PyTuple, PyType};

/// `METH_FASTCALL` (CPython's `methodobject.h`, unchanged since 3.7). pyo3-ffi declares it
/// only for the limited API of 3.10+, like the headers; see the module documentation for
/// why using it on 3.9 is sound.
const METH_FASTCALL: c_int = 0x0080;

/// The C signature of a `METH_FASTCALL | METH_KEYWORDS` function (`_PyCFunctionFastWithKeywords`).
type FastWithKeywords = unsafe extern "C" fn(
    *mut ffi::PyObject,
    *const *mut ffi::PyObject,
    ffi::Py_ssize_t,
    *mut ffi::PyObject,
) -> *mut ffi::PyObject;

/// Most parameters a fast method may have (the binding works on a fixed array).
pub(crate) const MAX_PARAMS: usize = 8;

/// The arguments of a call sorted into the parameters (`None`: not given).
pub(crate) type Args<'a, 'py> = [Option<Borrowed<'a, 'py, PyAny>>; MAX_PARAMS];

/// A method's Python signature: positional-or-keyword parameters, the first `required` of
/// them required, the rest defaulting to `None`.
pub(crate) struct Signature {
    /// `Class.method`, as pyo3 names a method in its errors.
    pub(crate) qualname: &'static str,
    /// Parameter names in order (at most [`MAX_PARAMS`]).
    pub(crate) params: &'static [&'static str],
    /// How many of them are required.
    pub(crate) required: usize,
    /// The parameter names as interned Python strings: the compiler interns keyword names,
    /// so a keyword usually matches by pointer without comparing text.
    pub(crate) interned: PyOnceLock<Vec<Py<PyString>>>,
}

impl Signature {
    /// Sorts a fastcall's `nargs` positional arguments and the keyword arguments named by
    /// `kwnames` (their values follow the positional ones in `args`) into the parameters,
    /// refusing what Python would (`TypeError`, worded as pyo3's generated methods word it).
    ///
    /// # Safety
    /// `args` points to `nargs` + `len(kwnames)` valid objects (or is null when there are
    /// none), `kwnames` is a tuple of str or null, all borrowed for `'a` (CPython's
    /// guarantee to a `METH_FASTCALL | METH_KEYWORDS` function during the call).
    #[inline(always)]
    pub(crate) unsafe fn bind<'a, 'py>(
        &self,
        py: Python<'py>,
        args: *const *mut ffi::PyObject,
        nargs: ffi::Py_ssize_t,
        kwnames: *mut ffi::PyObject,
    ) -> PyResult<Args<'a, 'py>> {
        let n = self.params.len();
        let mut out: Args<'a, 'py> = [None; MAX_PARAMS];
        let nargs = usize::try_from(nargs).unwrap_or(0);
        if nargs > n {
            return Err(self.too_many(nargs));
        }
        for (i, slot) in out.iter_mut().enumerate().take(nargs) {
            // SAFETY: `args` holds at least `nargs` valid objects (caller).
            *slot = Some(unsafe { Borrowed::from_ptr(py, *args.add(i)) });
        }
        // SAFETY: `kwnames` is a tuple or null (caller), borrowed for the call.
        if let Some(names) = unsafe { Borrowed::from_ptr_or_opt(py, kwnames) } {
            let names = names.cast::<PyTuple>()?;
            let interned = self
                .interned
                .get_or_init(py, || self.params.iter().map(|p| PyString::intern(py, p).unbind()).collect());
            for k in 0..names.len() {
                let name = names.get_borrowed_item(k)?;
                let i = match interned.iter().position(|p| p.as_ptr() == name.as_ptr()) {
                    Some(i) => i,
                    None => self.find(&name)?,
                };
                // SAFETY: the value of keyword `k` follows the positional arguments (caller).
                let value = unsafe { Borrowed::from_ptr(py, *args.add(nargs + k)) };
                let Some(slot) = out.get_mut(i) else {
                    return Err(PyTypeError::new_err(format!(
                        "{}() takes at most {MAX_PARAMS} arguments",
                        self.qualname
                    )));
                };
                if slot.replace(value).is_some() {
                    return Err(PyTypeError::new_err(format!(
                        "{}() got multiple values for argument '{}'",
                        self.qualname,
                        self.params.get(i).copied().unwrap_or("?")
                    )));
                }
            }
        }
        if out.iter().take(self.required).any(Option::is_none) {
            return Err(self.missing(&out));
        }
        Ok(out)
    }

    /// The parameter a keyword not matched by pointer names (a keyword built at run time,
    /// e.g. from a `**dict`, need not be interned).
    #[cold]
    fn find(&self, name: &Bound<'_, PyAny>) -> PyResult<usize> {
        let text = name.cast::<PyString>().ok().map(|s| s.to_string_lossy().into_owned());
        text.as_deref().and_then(|t| self.params.iter().position(|p| *p == t)).ok_or_else(|| {
            PyTypeError::new_err(format!("{}() got an unexpected keyword argument '{}'", self.qualname, name))
        })
    }

    #[cold]
    fn too_many(&self, given: usize) -> PyErr {
        let was = if given == 1 { "was" } else { "were" };
        let takes = if self.required == self.params.len() {
            format!("{}", self.required)
        } else {
            format!("from {} to {}", self.required, self.params.len())
        };
        PyTypeError::new_err(format!("{}() takes {takes} positional arguments but {given} {was} given", self.qualname))
    }

    #[cold]
    fn missing(&self, bound: &Args<'_, '_>) -> PyErr {
        let names: Vec<&str> = self
            .params
            .iter()
            .zip(bound.iter())
            .take(self.required)
            .filter(|(_, b)| b.is_none())
            .map(|(p, _)| *p)
            .collect();
        let list: Vec<String> = names.iter().map(|n| format!("'{n}'")).collect();
        let joined = match list.as_slice() {
            [one] => one.clone(),
            [a, b] => format!("{a} and {b}"),
            [init @ .., last] => format!("{}, and {last}", init.join(", ")),
            [] => String::new(),
        };
        let arguments = if names.len() == 1 { "argument" } else { "arguments" };
        PyTypeError::new_err(format!(
            "{}() missing {} required positional {arguments}: {joined}",
            self.qualname,
            names.len()
        ))
    }
}

/// A method called through [`trampoline`]: its signature and its body.
pub(crate) trait FastMethod {
    /// The Python signature the arguments are bound to.
    fn signature() -> &'static Signature;
    /// The method's body: `slf` is the object it was called on (any type: the method
    /// descriptor has checked it is an instance of the class), `args` the bound arguments.
    /// The trampoline's token comes from `Python::assume_attached`, which does not count
    /// the thread as attached: a `Py<T>` dropped here is queued by pyo3 for a later decref,
    /// so a body releases references through `Bound` (`py_obj.into_bound(py)`) instead.
    fn call<'py>(slf: &Bound<'py, PyAny>, args: &Args<'_, 'py>) -> PyResult<Bound<'py, PyAny>>;
}

/// The C function CPython calls: binds the arguments, runs the body, and turns an error
/// or a panic into the Python exception (a Rust panic must not unwind into C).
///
/// # Safety
/// Called by CPython as a `METH_FASTCALL | METH_KEYWORDS` method, with the GIL held.
unsafe extern "C" fn trampoline<M: FastMethod>(
    slf: *mut ffi::PyObject,
    args: *const *mut ffi::PyObject,
    nargs: ffi::Py_ssize_t,
    kwnames: *mut ffi::PyObject,
) -> *mut ffi::PyObject {
    // SAFETY: CPython calls methods with the GIL held, and the token does not outlive the call.
    let py = unsafe { Python::assume_attached() };
    let result = catch_unwind(AssertUnwindSafe(|| -> PyResult<*mut ffi::PyObject> {
        // SAFETY: `slf` is the (non-null) object the method descriptor was called on; the
        // arguments are as CPython passes them to this convention.
        let slf = unsafe { Borrowed::from_ptr(py, slf) };
        let bound = unsafe { M::signature().bind(py, args, nargs, kwnames)? };
        Ok(M::call(&slf, &bound)?.into_ptr())
    }));
    let err = match result {
        Ok(Ok(ptr)) => return ptr,
        Ok(Err(e)) => e,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic from Rust code".into());
            PanicException::new_err(msg)
        }
    };
    err.restore(py);
    std::ptr::null_mut()
}

/// Puts method `name` (implemented by `M`, documented by `doc`, whose first line is the
/// text signature `name($self, ...)\n--\n\n` that `inspect.signature` reads) on `class`:
/// a method descriptor like the ones pyo3 makes, only with the fastcall convention.
pub(crate) fn install<M: FastMethod>(class: &Bound<'_, PyType>, name: &'static str, doc: &str) -> PyResult<()> {
    let py = class.py();
    // CPython keeps a pointer to the definition in the descriptor for the life of the
    // process (an extension module is never unloaded), hence leaked, once per method.
    let name_c = CString::new(name)?.into_raw();
    let doc_c = CString::new(doc)?.into_raw();
    // SAFETY: the same size and ABI (a C function pointer); the flags below tell CPython
    // which signature to call it with, as C extensions do with `(PyCFunction)f`.
    let meth = unsafe {
        std::mem::transmute::<FastWithKeywords, ffi::PyCFunctionWithKeywords>(trampoline::<M> as FastWithKeywords)
    };
    let def = Box::leak(Box::new(ffi::PyMethodDef {
        ml_name: name_c,
        ml_meth: ffi::PyMethodDefPointer { PyCFunctionWithKeywords: meth },
        ml_flags: METH_FASTCALL | ffi::METH_KEYWORDS,
        ml_doc: doc_c,
    }));
    // SAFETY: `class` is a type object, `def` lives for ever; a new reference or null.
    let descr = unsafe { Bound::from_owned_ptr_or_err(py, ffi::PyDescr_NewMethod(class.as_type_ptr(), def))? };
    class.setattr(name, descr)
}
