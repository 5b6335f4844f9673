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
        ["cargo run --release -p omr-lab -- run paper-fig4", "bash scripts/test-all.sh"],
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
        "cargo tree -p omr-sim -e normal",
        "RUSTDOCFLAGS=\"-D warnings\"",
    ] {
        assert!(script.contains(needed), "scripts/test-all.sh does not run `{needed}`");
    }
    // The rustdoc of every published-surface crate, warnings denied.
    let doc = script
        .lines()
        .find(|l| l.contains("RUSTDOCFLAGS=\"-D warnings\"") && l.contains("cargo doc --no-deps"))
        .expect("scripts/test-all.sh runs no `cargo doc --no-deps` with warnings denied");
    for krate in ["omr-core", "omr-sim", "omr-lab", "omr-py", "omr-ffi"] {
        assert!(doc.split_whitespace().any(|w| w == krate), "`{doc}` does not document {krate}");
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
    for f in omr_lab::plots::PLOTS.iter().chain(&["run.mcap", "metrics.json"]) {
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

/// The files of the workspace a citation of the contract can sit in (sources, stubs, docs),
/// outside build output and the vendored fuzz corpus.
fn cited_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            if !matches!(name.as_str(), "target" | ".git" | "corpus" | "artifacts") && !name.starts_with('.') {
                cited_files(&path, out);
            }
        } else if [".rs", ".py", ".pyi", ".md", ".toml"].iter().any(|ext| name.ends_with(ext)) {
            out.push(path);
        }
    }
}

/// The step numbers a citation such as "control-law.md, steps 1-13" or "control-law.md
/// step 12" names, read from the text right after the file name (none if it names no step).
fn cited_steps(after: &str) -> Vec<u32> {
    let rest = after.trim_start_matches([',', ' ', '(']);
    let Some(rest) = rest.strip_prefix("steps").or_else(|| rest.strip_prefix("step")) else {
        return Vec::new();
    };
    let spec: String =
        rest.trim_start().chars().take_while(|c| c.is_ascii_digit() || *c == '-' || *c == ',' || *c == ' ').collect();
    let mut steps = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let mut ends = part.split('-').map(|n| n.trim().parse::<u32>());
        match (ends.next(), ends.next()) {
            (Some(Ok(a)), Some(Ok(b))) => steps.extend(a..=b),
            (Some(Ok(a)), None) => steps.push(a),
            _ => {}
        }
    }
    steps
}

#[test]
fn control_law_contract_is_in_the_repository_and_every_citation_names_a_step_it_has() {
    let law = read("docs/control-law.md");
    // The numbered list of "The step, in order": 1., 2., ... with no gap.
    let section = law.split("## The step, in order").nth(1).expect("control-law.md has its step list");
    let section = section.split("\n## ").next().unwrap_or(section);
    let numbers: Vec<u32> =
        section.lines().filter_map(|l| l.split_once(". **").and_then(|(n, _)| n.trim().parse().ok())).collect();
    assert_eq!(numbers, (1..=13).collect::<Vec<_>>(), "control-law.md numbers its steps 1..13 in order");

    let mut files = Vec::new();
    for dir in ["crates", "tests", "benches", "docs", "scripts"] {
        cited_files(&root().join(dir), &mut files);
    }
    files.extend(["README.md", "BENCHMARKS.md"].map(|f| root().join(f)));
    let mut citations = 0;
    for file in &files {
        let Ok(text) = std::fs::read_to_string(file) else { continue };
        for (at, _) in text.match_indices("control-law.md") {
            let after: String = text[at + "control-law.md".len()..].chars().take(40).collect();
            for step in cited_steps(&after) {
                citations += 1;
                assert!(
                    numbers.contains(&step),
                    "{} cites control-law.md step {step}, which docs/control-law.md does not have",
                    file.display()
                );
            }
        }
    }
    assert!(citations >= 5, "the code cites the contract's steps (found {citations} step citations)");

    // The flags the page names are omr-core's.
    let faults = read("crates/omr-core/src/faults.rs");
    for flag in ["REJECTED", "DT_ABOVE_MAX", "ADAPTATION_HELD", "PRIOR_RESET", "SATURATED", "ANTI_WINDUP"] {
        assert!(law.contains(&format!("`{flag}`")), "control-law.md names {flag}");
        assert!(
            faults.contains(&format!("const {flag}")),
            "omr-core's Faults has the {flag} that control-law.md names"
        );
    }
}

