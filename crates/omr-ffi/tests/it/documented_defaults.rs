//! The header's docs state the defaults omr-core has: every "Default `X`" of a field of the
//! C config structs (`omr_config_*`, `omr_pd_*`, `omr_divergence_*`, `omr_dormancy_*`) and
//! of `omr_monitor_config_*` in `include/omr.h` is the value of `Config::default()` (through
//! omr-core's list of fields) or of `MonitorConfig::new`. omr-core's own docs are held to
//! the same values by its `documented_defaults` test, so a default is written in one place.

use std::collections::BTreeSet;

use omr_core::{Config, FieldValue, MonitorConfig};
use omr_testkit::doc_defaults::{Stated, c_fields, monitor_config_values, stated};

#[test]
fn header_docs_state_omr_cores_defaults() {
    let mut config: Vec<(String, Vec<f64>)> = Vec::new();
    Config::<f64>::default().for_each_field(|path, v| match v {
        FieldValue::Reals(r) => config.push((path.to_owned(), r.to_vec())),
        FieldValue::Seed(s) => config.push((path.to_owned(), vec![*s as f64])),
        FieldValue::Count(n) => config.push((path.to_owned(), vec![*n as f64])),
        _ => {}
    });
    let monitor = monitor_config_values(&MonitorConfig::<f64>::new(12.0, 0.5));
    let header = include_str!("../../include/omr.h");
    let mut seen: BTreeSet<(String, String)> = BTreeSet::new();
    for f in c_fields(header) {
        let (scalar, path, value) = if let Some(s) = f.owner.strip_prefix("omr_monitor_config_") {
            let Some((_, v)) = monitor.iter().find(|(n, _)| *n == f.name) else { continue };
            (s, f.name.clone(), v.clone())
        } else {
            let (prefix, s) = if let Some(s) = f.owner.strip_prefix("omr_config_") {
                ("", s)
            } else if let Some(s) = f.owner.strip_prefix("omr_pd_") {
                ("pd.", s)
            } else if let Some(s) = f.owner.strip_prefix("omr_divergence_") {
                ("divergence.", s)
            } else if let Some(s) = f.owner.strip_prefix("omr_dormancy_") {
                ("dormancy.", s)
            } else {
                continue;
            };
            let path = format!("{prefix}{}", f.name);
            let Some((_, v)) = config.iter().find(|(p, _)| *p == path) else { continue };
            (s, path, v.clone())
        };
        let said =
            stated(&f.doc).unwrap_or_else(|| panic!("{}.{}: its doc states no default: {}", f.owner, f.name, f.doc));
        match said {
            Stated::NoDefault => {
                assert!(["mass", "inertia"].contains(&path.as_str()), "{}.{}: {}", f.owner, f.name, f.doc)
            }
            _ => assert!(
                said.matches(&value),
                "{}.{}: its doc says {said:?}, omr-core's default is {value:?}",
                f.owner,
                f.name
            ),
        }
        seen.insert((scalar.to_owned(), path));
    }
    // Every real, seed and count of the config, and every monitor field, for both scalars.
    for scalar in ["f32", "f64"] {
        let missing: Vec<_> = config
            .iter()
            .map(|(p, _)| p.clone())
            .chain(monitor.iter().map(|(n, _)| n.to_string()))
            .filter(|p| !seen.contains(&(scalar.to_owned(), p.clone())))
            .collect();
        assert!(missing.is_empty(), "{scalar}: fields whose header doc was not found: {missing:?}");
    }
}
