//! The sizes the header states (`OMR_*_SIZE`, `_ALIGN`, `_STATE_BYTES`), read from the
//! checked-in `include/omr.h` as C sees them, against the Rust types they stand for, and
//! against what the C compiler makes of the storage types.

use std::collections::BTreeMap;
use std::mem::{align_of, size_of};
use std::process::Command;

use omr_core::{Controller, WheelLayout, WheelMonitor};

use crate::{STRICT, crate_dir, run, scratch};

/// Every `#define NAME <integer>` of the header.
fn header_constants() -> BTreeMap<String, u64> {
    let text = std::fs::read_to_string(crate_dir().join("include").join("omr.h")).expect("read include/omr.h");
    text.lines()
        .filter_map(|l| {
            let mut w = l.strip_prefix("#define ")?.split_whitespace();
            let (name, value) = (w.next()?, w.next()?);
            let value = value.trim_end_matches(['u', 'U', 'l', 'L']);
            let n = match value.strip_prefix("0x") {
                Some(hex) => u64::from_str_radix(hex, 16).ok()?,
                None => value.parse().ok()?,
            };
            Some((name.to_owned(), n))
        })
        .collect()
}

fn get(c: &BTreeMap<String, u64>, name: &str) -> usize {
    let v = *c.get(name).unwrap_or_else(|| panic!("omr.h has no integer #define {name}"));
    usize::try_from(v).expect("fits usize")
}

#[test]
fn header_sizes_are_the_rust_types_sizes() {
    let c = header_constants();
    // The storage must hold the Rust value and be at least as aligned; on 64-bit targets
    // (this host) the controllers' sizes are exact.
    let cases = [
        ("OMR_F32K25", size_of::<Controller<f32, 25>>(), align_of::<Controller<f32, 25>>()),
        ("OMR_F32K100", size_of::<Controller<f32, 100>>(), align_of::<Controller<f32, 100>>()),
        ("OMR_F64K25", size_of::<Controller<f64, 25>>(), align_of::<Controller<f64, 25>>()),
        ("OMR_MONITOR4_F32", size_of::<WheelMonitor<f32, 4>>(), align_of::<WheelMonitor<f32, 4>>()),
        ("OMR_MONITOR4_F64", size_of::<WheelMonitor<f64, 4>>(), align_of::<WheelMonitor<f64, 4>>()),
    ];
    for (name, size, align) in cases {
        assert_eq!(get(&c, &format!("{name}_SIZE")), size, "{name}_SIZE");
        assert_eq!(get(&c, &format!("{name}_ALIGN")), align, "{name}_ALIGN");
    }
    assert!(get(&c, "OMR_WHEELS4_F32_SIZE") >= size_of::<WheelLayout<f32, 4>>());
    assert!(get(&c, "OMR_WHEELS4_F64_SIZE") >= size_of::<WheelLayout<f64, 4>>());
    assert!(align_of::<WheelLayout<f64, 4>>() <= 8 && align_of::<WheelLayout<f32, 4>>() <= 8);
}

#[test]
fn header_state_bytes_are_omr_core_s() {
    let c = header_constants();
    assert_eq!(get(&c, "OMR_F32K25_STATE_BYTES"), Controller::<f32, 25>::STATE_BYTES);
    assert_eq!(get(&c, "OMR_F32K100_STATE_BYTES"), Controller::<f32, 100>::STATE_BYTES);
    assert_eq!(get(&c, "OMR_F64K25_STATE_BYTES"), Controller::<f64, 25>::STATE_BYTES);
    // The persist format's closed form (omr-core's persist.rs): 16 + (36 K + 7) B + 5 K + 13.
    let closed = |k: usize, b: usize| 16 + (36 * k + 7) * b + 5 * k + 13;
    assert_eq!(get(&c, "OMR_F32K25_STATE_BYTES"), closed(25, 4));
    assert_eq!(get(&c, "OMR_F32K100_STATE_BYTES"), closed(100, 4));
    assert_eq!(get(&c, "OMR_F64K25_STATE_BYTES"), closed(25, 8));
    assert_eq!(get(&c, "OMR_MONITOR4_F32_STATE_BYTES"), WheelMonitor::<f32, 4>::STATE_BYTES);
    assert_eq!(get(&c, "OMR_MONITOR4_F64_STATE_BYTES"), WheelMonitor::<f64, 4>::STATE_BYTES);
    // The monitor format's closed form (omr-core's monitor.rs): 16 + (25 + N) B + N + 2 + 4.
    let monitor = |n: usize, b: usize| 16 + (25 + n) * b + n + 2 + 4;
    assert_eq!(get(&c, "OMR_MONITOR4_F32_STATE_BYTES"), monitor(4, 4));
    assert_eq!(get(&c, "OMR_MONITOR4_F64_STATE_BYTES"), monitor(4, 8));
}

/// What C's `sizeof` and `_Alignof` make of the storage types, printed by a C11 program
/// (`_Alignof` is C11), against the Rust sizes.
#[test]
fn c_sizeof_and_alignof_are_the_rust_types() {
    let dir = scratch("sizes");
    let src = dir.join("sizes.c");
    std::fs::write(
        &src,
        r#"#include <stdio.h>
#include "omr.h"
int main(void) {
    printf("%zu %zu\n", sizeof(omr_f32k25), _Alignof(omr_f32k25));
    printf("%zu %zu\n", sizeof(omr_f32k100), _Alignof(omr_f32k100));
    printf("%zu %zu\n", sizeof(omr_f64k25), _Alignof(omr_f64k25));
    printf("%zu %zu\n", sizeof(omr_monitor4_f32), _Alignof(omr_monitor4_f32));
    printf("%zu %zu\n", sizeof(omr_monitor4_f64), _Alignof(omr_monitor4_f64));
    return 0;
}
"#,
    )
    .expect("write sizes.c");
    let exe = dir.join("sizes");
    run(
        Command::new("cc")
            .arg("-std=c11")
            .args(STRICT)
            .arg("-I")
            .arg(crate_dir().join("include"))
            .arg(&src)
            .arg("-o")
            .arg(&exe),
        "compile sizes.c",
    );
    let out = run(&mut Command::new(&exe), "run sizes");
    let expected = format!(
        "{} {}\n{} {}\n{} {}\n{} {}\n{} {}\n",
        size_of::<Controller<f32, 25>>(),
        align_of::<Controller<f32, 25>>(),
        size_of::<Controller<f32, 100>>(),
        align_of::<Controller<f32, 100>>(),
        size_of::<Controller<f64, 25>>(),
        align_of::<Controller<f64, 25>>(),
        size_of::<WheelMonitor<f32, 4>>(),
        align_of::<WheelMonitor<f32, 4>>(),
        size_of::<WheelMonitor<f64, 4>>(),
        align_of::<WheelMonitor<f64, 4>>(),
    );
    assert_eq!(out, expected, "C's sizeof/_Alignof of the storage types vs Rust's size_of/align_of");
}
