//! The README shows the commands CI runs, and its code snippet is part of the crate's
//! doc-tested example (so the snippet compiles and runs as written, in context). Its main
//! command names a real built-in scenario, the files it says the command writes are the
//! ones `omr-sim run` writes, its picture exists, and every Foxglove topic and plot path it
//! gives exists in the log's channels and schemas.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf()
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("read {rel}: {e}"))
}

/// The fenced code blocks of a Markdown text, with their info strings.
fn code_blocks(md: &str) -> Vec<(String, Vec<String>)> {
    let mut blocks = Vec::new();
    let mut current: Option<(String, Vec<String>)> = None;
    for line in md.lines() {
        if let Some(info) = line.trim_start().strip_prefix("```") {
            match current.take() {
                Some(block) => blocks.push(block),
                None => current = Some((info.trim().to_owned(), Vec::new())),
            }
        } else if let Some((_, lines)) = current.as_mut() {
            lines.push(line.to_owned());
        }
    }
    blocks
}

fn command(line: &str) -> &str {
    line.split('#').next().unwrap_or("").trim()
}

#[test]
fn readme_starts_with_the_main_job_and_the_test_command_that_ci_runs() {
    let readme = read("README.md");
    let blocks = code_blocks(&readme);
    let (_, first) = blocks.first().expect("README has code blocks");
    let commands: Vec<&str> = first.iter().map(|l| command(l)).filter(|c| !c.is_empty()).collect();
    assert_eq!(
        commands,
        ["cargo run --release -p omr-sim -- run paper-fig4", "bash scripts/test-all.sh"],
        "the README's first block must be the main job and the full test command"
    );
    // Nothing but the title comes before it.
    let before = &readme[..readme.find("```").unwrap()];
    assert!(before.lines().filter(|l| !l.trim().is_empty()).all(|l| l.starts_with("# ")), "{before}");

    let ci = read(".ci/run");
    assert!(ci.lines().any(|l| command(l) == "bash scripts/test-all.sh"), ".ci/run must run the README's test command");

    let script = read("scripts/test-all.sh");
    for needed in [
        "cargo fmt --all --check",
        "cargo clippy --workspace --all-targets -- -D warnings",
        "cargo test --workspace",
        "cargo build -p omr-core --no-default-features",
        "cargo build -p omr-core --features std",
        "cargo build -p omr-sim --no-default-features",
        "cargo doc -p omr-core --no-deps",
        "RUSTDOCFLAGS=\"-D warnings\"",
    ] {
        assert!(script.contains(needed), "scripts/test-all.sh does not run `{needed}`");
    }
}

#[test]
fn readme_snippet_is_part_of_the_doc_tested_crate_example() {
    let readme = read("README.md");
    let crate_readme = read("crates/omr-core/README.md");
    let tested: Vec<String> = code_blocks(&crate_readme)
        .into_iter()
        .filter(|(info, _)| info == "rust")
        .flat_map(|(_, lines)| lines)
        .map(|l| l.trim().to_owned())
        .collect();
    let snippets: Vec<Vec<String>> =
        code_blocks(&readme).into_iter().filter(|(info, _)| info == "rust").map(|(_, l)| l).collect();
    assert!(!snippets.is_empty(), "the README has no Rust snippet");
    for line in snippets.iter().flatten().map(|l| l.trim()).filter(|l| !l.is_empty()) {
        assert!(
            tested.iter().any(|t| t == line),
            "README line `{line}` is not in the doc-tested example of crates/omr-core/README.md"
        );
    }
}

/// Every `` `word` `` of the text outside fenced code blocks.
fn backticked(md: &str) -> Vec<String> {
    let mut fenced = false;
    let mut words = Vec::new();
    for line in md.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            words.extend(line.split('`').skip(1).step_by(2).map(str::to_owned));
        }
    }
    words
}

#[test]
fn readme_main_command_outputs_picture_and_foxglove_paths_are_real() {
    let readme = read("README.md");
    // The scenario of the main command is built in.
    assert!(omr_sim::BUILTIN.contains(&"paper-fig4"));
    // What it says `run` writes is what `run` writes.
    for f in omr_sim::plots::PLOTS.iter().chain(&["run.mcap", "metrics.json"]) {
        assert!(readme.contains(&format!("out/paper-fig4/{f}")), "the README does not list out/paper-fig4/{f}");
    }
    // The picture is committed.
    let img = readme.split("](docs/img/").nth(1).and_then(|r| r.split(')').next()).expect("a picture under docs/img/");
    let bytes = std::fs::read(root().join("docs/img").join(img)).expect("the README's picture exists");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "docs/img/{img} is a PNG");
    // Topics and plot paths: the channel exists, and the path's fields exist in its schema.
    let mut paths = 0;
    for word in backticked(&readme) {
        if !word.starts_with('/') || word.contains(' ') {
            continue;
        }
        let (topic, field) = match omr_sim::logging::TOPICS
            .iter()
            .find(|(t, _)| word == *t || word.starts_with(&format!("{t}.")))
        {
            Some((t, schema)) => (t.to_string(), (word[t.len()..].trim_start_matches('.').to_string(), *schema)),
            None => {
                assert!(!word.starts_with("/controller") && !word.starts_with("/wheels"), "unknown topic in `{word}`");
                continue;
            }
        };
        let (field, schema_name) = field;
        if field.is_empty() {
            continue;
        }
        let schema: serde_json::Value =
            serde_json::from_slice(omr_sim::logging::schema(schema_name).expect("embedded schema")).unwrap();
        // Walk `a[0].b` through properties and items.
        let mut node = &schema;
        for part in field.split('.') {
            let name = part.split('[').next().unwrap();
            node = node["properties"].get(name).unwrap_or_else(|| panic!("`{word}`: {topic} has no field `{name}`"));
            for _ in part.matches('[') {
                assert_eq!(node["type"], "array", "`{word}`: `{name}` is not an array");
                node = &node["items"];
            }
        }
        paths += 1;
    }
    assert!(paths >= 3, "the README gives at least a few plot paths, found {paths}");
}
