//! The one place where the Python side meets omr-core's generic types: a controller of
//! any supported `(scalar, K)` behind an object-safe trait, with every value crossing it
//! as f64. omr-core does all the work; this is conversions and dispatch only.

use std::fmt::Debug;

use omr_core::fit::{FitError, FitOptions, FitReport, fit_with, scratch_len};
use omr_core::nalgebra::{SMatrix, SVector, Vector3};
use omr_core::network::{INPUTS, Network, NetworkError};
use omr_core::{Config, ConfigError, Faults, Input, Output, PersistError, Real};
use omr_sim::controllers::{Command, core_input};
use omr_sim::{Measurement, ReferenceSample};

/// Neuron counts compiled in (const generics: each is its own monomorphized controller).
pub(crate) const NEURONS: [usize; 5] = [25, 50, 100, 200, 400];

/// The scalar type of a controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Dtype {
    F64,
    F32,
}

impl Dtype {
    pub(crate) fn parse(s: &str) -> Option<Self> {
        match s {
            "float64" => Some(Self::F64),
            "float32" => Some(Self::F32),
            _ => None,
        }
    }

    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::F64 => "float64",
            Self::F32 => "float32",
        }
    }

    pub(crate) fn bytes(self) -> u8 {
        match self {
            Self::F64 => 8,
            Self::F32 => 4,
        }
    }
}

/// A controller of any supported scalar and size; every value in and out is f64
/// (row-major matrices).
pub(crate) trait AnyController: Send + Sync + Debug {
    fn neurons(&self) -> usize;
    fn dtype(&self) -> Dtype;
    fn config(&self) -> Config<f64>;
    fn step(&mut self, input: &Input<f64>, dt: f64) -> Out;
    /// A step inside omr-sim's runner.
    fn sim_step(&mut self, meas: &Measurement, r: &ReferenceSample, dt: f64) -> Command;
    fn centers(&self) -> Vec<f64>;
    fn widths(&self) -> Vec<f64>;
    fn weights(&self) -> Vec<f64>;
    fn phi(&self) -> Vec<f64>;
    fn set_centers(&mut self, rows: &[f64]) -> Result<(), NetworkError>;
    fn set_widths(&mut self, w: &[f64]) -> Result<(), NetworkError>;
    fn set_weights(&mut self, rows: &[f64]) -> Result<(), NetworkError>;
    fn awake(&self) -> usize;
    /// `||W||_F` as the controller holds it (omr-core's `weight_norm`, what a step reports).
    fn weight_norm(&self) -> f64;
    fn elapsed(&self) -> f64;
    fn reset(&mut self);
    fn save(&self) -> Vec<u8>;
    fn load(&mut self, b: &[u8]) -> Result<(), PersistError>;
    fn clone_box(&self) -> Box<dyn AnyController>;
}

/// An offline-fitted network of any supported scalar and size.
pub(crate) trait AnyNetwork: Send + Sync + Debug {
    fn neurons(&self) -> usize;
    fn dtype(&self) -> Dtype;
    fn centers(&self) -> Vec<f64>;
    fn widths(&self) -> Vec<f64>;
    fn weights(&self) -> Vec<f64>;
    /// A controller whose prior (NN-A) and starting online network (NN-B) are this one.
    fn controller(&self, config: &Config<f64>) -> Result<Box<dyn AnyController>, ConfigError>;
}

pub(crate) fn v3<T: Real>(v: &Vector3<T>) -> [f64; 3] {
    [v.x.to_f64(), v.y.to_f64(), v.z.to_f64()]
}

fn vec3_of<T: Real, U: Real>(v: &Vector3<T>) -> Vector3<U> {
    v.map(|x| U::of(x.to_f64()))
}

/// One step's output in f64 (omr-core's `Output` is `non_exhaustive`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Out {
    pub tau: [f64; 3],
    pub network: [f64; 3],
    pub feedback: [f64; 3],
    pub robust: [f64; 3],
    pub pd: [f64; 3],
    pub e: [f64; 3],
    pub de: [f64; 3],
    pub s: [f64; 3],
    pub s_b: [f64; 3],
    pub w_norm: f64,
    pub dt_used: f64,
    pub awake: usize,
    pub faults: Faults,
}

fn widen<T: Real>(o: &Output<T>) -> Out {
    Out {
        tau: v3(&o.tau),
        network: v3(&o.network),
        feedback: v3(&o.feedback),
        robust: v3(&o.robust),
        pd: v3(&o.pd),
        e: v3(&o.e),
        de: v3(&o.de),
        s: v3(&o.s),
        s_b: v3(&o.s_b),
        w_norm: o.w_norm.to_f64(),
        dt_used: o.dt_used.to_f64(),
        awake: o.awake,
        faults: o.faults,
    }
}

