//! The scalar arguments of the whole API, by Python name: `#[pyo3(from_py_with =
//! crate::convert::arg::dt)]` reads a `dt` by the rules of `src/convert` ([`real`],
//! [`whole`]) and names `dt` in every refusal.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyByteArray, PyBytes, PyString};

use crate::convert::{real, type_error, type_name, whole};

/// A scalar argument read by the rules of `src/convert` ([`real`], [`whole`]), naming the
/// argument in every refusal.
pub(crate) trait Arg: Sized {
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self>;
}

impl Arg for f64 {
    #[inline]
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        real(o, name)
    }
}

impl Arg for usize {
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        whole(o, name, "a non-negative")
    }
}

impl Arg for u32 {
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        whole(o, name, "a non-negative 32-bit")
    }
}

impl Arg for u64 {
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        whole(o, name, "a non-negative 64-bit")
    }
}

impl Arg for bool {
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        o.cast::<PyBool>()
            .map(|b| b.is_true())
            .map_err(|_| type_error(name, format!("expected a bool, got {}", type_name(o))))
    }
}

impl Arg for String {
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        let s = o.cast::<PyString>().map_err(|_| type_error(name, format!("expected a str, got {}", type_name(o))))?;
        Ok(s.to_cow()?.into_owned())
    }
}

impl Arg for Vec<u8> {
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        if let Ok(b) = o.cast::<PyBytes>() {
            return Ok(b.as_bytes().to_vec());
        }
        if let Ok(b) = o.cast::<PyByteArray>() {
            return Ok(b.to_vec());
        }
        Err(type_error(name, format!("expected bytes or bytearray, got {}", type_name(o))))
    }
}

impl<T: Arg> Arg for Option<T> {
    fn read(o: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        if o.is_none() { Ok(None) } else { T::read(o, name).map(Some) }
    }
}

/// `seeds=`: a sequence of non-negative 64-bit ints (not a str or bytes), each read like a
/// seed; a refusal names `seeds` (and the entry: `seeds[2]`).
pub(crate) fn seeds(o: &Bound<'_, PyAny>) -> PyResult<Vec<u64>> {
    if o.is_instance_of::<PyString>() || o.is_instance_of::<PyBytes>() || o.is_instance_of::<PyByteArray>() {
        return Err(type_error("seeds", format!("expected a sequence of ints, got {}", type_name(o))));
    }
    let items =
        o.try_iter().map_err(|_| type_error("seeds", format!("expected a sequence of ints, got {}", type_name(o))))?;
    items.enumerate().map(|(i, x)| u64::read(&x?, &format!("seeds[{i}]"))).collect()
}

/// Per-argument extractors for scalars (`#[pyo3(from_py_with = crate::convert::arg::dt)]`):
/// pyo3 0.30 puts the argument's name only in an exception note, so a wrong type would not
/// name it. `named_args! { T => a, b = "name"; ... }` makes `arg::a` reading a `T` by
/// [`Arg`] and naming `a` (or `"name"`) in the error.
macro_rules! named_args {
    ($($t:ty => $($f:ident $(= $name:literal)?),+;)*) => { $( named_args!(@group $t; $($f $(= $name)?),+); )* };
    (@group $t:ty; $($f:ident $(= $name:literal)?),+) => { $(
        #[inline]
        pub(crate) fn $f(o: &Bound<'_, PyAny>) -> PyResult<$t> {
            <$t as Arg>::read(o, named_args!(@name $f $($name)?))
        }
    )+ };
    (@name $f:ident $name:literal) => { $name };
    (@name $f:ident) => { stringify!($f) };
}

named_args! {
    f64 => dt, t, zeta, eps_n, d_b, boundary_layer, w_max, center_range, width, ridge, learning_rate,
        target_error, sample_rate, position_weight, heading_weight, effort_weight, max_position_error;
    Option<f64> => fade, activation_threshold, sleep_after, novelty_threshold, s_floor, width_factor,
        min_width, max_width, duration, control_rate;
    usize => neurons, kmeans_iterations, max_epochs, num_envs, index;
    u32 => render_width = "width", render_height = "height";
    Option<usize> => wake_checks;
    u64 => seed;
    Option<u64> => opt_seed = "seed";
    bool => friction, wheel_speeds, record_path;
    String => dtype, centers, name, text;
    Option<String> => preset, opt_controller = "controller";
    Vec<u8> => data;
}
