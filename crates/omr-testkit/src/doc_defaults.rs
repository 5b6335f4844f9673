//! The defaults that field docs state, read from source text, so that a test can hold each
//! against the value the code gives that field: a default is then written in one place
//! (the code) and every doc that quotes it is checked against it.
//!
//! A field's doc states its default as "Default `X`" (or "default `X`"), where `X` is a
//! number, `+inf`, a list `[a, b, c]`, `true` / `false` or `None`; "Default all `X`" is a
//! list of equal entries, "Default zero" a list of zeros, "Default [`Path::Name`]" a
//! variant, and "No default" none.

use omr_core::MonitorConfig;

/// One documented field.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// The struct (Rust) or `typedef struct` (C) the field belongs to.
    pub owner: String,
    /// The field's name.
    pub name: String,
    /// The field's doc, its lines joined by spaces.
    pub doc: String,
}

/// What a doc says the default is.
#[derive(Clone, Debug, PartialEq)]
pub enum Stated {
    /// Numbers (one, or a list's entries).
    Numbers(Vec<f64>),
    /// Every entry the same number ("Default all `X`", "Default zero").
    All(f64),
    /// `true` or `false`.
    Flag(bool),
    /// `None` (an option off).
    Off,
    /// A path in brackets, such as `DtPolicy::Clamp`.
    Variant(String),
    /// "No default".
    NoDefault,
}

/// The fields of every `pub struct` in Rust source `src`, with their `///` docs.
pub fn rust_fields(src: &str) -> Vec<Field> {
    let mut out = Vec::new();
    let mut owner: Option<String> = None;
    let mut doc: Vec<&str> = Vec::new();
    for line in src.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("pub struct ") {
            owner = Some(rest.split(|c: char| !(c.is_alphanumeric() || c == '_')).next().unwrap_or("").to_owned());
            doc.clear();
        } else if line.starts_with('}') {
            owner = None;
        } else if let Some(d) = t.strip_prefix("///") {
            doc.push(d.trim());
        } else if let (Some(o), Some(rest)) = (&owner, t.strip_prefix("pub ")) {
            if let Some((name, _)) = rest.split_once(':') {
                if name.chars().all(|c| c.is_alphanumeric() || c == '_') {
                    out.push(Field { owner: o.clone(), name: name.to_owned(), doc: doc.join(" ") });
                }
            }
            doc.clear();
        } else if !t.starts_with("#[") {
            doc.clear();
        }
    }
    out
}

/// The fields of every `typedef struct NAME { ... } NAME;` in C header `src`, with their
/// `/** ... */` docs.
pub fn c_fields(src: &str) -> Vec<Field> {
    let mut out = Vec::new();
    let mut owner: Option<String> = None;
    let mut doc: Vec<&str> = Vec::new();
    let mut in_doc = false;
    for line in src.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("typedef struct ") {
            owner = Some(rest.trim_end_matches('{').trim().to_owned());
            doc.clear();
        } else if t.starts_with('}') {
            owner = None;
        } else if t == "/**" {
            in_doc = true;
            doc.clear();
        } else if in_doc {
            if t == "*/" {
                in_doc = false;
            } else {
                doc.push(t.trim_start_matches('*').trim());
            }
        } else if let Some(o) = &owner {
            // `type name;` or `type name[N];` or `struct type name;`
            if let Some(decl) = t.strip_suffix(';') {
                let last = decl.split_whitespace().last().unwrap_or("");
                let name = last.split('[').next().unwrap_or("");
                out.push(Field { owner: o.clone(), name: name.to_owned(), doc: doc.join(" ") });
            }
            doc.clear();
        }
    }
    out
}

/// The default `doc` states, or `None` when it states none in the forms above.
pub fn stated(doc: &str) -> Option<Stated> {
    if doc.contains("No default") {
        return Some(Stated::NoDefault);
    }
    let at = doc.find("Default ").or_else(|| doc.find("default "))?;
    let rest = &doc[at + "Default ".len()..];
    if rest.starts_with("zero") {
        return Some(Stated::All(0.0));
    }
    let (all, rest) = match rest.strip_prefix("all ") {
        Some(r) => (true, r),
        None => (false, rest),
    };
    if let Some(r) = rest.strip_prefix("[`") {
        return Some(Stated::Variant(r.split('`').next()?.to_owned()));
    }
    let quoted = rest.strip_prefix('`')?.split('`').next()?;
    let value = match quoted {
        "true" => Stated::Flag(true),
        "false" => Stated::Flag(false),
        "None" => Stated::Off,
        q => {
            let nums: Option<Vec<f64>> =
                q.trim_start_matches('[').trim_end_matches(']').split(',').map(|x| number(x.trim())).collect();
            let nums = nums?;
            match (all, nums.as_slice()) {
                (true, [x]) => Stated::All(*x),
                (true, _) => return None,
                _ => Stated::Numbers(nums),
            }
        }
    };
    Some(value)
}