fn dtype_of<T: Real>() -> Dtype {
    if T::BYTES == 4 { Dtype::F32 } else { Dtype::F64 }
}

/// Row-major f64 copy of a column-major nalgebra matrix.
fn rows<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>) -> Vec<f64> {
    // The transpose's column-major order is `m`'s row-major order.
    m.transpose().iter().map(|x| x.to_f64()).collect()
}

fn from_rows<T: Real, const R: usize, const C: usize>(d: &[f64]) -> SMatrix<T, R, C> {
    SMatrix::from_fn(|i, j| T::of(d.get(i * C + j).copied().unwrap_or(f64::NAN)))
}

/// omr-core reports the column-major index of a bad entry; Python users index rows.
pub(crate) fn row_major_index(e: NetworkError, k: usize) -> NetworkError {
    match e {
        NetworkError::NotFinite { what, index } => {
            let cols = if what == "weights" { 3 } else { INPUTS };
            NetworkError::NotFinite { what, index: (index % k) * cols + index / k }
        }
        other => other,
    }
}

impl<T: Real, const K: usize> AnyController for omr_core::Controller<T, K>
where
    omr_core::Controller<T, K>: Send + Sync,
{
    fn neurons(&self) -> usize {
        K
    }
    fn dtype(&self) -> Dtype {
        dtype_of::<T>()
    }
    fn config(&self) -> Config<f64> {
        omr_core::Controller::config(self).cast()
    }
    fn sim_step(&mut self, meas: &Measurement, r: &ReferenceSample, dt: f64) -> Command {
        Command::from_output(&omr_core::Controller::step(self, &core_input::<T>(meas, r), T::of(dt)))
    }
    fn step(&mut self, i: &Input<f64>, dt: f64) -> Out {
        let input = Input {
            q: vec3_of(&i.q),
            v: vec3_of(&i.v),
            q_d: vec3_of(&i.q_d),
            dq_d: vec3_of(&i.dq_d),
            ddq_d: vec3_of(&i.ddq_d),
        };
        widen(&omr_core::Controller::step(self, &input, T::of(dt)))
    }
    fn centers(&self) -> Vec<f64> {
        rows(omr_core::Controller::centers(self))
    }
    fn widths(&self) -> Vec<f64> {
        omr_core::Controller::widths(self).iter().map(|x| x.to_f64()).collect()
    }
    fn weights(&self) -> Vec<f64> {
        rows(omr_core::Controller::weights(self))
    }
    fn phi(&self) -> Vec<f64> {
        omr_core::Controller::phi(self).iter().map(|x| x.to_f64()).collect()
    }
    fn set_centers(&mut self, d: &[f64]) -> Result<(), NetworkError> {
        omr_core::Controller::set_centers(self, &from_rows(d)).map_err(|e| row_major_index(e, K))
    }
    fn set_widths(&mut self, d: &[f64]) -> Result<(), NetworkError> {
        let w = SVector::<T, K>::from_fn(|i, _| T::of(d.get(i).copied().unwrap_or(f64::NAN)));
        omr_core::Controller::set_widths(self, &w)
    }
    fn set_weights(&mut self, d: &[f64]) -> Result<(), NetworkError> {
        omr_core::Controller::set_weights(self, &from_rows(d)).map_err(|e| row_major_index(e, K))
    }
    fn awake(&self) -> usize {
        omr_core::Controller::awake(self)
    }
    fn weight_norm(&self) -> f64 {
        omr_core::Controller::weight_norm(self).to_f64()
    }
    fn elapsed(&self) -> f64 {
        omr_core::Controller::elapsed(self).to_f64()
    }
    fn reset(&mut self) {
        omr_core::Controller::reset(self)
    }
    fn save(&self) -> Vec<u8> {
        let mut buf = vec![0u8; Self::STATE_BYTES];
        // The buffer has exactly STATE_BYTES, the only thing `save` can refuse.
        let n = omr_core::Controller::save(self, &mut buf).unwrap_or(0);
        buf.truncate(n);
        buf
    }
    fn load(&mut self, b: &[u8]) -> Result<(), PersistError> {
        omr_core::Controller::load(self, b)
    }
    fn clone_box(&self) -> Box<dyn AnyController> {
        Box::new(self.clone())
    }
}

impl<T: Real, const K: usize> AnyNetwork for Network<T, K>
where
    Network<T, K>: Send + Sync,
    omr_core::Controller<T, K>: Send + Sync,
{
    fn neurons(&self) -> usize {
        K
    }
    fn dtype(&self) -> Dtype {
        dtype_of::<T>()
    }
    fn centers(&self) -> Vec<f64> {
        rows(Network::centers(self))
    }
    fn widths(&self) -> Vec<f64> {
        Network::widths(self).iter().map(|x| x.to_f64()).collect()
    }
    fn weights(&self) -> Vec<f64> {
        rows(Network::weights(self))
    }
    fn controller(&self, config: &Config<f64>) -> Result<Box<dyn AnyController>, ConfigError> {
        let c = omr_core::Controller::<T, K>::from_prior(config.cast(), self.clone())?;
        Ok(Box::new(c))
    }
}

