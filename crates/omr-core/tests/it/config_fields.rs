//! `Config::try_for_each_field_mut`, the one list of the configuration's fields: every path
//! reaches the field it names (checked through `validate`, which names fields on its own),
//! options switch on and off through their flags, and `cast` keeps every value.

use omr_core::{Config, ConfigError, Dormancy, DtPolicy, FieldValue, PdAssist, Real};

/// The struct's fields in declaration order, written from `config.rs` (the order omr-py's
/// saved format depends on), with the number of reals each holds (0: not a real).
const EXPECTED: [(&str, usize); 31] = [
    ("kd", 3),
    ("lam", 3),
    ("gamma", 3),
    ("zeta", 1),
    ("eps_n", 1),
    ("d_b", 1),
    ("boundary_layer", 1),
    ("w_max", 1),
    ("input_scale", 12),
    ("width", 1),
    ("center_range", 1),
    ("seed", 0),
    ("dt_max", 1),
    ("dt_policy", 0),
    ("leak_to_prior", 0),
    ("pd", 0),
    ("pd.kp", 3),
    ("pd.kv", 3),
    ("pd.fade", 1),
    ("divergence", 0),
    ("divergence.s_bound", 1),
    ("divergence.window", 1),
    ("dormancy", 0),
    ("dormancy.activation_threshold", 1),
    ("dormancy.sleep_after", 1),
    ("dormancy.wake_checks", 0),
    ("dormancy.novelty_threshold", 1),
    ("dormancy.s_floor", 1),
    ("dormancy.width_factor", 1),
    ("dormancy.min_width", 1),
    ("dormancy.max_width", 1),
];

fn visited<T: Real>(c: &Config<T>) -> Vec<(&'static str, usize)> {
    let mut v = Vec::new();
    c.for_each_field(|path, value| {
        let n = match value {
            FieldValue::Reals(r) => r.len(),
            _ => 0,
        };
        v.push((path, n));
    });
    v
}

#[test]
fn every_field_once_in_declaration_order() {
    assert_eq!(visited(&Config::<f64>::paper()), EXPECTED);
    assert_eq!(visited(&Config::<f32>::improved()), EXPECTED);
}

/// NaN written through a path makes `validate` name that same path: the path and the
/// field it reaches agree, for every real of the configuration.
fn nan_is_reported_under_its_path<T: Real>() {
    let mut paths = Vec::new();
    Config::<T>::improved().for_each_field(|p, v| {
        if let FieldValue::Reals(r) = v {
            paths.push((p, r.len()));
        }
    });
    for (path, n) in paths {
        for k in 0..n {
            let mut c = Config::<T>::improved();
            c.try_for_each_field_mut::<()>(|p, v| {
                if let (true, FieldValue::Reals(r)) = (p == path, v) {
                    r[k] = T::of(f64::NAN);
                }
                Ok(())
            })
            .unwrap();
            assert_eq!(c.validate(), Err(ConfigError::NotFinite { field: path }), "{path}[{k}]");
        }
    }
}

#[test]
fn paths_reach_their_fields_f64() {
    nan_is_reported_under_its_path::<f64>();
}

#[test]
fn paths_reach_their_fields_f32() {
    nan_is_reported_under_its_path::<f32>();
}

fn set(c: &mut Config<f64>, path: &str, mut w: impl FnMut(FieldValue<'_, f64>)) {
    let mut hit = 0;
    c.try_for_each_field_mut::<()>(|p, v| {
        if p == path {
            hit += 1;
            w(v);
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(hit, 1, "{path}");
}

#[test]
fn flags_switch_options_and_other_kinds_are_written() {
    let mut c = Config::<f64>::improved();
    set(&mut c, "pd", |v| match v {
        FieldValue::Present(b) => *b = false,
        _ => panic!("pd is a flag"),
    });
    assert_eq!(c.pd, None);
    assert_eq!(c.dormancy, Some(Dormancy::default()), "the other options stay");

    // An absent option's fields are written to nothing...
    let mut c = Config::<f64>::paper();
    set(&mut c, "pd.fade", |v| match v {
        FieldValue::Reals(r) => r[0] = 3.0,
        _ => panic!(),
    });
    assert_eq!(c, Config::paper());
    // ...and a flag switched on starts from the defaults, then takes its fields.
    c.try_for_each_field_mut::<()>(|p, v| {
        match (p, v) {
            ("pd", FieldValue::Present(b)) => *b = true,
            ("pd.fade", FieldValue::Reals(r)) => r[0] = 3.0,
            ("dormancy", FieldValue::Present(b)) => *b = true,
            ("dormancy.wake_checks", FieldValue::Count(n)) => *n = 7,
            ("seed", FieldValue::Seed(s)) => *s = u64::MAX,
            ("dt_policy", FieldValue::Policy(x)) => *x = DtPolicy::Refuse,
            ("leak_to_prior", FieldValue::Flag(b)) => *b = true,
            _ => {}
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(c.pd, Some(PdAssist { fade: 3.0, ..PdAssist::default() }));
    assert_eq!(c.dormancy, Some(Dormancy { wake_checks: 7, ..Dormancy::default() }));
    assert_eq!((c.seed, c.dt_policy, c.leak_to_prior), (u64::MAX, DtPolicy::Refuse, true));
    assert_eq!(c.divergence, None);
}

#[test]
fn an_error_stops_the_visit() {
    let mut c = Config::<f64>::paper();
    let mut seen = 0;
    let r = c.try_for_each_field_mut(|p, _| {
        seen += 1;
        if p == "width" { Err(p) } else { Ok(()) }
    });
    assert_eq!((r, seen), (Err("width"), 10));
}

#[test]
fn cast_keeps_every_value() {
    // Values exact in f32, one per real, so f64 -> f32 -> f64 must give them back.
    let mut c = Config::<f64>::improved();
    let mut x = 0.0;
    c.try_for_each_field_mut::<()>(|_, v| {
        match v {
            FieldValue::Reals(r) => r.iter_mut().for_each(|e| {
                x += 0.25;
                *e = x;
            }),
            FieldValue::Seed(s) => *s = 0xdead_beef_cafe_f00d,
            FieldValue::Count(n) => *n = 9,
            _ => {}
        }
        Ok(())
    })
    .unwrap();
    let back: Config<f64> = c.cast::<f32>().cast();
    assert_eq!(back, c);
    assert_eq!(Config::<f64>::paper().cast::<f32>(), Config::<f32>::paper());
    assert_eq!(Config::<f32>::improved().cast::<f64>().cast::<f32>(), Config::<f32>::improved());
}
