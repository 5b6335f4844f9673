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

/// `OutOfRange` said "out of the representable range" for every field, also for a dormancy
/// threshold of 1.5, where the range is [0, 1): each message now says what is accepted. The
/// width bounds it states are checked against the closed form of the condition
/// (`1 / (2 w^2)` finite and positive: `w` between `sqrt(1 / (2 MAX))` and `sqrt(MAX / 2)`).
#[test]
fn out_of_range_messages_say_what_is_accepted() {
    fn dorm(f: impl FnOnce(&mut Dormancy<f64>)) -> Result<(), ConfigError> {
        let mut d = Dormancy::default();
        f(&mut d);
        Config::<f64> { dormancy: Some(d), ..Config::paper() }.validate()
    }
    let e = dorm(|d| d.activation_threshold = 1.0).expect_err("1 is outside [0, 1)");
    assert_eq!(e, ConfigError::OutOfRange { field: "dormancy.activation_threshold" });
    assert!(e.to_string().contains("[0, 1)"), "{e}");
    let e = dorm(|d| d.novelty_threshold = 1.5).expect_err("1.5 is outside [0, 1]");
    assert!(e.to_string().contains("[0, 1]"), "{e}");
    assert_eq!(dorm(|d| d.novelty_threshold = 1.0), Ok(()));

    // sqrt(1 / (2 MAX)), without forming 2 MAX (which overflows).
    let lo = std::f64::consts::FRAC_1_SQRT_2 / f64::MAX.sqrt();
    let hi = (f64::MAX / 2.0).sqrt();
    for (w, ok) in [(lo * 1.01, true), (lo * 0.99, false), (hi * 0.99, true), (hi * 1.01, false)] {
        let got = dorm(|d| {
            d.min_width = w;
            d.max_width = w;
        });
        assert_eq!(got.is_ok(), ok, "width {w:e}: {got:?}");
        let mut c = Config::<f64>::paper();
        c.width = w;
        match c.validate() {
            Ok(()) => assert!(ok, "width {w:e}"),
            Err(e) => {
                assert!(!ok, "width {w:e}: {e}");
                let text = e.to_string();
                assert!(text.contains("5e-155") && text.contains("9e153"), "{text}");
            }
        }
    }
    // The stated bounds are the closed-form ones, rounded.
    assert!((5.0e-155..5.5e-155).contains(&lo) && (9.0e153..9.5e153).contains(&hi), "{lo:e} {hi:e}");
    let (lo32, hi32) = ((1.0 / (2.0 * f32::MAX as f64)).sqrt(), (f32::MAX as f64 / 2.0).sqrt());
    assert!((3.5e-20..4.5e-20).contains(&lo32) && (1.0e19..1.5e19).contains(&hi32), "{lo32:e} {hi32:e}");
    for field in ["width", "w_max", "dormancy.min_width"] {
        assert!(!ConfigError::OutOfRange { field }.to_string().contains("representable"), "{field}");
    }
}
