//! Every default a field's doc states is the value the code gives the field: the docs of
//! `Config` and its options' structs (`src/config.rs`) against `Config::default()` through
//! omr-core's own list of fields, and those of `MonitorConfig` (`src/monitor.rs`) against
//! `MonitorConfig::new`. A default is written once, in the code; a doc that quotes it
//! differently fails here, and so does a field whose doc states none.

use omr_core::{Config, FieldValue, MonitorConfig};
use omr_testkit::doc_defaults::{Stated, rust_fields, stated};

/// The dotted-path prefix of each struct's fields in `Config::for_each_field`.
fn prefix(owner: &str) -> &'static str {
    match owner {
        "Config" => "",
        "PdAssist" => "pd.",
        "Divergence" => "divergence.",
        "Dormancy" => "dormancy.",
        other => panic!("config.rs has a struct `{other}` this test does not know: add its path prefix"),
    }
}

#[test]
fn config_docs_state_the_defaults_config_default_has() {
    let docs: Vec<_> = rust_fields(include_str!("../../src/config.rs"))
        .into_iter()
        .map(|f| (format!("{}{}", prefix(&f.owner), f.name), f.doc))
        .collect();
    let mut checked = Vec::new();
    Config::<f64>::default().for_each_field(|path, value| {
        let doc = docs.iter().find(|(p, _)| p == path).map(|(_, d)| d.as_str());
        let doc = doc.unwrap_or_else(|| panic!("no doc for field `{path}` in config.rs"));
        let said = stated(doc).unwrap_or_else(|| panic!("the doc of `{path}` states no default: {doc}"));
        let shown = format!("{value:?}");
        let ok = match (&said, value) {
            (s, FieldValue::Reals(r)) => s.matches(r),
            (Stated::Numbers(n), FieldValue::Seed(s)) => n.as_slice() == [*s as f64],
            (Stated::Numbers(n), FieldValue::Count(c)) => n.as_slice() == [*c as f64],
            (Stated::Flag(b), FieldValue::Flag(v)) => b == v,
            (Stated::Off, FieldValue::Present(on)) => !*on,
            (Stated::Variant(v), FieldValue::Policy(p)) => *v == format!("DtPolicy::{p:?}"),
            _ => false,
        };
        assert!(ok, "`{path}`: its doc says {said:?}, the default is {shown}");
        checked.push(path);
    });
    // Every documented field was one of the list's (none documented twice or left over).
    assert_eq!(checked.len(), docs.len(), "documented: {:?}", docs.iter().map(|(p, _)| p).collect::<Vec<_>>());
    assert!(checked.len() >= 31);
}

#[test]
fn monitor_config_docs_state_the_defaults_new_gives() {
    let c = MonitorConfig::<f64>::new(12.0, 0.5);
    let docs: Vec<_> =
        rust_fields(include_str!("../../src/monitor.rs")).into_iter().filter(|f| f.owner == "MonitorConfig").collect();
    assert!(docs.len() >= 14, "{docs:?}");
    for f in &docs {
        let value: Vec<f64> = match f.name.as_str() {
            "mass" | "inertia" => {
                assert_eq!(stated(&f.doc), Some(Stated::NoDefault), "`{}`: {}", f.name, f.doc);
                continue;
            }
            "wheel_inertia" => vec![c.wheel_inertia],
            "viscous" => c.viscous.iter().copied().collect(),
            "rolling_resistance" => vec![c.rolling_resistance],
            "rolling_speed" => vec![c.rolling_speed],
            "disturbance" => c.disturbance.iter().copied().collect(),
            "disturbance_hold" => vec![c.disturbance_hold],
            "observer_time" => vec![c.observer_time],
            "baseline_time" => vec![c.baseline_time],
            "model_tolerance" => vec![c.model_tolerance],
            "persistence" => vec![c.persistence],
            "slip_speed" => vec![c.slip_speed],
            "probe" => vec![c.probe],
            other => panic!("MonitorConfig has a field `{other}` this test does not know: add it"),
        };
        let said = stated(&f.doc).unwrap_or_else(|| panic!("the doc of `{}` states no default: {}", f.name, f.doc));
        assert!(said.matches(&value), "`{}`: its doc says {said:?}, the default is {value:?}", f.name);
    }
}