/// BENCHMARKS.md's "Current figures" table: key -> (value, command, measured).
fn current_figures() -> Vec<(String, String, String, String)> {
    let bench = read("BENCHMARKS.md");
    let section = bench.split("## Current figures").nth(1).expect("BENCHMARKS.md opens with its current figures");
    let section = section.split("\n## ").next().unwrap_or(section);
    section
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.trim().trim_matches('|').split(" | ").map(str::trim).collect();
            assert_eq!(cells.len(), 6, "a current-figures row has six cells: {l}");
            (cells[0].trim_matches('`').to_owned(), cells[2].to_owned(), cells[3].to_owned(), cells[4].to_owned())
        })
        .collect()
}

#[test]
fn every_quoted_benchmark_figure_is_its_current_figures_cell() {
    let figures = current_figures();
    assert!(figures.len() >= 10, "BENCHMARKS.md's current-figures table has its rows ({})", figures.len());
    for (i, (key, value, command, measured)) in figures.iter().enumerate() {
        assert!(figures[..i].iter().all(|f| &f.0 != key), "current-figures key {key} appears twice");
        assert!(!value.is_empty(), "{key} has a value");
        assert!(command.starts_with('`') && command.ends_with('`'), "{key} names the command that measures it");
        let date = measured.split(',').next().unwrap_or("");
        let is_date = date.len() == 10
            && date.char_indices().all(|(i, c)| if i == 4 || i == 7 { c == '-' } else { c.is_ascii_digit() });
        assert!(is_date, "{key} gives the date it was measured (YYYY-MM-DD), not {measured:?}");
    }

    let mut pages: Vec<PathBuf> = ["README.md", "docs/results.md"].iter().map(|p| root().join(p)).collect();
    for dir in ["docs/results", "crates"] {
        let mut found = Vec::new();
        cited_files(&root().join(dir), &mut found);
        pages.extend(found.into_iter().filter(|p| p.extension().is_some_and(|e| e == "md")));
    }
    let mut quotes = 0;
    for page in &pages {
        let text = std::fs::read_to_string(page).unwrap_or_else(|e| panic!("read {}: {e}", page.display()));
        for (at, _) in text.match_indices("<!-- bench:") {
            let rest = &text[at + "<!-- bench:".len()..];
            let (key, rest) = rest.split_once(" -->").expect("a bench marker closes with ` -->`");
            let (quoted, _) = rest.split_once("<!-- /bench -->").expect("a quoted figure ends with <!-- /bench -->");
            let quoted = quoted.split_whitespace().collect::<Vec<_>>().join(" ");
            let Some((_, value, _, _)) = figures.iter().find(|f| f.0 == key) else {
                panic!(
                    "{} quotes benchmark figure {key:?}, which BENCHMARKS.md's current figures do not have",
                    page.display()
                )
            };
            assert_eq!(
                &quoted,
                value,
                "{} quotes {key} as {quoted:?}; BENCHMARKS.md's current figure is {value:?}",
                page.display()
            );
            quotes += 1;
        }
    }
    assert!(quotes >= 15, "the README and results quote the current figures through markers (found {quotes})");
}

/// The README's printed table is what the main command prints: each metric it shows is
/// recomputed here from the same run (paper-fig4, `rbf`, the scenario's seed) and must read
/// the same to the digits shown.
#[test]
fn readme_metrics_table_is_the_main_commands_output() {
    let readme = read("README.md");
    let sc = omr_sim::scenario::Scenario::builtin("paper-fig4").unwrap();
    let r = omr_sim::run(&sc, "rbf", &omr_sim::RunOptions { sample_rate: 0.0, ..Default::default() }).unwrap();
    let m = &r.metrics;
    let cell = |name: &str| -> String {
        // The name may itself hold `|` (`||s||`): the value is what follows it.
        let head = format!("| {name} |");
        let line = readme
            .lines()
            .find(|l| l.starts_with(&head))
            .unwrap_or_else(|| panic!("the README's table has no `{name}` row"));
        line[head.len()..].trim().trim_end_matches('|').trim().to_string()
    };
    for (name, value) in [
        ("position RMS", format!("{:.3} mm", m.position_rms * 1e3)),
        ("position max", format!("{:.3} mm", m.position_max * 1e3)),
        ("position RMS after transient", format!("{:.3} mm (t >= {} s)", m.position_rms_after * 1e3, m.transient)),
        ("position max after transient", format!("{:.3} mm", m.position_max_after * 1e3)),
        ("heading RMS after transient", format!("{:.3} mrad", m.heading_rms_after * 1e3)),
        ("ultimate ||s||", format!("{:.5}", m.ultimate_s)),
    ] {
        assert_eq!(cell(name), value, "README row `{name}`");
    }
}
