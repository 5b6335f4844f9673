//! [`Config`]'s fields, listed once: their dotted paths, in declaration order, each with a
//! view of its value ([`Config::try_for_each_field_mut`]), and the conversion to another
//! scalar type ([`Config::cast`]). What enumerates a configuration outside omr-core goes
//! through these: omr-sim's scenario overrides, omr-py's `Controller.config` and its saved
//! format. [`Config::try_for_each_field_mut`] destructures `Config` without `..`, so a new
//! field does not compile until it is listed there.

use core::convert::Infallible;
use core::slice;

use super::{Config, Divergence, Dormancy, DtPolicy, PdAssist};
use crate::Real;

/// A view of one field's value, as [`Config::try_for_each_field_mut`] hands it out.
///
/// Exhaustive on purpose: a field of a new kind is a breaking change, so every reader of the
/// configuration (a saved format, a binding) must say what it does with it before it compiles.
#[derive(Debug)]
pub enum FieldValue<'a, T> {
    /// Reals: one (a scalar such as `zeta`), three (a per-axis gain such as `kd`) or twelve
    /// (`input_scale`).
    Reals(&'a mut [T]),
    /// A count (`dormancy.wake_checks`).
    Count(&'a mut usize),
    /// The seed of the centers' generator (`seed`).
    Seed(&'a mut u64),
    /// On or off (`leak_to_prior`).
    Flag(&'a mut bool),
    /// Whether an option (`pd`, `divergence`, `dormancy`) is on; its fields follow, their
    /// paths prefixed with its own (`pd.kp`).
    Present(&'a mut bool),
    /// [`Config::dt_policy`].
    Policy(&'a mut DtPolicy),
}

fn one<T>(x: &mut T) -> &mut [T] {
    slice::from_mut(x)
}

impl<T: Real> Config<T> {
    /// Calls `f` with every field's dotted path and a view of its value, in declaration
    /// order, stopping at the first error (which it returns).
    ///
    /// The paths are those [`ConfigError`](crate::ConfigError) names: `kd`, `lam`, `gamma`,
    /// `zeta`, `eps_n`, `d_b`, `boundary_layer`, `w_max`, `input_scale`, `width`,
    /// `center_range`, `seed`, `dt_max`, `dt_policy`, `leak_to_prior`, then for each option
    /// its presence (`pd`, a [`FieldValue::Present`]) followed by its fields (`pd.kp`, `pd.kv`,
    /// `pd.fade`; `divergence`, `divergence.s_bound`, `divergence.window`; `dormancy`,
    /// `dormancy.activation_threshold`, ..., `dormancy.max_width`). An absent option's
    /// fields are shown with their defaults; writing them changes nothing unless its flag
    /// is (or is set) on, and setting the flag on starts it from those defaults.
    ///
    /// Nothing is validated: call [`Config::validate`] after writing. On an error the
    /// fields already visited keep what `f` wrote (work on a copy to keep the original).
    pub fn try_for_each_field_mut<E>(
        &mut self,
        mut f: impl FnMut(&'static str, FieldValue<'_, T>) -> Result<(), E>,
    ) -> Result<(), E> {
        use FieldValue::{Count, Flag, Policy, Present, Reals, Seed};
        let Config {
            kd,
            lam,
            gamma,
            zeta,
            eps_n,
            d_b,
            boundary_layer,
            w_max,
            input_scale,
            width,
            center_range,
            seed,
            dt_max,
            dt_policy,
            leak_to_prior,
            pd,
            divergence,
            dormancy,
        } = self;
        f("kd", Reals(kd.as_mut_slice()))?;
        f("lam", Reals(lam.as_mut_slice()))?;
        f("gamma", Reals(gamma.as_mut_slice()))?;
        f("zeta", Reals(one(zeta)))?;
        f("eps_n", Reals(one(eps_n)))?;
        f("d_b", Reals(one(d_b)))?;
        f("boundary_layer", Reals(one(boundary_layer)))?;
        f("w_max", Reals(one(w_max)))?;
        f("input_scale", Reals(input_scale.as_mut_slice()))?;
        f("width", Reals(one(width)))?;
        f("center_range", Reals(one(center_range)))?;
        f("seed", Seed(seed))?;
        f("dt_max", Reals(one(dt_max)))?;
        f("dt_policy", Policy(dt_policy))?;
        f("leak_to_prior", Flag(leak_to_prior))?;

        let (mut on, mut p) = (pd.is_some(), pd.unwrap_or_default());
        f("pd", Present(&mut on))?;
        let PdAssist { kp, kv, fade } = &mut p;
        f("pd.kp", Reals(kp.as_mut_slice()))?;
        f("pd.kv", Reals(kv.as_mut_slice()))?;
        f("pd.fade", Reals(one(fade)))?;
        *pd = on.then_some(p);

        let (mut on, mut d) = (divergence.is_some(), divergence.unwrap_or_default());
        f("divergence", Present(&mut on))?;
        let Divergence { s_bound, window } = &mut d;
        f("divergence.s_bound", Reals(one(s_bound)))?;
        f("divergence.window", Reals(one(window)))?;
        *divergence = on.then_some(d);

        let (mut on, mut d) = (dormancy.is_some(), dormancy.unwrap_or_default());
        f("dormancy", Present(&mut on))?;
        let Dormancy {
            activation_threshold,
            sleep_after,
            wake_checks,
            novelty_threshold,
            s_floor,
            width_factor,
            min_width,
            max_width,
        } = &mut d;
        f("dormancy.activation_threshold", Reals(one(activation_threshold)))?;
        f("dormancy.sleep_after", Reals(one(sleep_after)))?;
        f("dormancy.wake_checks", Count(wake_checks))?;
        f("dormancy.novelty_threshold", Reals(one(novelty_threshold)))?;
        f("dormancy.s_floor", Reals(one(s_floor)))?;
        f("dormancy.width_factor", Reals(one(width_factor)))?;
        f("dormancy.min_width", Reals(one(min_width)))?;
        f("dormancy.max_width", Reals(one(max_width)))?;
        *dormancy = on.then_some(d);
        Ok(())
    }

    /// Calls `f` with every field's path and value, in the order of
    /// [`Config::try_for_each_field_mut`]; the views are of a copy, so writes through them
    /// are discarded.
    pub fn for_each_field(&self, mut f: impl FnMut(&'static str, FieldValue<'_, T>)) {
        let mut copy = *self;
        let _ = copy.try_for_each_field_mut::<Infallible>(|path, value| {
            f(path, value);
            Ok(())
        });
    }

    /// The same configuration in another scalar type: each real through `f64` (from `f64`
    /// to `f32` it rounds once to nearest; widening is exact), every other field as it is.
    /// Field by field through [`Config::try_for_each_field_mut`], so it needs no list of its
    /// own.
    pub fn cast<U: Real>(&self) -> Config<U> {
        let mut out = Config::<U>::paper();
        let mut i = 0;
        let _ = out.try_for_each_field_mut::<Infallible>(|_, mut dst| {
            // The `i`-th field of `self`: the same field, both lists being in the same order.
            let mut j = 0;
            self.for_each_field(|_, src| {
                if j == i {
                    copy(src, &mut dst);
                }
                j += 1;
            });
            i += 1;
            Ok(())
        });
        out
    }
}

/// Writes `src` into `dst` (the same field of two scalar types).
fn copy<T: Real, U: Real>(src: FieldValue<'_, T>, dst: &mut FieldValue<'_, U>) {
    use FieldValue::{Count, Flag, Policy, Present, Reals, Seed};
    match (src, dst) {
        (Reals(a), Reals(b)) => b.iter_mut().zip(a.iter()).for_each(|(y, x)| *y = U::of(x.to_f64())),
        (Count(a), Count(b)) => **b = *a,
        (Seed(a), Seed(b)) => **b = *a,
        (Flag(a), Flag(b)) | (Present(a), Present(b)) => **b = *a,
        (Policy(a), Policy(b)) => **b = *a,
        _ => {}
    }
}
