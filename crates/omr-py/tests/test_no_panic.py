"""No code path of omr-py may reach a Rust panic (pyo3 turns one into PanicException, a
BaseException `except Exception` does not catch).

What broke: `slf.borrow()` in `__reduce__` panicked while another call held the object,
and pyo3's implicit borrow of `&self` / `&mut self` methods answered a busy object with
"Already mutably borrowed". This test reads the crate's sources so the class stays fixed:
no panicking call (`.borrow()`, `.borrow_mut()`, `.unwrap()`, `.expect(`, `panic!`,
`unreachable!`, `todo!`, `unimplemented!`, `assert!`) and no indexing (`v[i]`, `s[a..b]`:
out of bounds panics) outside the allow-lists below, each entry with its reason, and no
`&self` / `&mut self` receiver in the `#[pymethods]` of the two mutable classes (they
borrow through `src/busy.rs`, which raises omr.BusyError). tests/test_probe.py checks the
same from the outside, with hostile values through every entry point."""

import pathlib
import re

SRC = pathlib.Path(__file__).resolve().parent.parent / "src"

PANICKING = re.compile(
    r"\.borrow\(\)|\.borrow_mut\(\)|\.unwrap\(\)|\.expect\(|\.unwrap_unchecked\(|"
    r"\b(?:panic|unreachable|todo|unimplemented|assert|assert_eq|assert_ne)!\s*[\(\[{]"
)

# (file, text on the line) -> why it cannot panic. Empty today: keep it that way or say why.
ALLOWED: dict = {}

# Rust `catch_unwind` is allowed only as the fastcall trampoline's guard: a panic must not
# unwind into C, even though (by this test) none can happen.
CATCH_UNWIND_ALLOWED = {"fastcall.rs"}


def code_lines(path):
    """(number, line) with `//` comments and string literals removed."""
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = re.sub(r'"(?:[^"\\]|\\.)*"', '""', line)
        line = line.split("//", 1)[0]
        yield n, line


def test_sources_exist():
    assert len(list(SRC.rglob("*.rs"))) >= 8


def test_no_panicking_call_on_any_path():
    found = []
    for path in sorted(SRC.rglob("*.rs")):
        for n, line in code_lines(path):
            if PANICKING.search(line) and not any(f == path.name and t in line for f, t in ALLOWED):
                found.append(f"{path.name}:{n}: {line.strip()}")
    assert not found, "panicking calls (use try_borrow via crate::busy, `?`, get(), or allow-list with a reason):\n" \
        + "\n".join(found)


# Indexing (`v[i]`, `s[a..b]`, `m[(i, j)]`) panics when out of bounds. An index expression is
# a name, `)` or `]` directly followed by `[`; the full range `[..]` cannot panic. Every
# other one must be listed here with why it is in bounds (empty today: the crate reads with
# `get`, slice patterns, `first`, `split_last_chunk`, `as_chunks` and destructuring instead).
INDEXING = re.compile(r"[A-Za-z0-9_)\]]\[(?!\.\.\])")
INDEXING_ALLOWED: dict = {}


def test_no_indexing_on_any_path():
    found = []
    for path in sorted(SRC.rglob("*.rs")):
        for n, line in code_lines(path):
            if line.lstrip().startswith("#"):
                continue  # attributes: #[pyo3(...)], #[derive(...)]
            if INDEXING.search(line) and not any(f == path.name and t in line for f, t in INDEXING_ALLOWED):
                found.append(f"{path.name}:{n}: {line.strip()}")
    assert not found, "indexing that can panic (use get(), a slice pattern, or allow-list with a reason):\n" \
        + "\n".join(found)


def test_the_indexing_scan_finds_indexing():
    """The pattern is not vacuous: it flags the forms it is meant to, and not the others."""
    for bad in ["v[0]", "s[a..b]", "m[(i, j)]", "f()[1]", "x[i][j]", "&b[..n]"]:
        assert INDEXING.search(bad), bad
    for ok in ["let [a, b] = v;", "-> [f64; 3]", "vec![0; 3]", "&[1, 2]", "xs[..]", "Vec<[u8; 4]>"]:
        assert not INDEXING.search(ok), ok


def test_catch_unwind_only_in_the_trampoline():
    for path in SRC.rglob("*.rs"):
        uses = [n for n, line in code_lines(path) if "catch_unwind" in line]
        if path.name not in CATCH_UNWIND_ALLOWED:
            assert not uses, f"{path.name}:{uses}"


def pymethods_blocks(text, cls):
    """The bodies of every `#[pymethods] impl cls { ... }` block."""
    for m in re.finditer(r"#\[pymethods\]\s*impl\s+" + cls + r"\s*\{", text):
        depth, i = 1, m.end()
        while depth:
            depth += {"{": 1, "}": -1}.get(text[i], 0)
            i += 1
        yield text[m.end():i]


def test_mutable_classes_borrow_only_through_busy():
    # Every source file (the classes' methods are split over several: `step` in step.rs,
    # the benchmark helpers in bench.rs).
    text = "\n".join(line for path in sorted(SRC.rglob("*.rs")) for _, line in code_lines(path))
    for cls in ("Controller", "Simulator"):
        blocks = list(pymethods_blocks(text, cls))
        assert blocks, cls
        for body in blocks:
            bad = re.findall(r"fn\s+\w+[^{;]*?\(\s*&(?:mut\s+)?self\b", body)
            assert not bad, f"{cls}: methods with a pyo3-borrowed receiver: {bad}"
            assert "#[pyo3(get" not in body and "#[pyo3(set" not in body
        # Fields exposed with #[pyo3(get)] would be borrowed by pyo3 too.
        struct = re.search(r"pub\(crate\) struct " + cls + r" \{(.*?)\n\}", text, re.S)
        assert struct and "#[pyo3(get" not in struct.group(1), cls
    # Every borrow of a pyclass in the crate goes through busy.rs.
    for path in SRC.rglob("*.rs"):
        if path.name == "busy.rs":
            continue
        for n, line in code_lines(path):
            assert "try_borrow" not in line, f"{path.name}:{n}: borrow through crate::busy instead"