/// Every field of `c` by name with its entries (`mass` and `inertia` too), in declaration
/// order. An exhaustive destructuring: a field added to `MonitorConfig` stops this from
/// compiling until it is listed.
pub fn monitor_config_values(c: &MonitorConfig<f64>) -> Vec<(&'static str, Vec<f64>)> {
    let MonitorConfig {
        mass,
        inertia,
        wheel_inertia,
        viscous,
        rolling_resistance,
        rolling_speed,
        disturbance,
        disturbance_hold,
        observer_time,
        baseline_time,
        model_tolerance,
        persistence,
        slip_speed,
        probe,
    } = *c;
    vec![
        ("mass", vec![mass]),
        ("inertia", vec![inertia]),
        ("wheel_inertia", vec![wheel_inertia]),
        ("viscous", viscous.iter().copied().collect()),
        ("rolling_resistance", vec![rolling_resistance]),
        ("rolling_speed", vec![rolling_speed]),
        ("disturbance", disturbance.iter().copied().collect()),
        ("disturbance_hold", vec![disturbance_hold]),
        ("observer_time", vec![observer_time]),
        ("baseline_time", vec![baseline_time]),
        ("model_tolerance", vec![model_tolerance]),
        ("persistence", vec![persistence]),
        ("slip_speed", vec![slip_speed]),
        ("probe", vec![probe]),
    ]
}

fn number(s: &str) -> Option<f64> {
    match s {
        "+inf" | "inf" => Some(f64::INFINITY),
        _ => s.parse().ok(),
    }
}

impl Stated {
    /// Whether these are the entries `values` (exactly: the literals parse to the same
    /// `f64` the code's `T::of` of them makes).
    pub fn matches(&self, values: &[f64]) -> bool {
        match self {
            Stated::Numbers(n) => n.as_slice() == values,
            Stated::All(x) => !values.is_empty() && values.iter().all(|v| v == x),
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_forms_of_a_stated_default() {
        assert_eq!(
            stated("Gain. Units: 1/s. Default `[0.5, 0.5, 1]`. Must be"),
            Some(Stated::Numbers(vec![0.5, 0.5, 1.0]))
        );
        assert_eq!(stated("Unitless, default `0.3`."), Some(Stated::Numbers(vec![0.3])));
        assert_eq!(stated("Default `+inf` (no bound)."), Some(Stated::Numbers(vec![f64::INFINITY])));
        assert_eq!(stated("Unitless. Default all `1`. Finite"), Some(Stated::All(1.0)));
        assert_eq!(stated("losses. Default zero. Must"), Some(Stated::All(0.0)));
        assert_eq!(stated("Default [`DtPolicy::Clamp`]."), Some(Stated::Variant("DtPolicy::Clamp".into())));
        assert_eq!(stated("Default `None` (off)."), Some(Stated::Off));
        assert_eq!(stated("Default `false` (the paper's)."), Some(Stated::Flag(false)));
        assert_eq!(stated("Mass, kg. No default (the argument)."), Some(Stated::NoDefault));
        assert_eq!(stated("0 off (default) or 1 on."), None);
        assert!(!Stated::All(1.0).matches(&[]));
        assert!(Stated::Numbers(vec![0.01]).matches(&[0.01]));
    }

    #[test]
    fn finds_rust_and_c_fields_with_their_docs() {
        let rust = "pub struct A<T: Real> {\n    /// One.\n    /// Default `1`.\n    pub x: T,\n    #[doc(hidden)]\n    \
                    pub y: T,\n}\n/// Not a field.\npub fn f() {}\n";
        let f = rust_fields(rust);
        assert_eq!(f.len(), 2);
        assert_eq!((f[0].owner.as_str(), f[0].name.as_str(), f[0].doc.as_str()), ("A", "x", "One. Default `1`."));
        assert_eq!(f[1].doc, "");
        let c = "typedef struct s_f32 {\n    /**\n     * Two.\n     * Default `[1, 2]`.\n     */\n    float v[2];\n    \
                 struct inner_f32 inner;\n} s_f32;\n";
        let f = c_fields(c);
        assert_eq!(f.len(), 2);
        assert_eq!(
            (f[0].owner.as_str(), f[0].name.as_str(), f[0].doc.as_str()),
            ("s_f32", "v", "Two. Default `[1, 2]`.")
        );
        assert_eq!((f[1].name.as_str(), f[1].doc.as_str()), ("inner", ""));
    }
}
