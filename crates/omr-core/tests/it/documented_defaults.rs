//! Every default a field's doc states is the value the code gives the field: the docs of
//! `Config` and its options' structs (`src/config.rs`) against `Config::default()` through
//! omr-core's own list of fields, and those of `MonitorConfig` (`src/monitor.rs`) against
//! `MonitorConfig::new`. A default is written once, in the code; a doc that quotes it
//! differently fails here, and so does a field whose doc states none.

use omr_core::{Config, FieldValue, MonitorConfig};
use omr_testkit::doc_defaults::{Stated, monitor_config_values, rust_fields, stated};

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
    let values = monitor_config_values(&MonitorConfig::<f64>::new(12.0, 0.5));
    let docs: Vec<_> =
        rust_fields(include_str!("../../src/monitor.rs")).into_iter().filter(|f| f.owner == "MonitorConfig").collect();
    assert_eq!(
        docs.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
        values.iter().map(|(n, _)| *n).collect::<Vec<_>>(),
        "the documented fields are not MonitorConfig's"
    );
    for (f, (_, value)) in docs.iter().zip(&values) {
        let said = stated(&f.doc).unwrap_or_else(|| panic!("the doc of `{}` states no default: {}", f.name, f.doc));
        match f.name.as_str() {
            // The arguments of `new`.
            "mass" | "inertia" => assert_eq!(said, Stated::NoDefault, "`{}`: {}", f.name, f.doc),
            _ => assert!(said.matches(value), "`{}`: its doc says {said:?}, the default is {value:?}", f.name),
        }
    }
}
