//! Regression (issue 13 item 9): a huge feedback gain (`kd = 1e300`) was accepted, and then
//! every ordinary step was refused for overflow, blaming the input; `min_width > max_width`
//! in the dormancy settings was refused as "out of the representable range" naming only
//! `max_width`. Now [`Config::validate`] (so every host: the CLI, the Python binding, the C
//! API) refuses a gain above [`GAIN_MAX`] naming it, and names both widths.

use omr_core::nalgebra::Vector3;
use omr_core::{Config, ConfigError, Controller, Dormancy, GAIN_MAX, Input, PdAssist};

const K: usize = 13;

#[test]
fn gains_above_the_bound_are_refused_naming_the_field() {
    type Field = fn(&mut Config<f64>) -> &mut Vector3<f64>;
    let fields: [(&str, Field); 4] = [
        ("kd", |c| &mut c.kd),
        ("lam", |c| &mut c.lam),
        ("pd.kp", |c| &mut c.pd.get_or_insert_with(PdAssist::default).kp),
        ("pd.kv", |c| &mut c.pd.get_or_insert_with(PdAssist::default).kv),
    ];
    for (field, get) in fields {
        for axis in 0..3 {
            for v in [1e300, 1e10, GAIN_MAX * (1.0 + f64::EPSILON), f64::MAX] {
                let mut c = Config::<f64>::paper();
                get(&mut c)[axis] = v;
                let e = c.validate().expect_err(field);
                assert_eq!(e, ConfigError::TooLarge { field }, "{field}[{axis}] = {v:e}");
                let text = e.to_string();
                assert!(text.contains(&format!("`{field}`")) && text.contains("1e9"), "{text}");
                assert_eq!(Controller::<f64, K>::new(c).err(), Some(e));
            }
            // At the bound: accepted.
            let mut c = Config::<f64>::paper();
            get(&mut c)[axis] = GAIN_MAX;
            assert_eq!(c.validate(), Ok(()), "{field}[{axis}] = GAIN_MAX");
        }
    }
    // f32 too (1e9 is representable: 1_000_000_000 = 2^9 * 1953125, 1953125 < 2^24).
    let mut c = Config::<f32>::paper();
    c.kd[2] = 2e9;
    assert_eq!(c.validate(), Err(ConfigError::TooLarge { field: "kd" }));
    // gamma has no such bound (a huge adaptation gain only holds the update).
    let mut c = Config::<f64>::paper();
    c.gamma = Vector3::repeat(1e300);
    assert_eq!(c.validate(), Ok(()));
}

/// With both gains at the bound, a step with a large but ordinary error (1e6 m) is computed,
/// not refused: the feedback term is `Kd s` with `s = lambda e` (phi = 0, v = 0, dq_d = 0:
/// `J = I`, `de = 0`, control-law.md eq. 7 and 17), evaluated here independently.
#[test]
fn the_largest_gains_give_an_ordinary_step() {
    let mut cfg = Config::<f64>::paper();
    cfg.kd = Vector3::repeat(GAIN_MAX);
    cfg.lam = Vector3::repeat(GAIN_MAX);
    cfg.pd = None;
    cfg.dormancy = None;
    let mut ctrl = Controller::<f64, K>::new(cfg).expect("the bound is accepted");
    let mut inp = Input::<f64>::zeros();
    let e = 1e6;
    inp.q_d[0] = e;
    let out = ctrl.step(&inp, 1e-3);
    assert!(!out.faults.is_rejected(), "{:?}", out.faults);
    assert!(out.tau.iter().all(|x| x.is_finite()), "{:?}", out.tau);
    let want = GAIN_MAX * GAIN_MAX * e;
    assert!((out.feedback[0] - want).abs() <= 1e-12 * want, "{:e} vs {want:e}", out.feedback[0]);
    assert_eq!((out.feedback[1], out.feedback[2]), (0.0, 0.0));
}

#[test]
fn min_width_above_max_width_names_both() {
    let mut cfg = Config::<f64>::paper();
    cfg.dormancy = Some(Dormancy { min_width: 2.0, max_width: 1.0, ..Dormancy::default() });
    let e = cfg.validate().expect_err("min above max");
    assert_eq!(e, ConfigError::AboveOther { field: "dormancy.min_width", other: "dormancy.max_width" });
    assert_eq!(e.field(), "dormancy.min_width");
    let text = e.to_string();
    assert!(text.contains("`dormancy.min_width`") && text.contains("`dormancy.max_width`"), "{text}");
    assert!(!text.contains("representable"), "{text}");
    cfg.dormancy = Some(Dormancy { min_width: 1.0, max_width: 1.0, ..Dormancy::default() });
    assert_eq!(cfg.validate(), Ok(()));
}