/// Calls `$body` with `$K` bound to the const neuron count and `$T` to the scalar type
/// matching `($dtype, $k)`; `None` for an unsupported count.
macro_rules! dispatch {
    ($dtype:expr, $k:expr, |$T:ident, $K:ident| $body:expr) => {{
        macro_rules! arm {
            ($t:ty, $n:literal) => {{
                type $T = $t;
                const $K: usize = $n;
                Some($body)
            }};
        }
        match ($dtype, $k) {
            (Dtype::F64, 25) => arm!(f64, 25),
            (Dtype::F64, 50) => arm!(f64, 50),
            (Dtype::F64, 100) => arm!(f64, 100),
            (Dtype::F64, 200) => arm!(f64, 200),
            (Dtype::F64, 400) => arm!(f64, 400),
            (Dtype::F32, 25) => arm!(f32, 25),
            (Dtype::F32, 50) => arm!(f32, 50),
            (Dtype::F32, 100) => arm!(f32, 100),
            (Dtype::F32, 200) => arm!(f32, 200),
            (Dtype::F32, 400) => arm!(f32, 400),
            _ => None,
        }
    }};
}

/// A new controller (`None` for an unsupported neuron count).
pub(crate) fn new_controller(
    dtype: Dtype,
    k: usize,
    config: &Config<f64>,
) -> Option<Result<Box<dyn AnyController>, ConfigError>> {
    dispatch!(dtype, k, |T, K| omr_core::Controller::<T, K>::new(config.cast())
        .map(|c| Box::new(c) as Box<dyn AnyController>))
}

/// A fitted network and the fit's report.
pub(crate) type Fitted = (Box<dyn AnyNetwork>, FitReport<f64>);

/// Fits a network to the samples with omr-core's offline fit (`None`: unsupported count).
/// `errors` receives the normalized error of every epoch (0: the least-squares fit);
/// `keep_going` is asked between iterations (omr-core's `fit_with`; false: interrupted).
pub(crate) fn fit_network(
    dtype: Dtype,
    k: usize,
    x: &[[f64; INPUTS]],
    tau: &[[f64; 3]],
    opts: &FitOptions<f64>,
    errors: &mut Vec<f64>,
    keep_going: &mut dyn FnMut() -> bool,
) -> Option<Result<Fitted, FitError>> {
    dispatch!(dtype, k, |T, K| fit_as::<T, K>(x, tau, opts, errors, keep_going))
}

fn fit_as<T: Real, const K: usize>(
    x: &[[f64; INPUTS]],
    tau: &[[f64; 3]],
    opts: &FitOptions<f64>,
    errors: &mut Vec<f64>,
    keep_going: &mut dyn FnMut() -> bool,
) -> Result<Fitted, FitError>
where
    Network<T, K>: Send + Sync,
    omr_core::Controller<T, K>: Send + Sync,
{
    let xs: Vec<[T; INPUTS]> = x.iter().map(|r| r.map(T::of)).collect();
    let ts: Vec<[T; 3]> = tau.iter().map(|r| r.map(T::of)).collect();
    let o = FitOptions::<T> {
        centers: match opts.centers {
            omr_core::fit::CenterInit::Random { seed, range } => {
                omr_core::fit::CenterInit::Random { seed, range: T::of(range) }
            }
            omr_core::fit::CenterInit::KMeansPlusPlus { seed, iterations } => {
                omr_core::fit::CenterInit::KMeansPlusPlus { seed, iterations }
            }
        },
        widths: match opts.widths {
            omr_core::fit::WidthInit::Fixed(w) => omr_core::fit::WidthInit::Fixed(T::of(w)),
            omr_core::fit::WidthInit::NearestCenter { factor } => {
                omr_core::fit::WidthInit::NearestCenter { factor: T::of(factor) }
            }
        },
        input_scale: opts.input_scale.map(T::of),
        ridge: T::of(opts.ridge),
        learning_rate: T::of(opts.learning_rate),
        max_epochs: opts.max_epochs,
        target_error: T::of(opts.target_error),
    };
    let mut scratch = vec![T::zero(); scratch_len(K)];
    let (net, r) = fit_with::<T, K>(&xs, &ts, &o, &mut scratch, |_, e| errors.push(e.to_f64()), keep_going)?;
    let report = FitReport {
        least_squares_error: r.least_squares_error.to_f64(),
        final_error: r.final_error.to_f64(),
        epochs: r.epochs,
        converged: r.converged,
    };
    Ok((Box::new(net), report))
}
