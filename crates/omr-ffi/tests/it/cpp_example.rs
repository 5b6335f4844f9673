//! The C++ example `tests/c/raii.cpp` (a RAII class around `omr_f32k25`, no exceptions):
//! compiled as C++17 with warnings as errors, `-fno-exceptions -fno-rtti`, linked against
//! the staticlib and run; it checks a refused config's status and field name, a closed
//! loop, save / load / corrupt load, and exits non-zero if any of that failed.

use std::process::Command;

use crate::{Lib, STRICT, crate_dir, run, scratch, staticlib};

#[test]
fn cpp_raii_example_builds_and_runs() {
    let lib = staticlib(Lib::Release);
    let exe = scratch("cpp_example").join("raii");
    run(
        Command::new("c++")
            .args(["-std=c++17", "-O2", "-fno-exceptions", "-fno-rtti"])
            .args(STRICT)
            .arg("-I")
            .arg(crate_dir().join("include"))
            .arg(crate_dir().join("tests").join("c").join("raii.cpp"))
            .arg(lib)
            .arg("-o")
            .arg(&exe),
        "compile and link the C++ example",
    );
    let out = run(&mut Command::new(&exe), "run the C++ example");
    println!("{out}");
    assert!(!out.contains("FAILED"), "the C++ example reported a failure:\n{out}");
    assert!(out.contains("0 failure(s)"), "the C++ example did not finish:\n{out}");
    assert_eq!(out.matches("ok: ").count(), 10, "the C++ example ran a different number of checks:\n{out}");
}
