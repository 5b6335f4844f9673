//! No module cycles inside a crate: the modules of each crate listed in [`ACYCLIC`] form a
//! directed acyclic graph, an edge `a -> b` for every path in `a`'s code that names an item
//! of `b` (`crate::b::x`, `super::x`, a child module `b::x`, a re-export `crate::X` followed
//! to the module that defines it). Declaring a child (`mod b;`) is no edge, comments and
//! string literals are ignored. The same graph `cargo modules dependencies` draws, read from
//! the sources by this file, so it needs no tool installed.
//!
//! Every crate of the workspace is in [`ACYCLIC`] (a new crate joins it); the test names the
//! modules of a cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The crates (source folders, from the workspace root) that must have no module cycle.
const ACYCLIC: &[&str] =
    &["crates/omr-core/src", "crates/omr-sim/src", "crates/omr-lab/src", "crates/omr-py/src", "crates/omr-ffi/src"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf()
}

/// `text` with comments, string and char literals blanked (newlines kept).
fn strip(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < c.len() {
        let at = |k: usize| c.get(i + k).copied().unwrap_or('\0');
        if at(0) == '/' && at(1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if at(0) == '/' && at(1) == '*' {
            let mut depth = 0;
            loop {
                if i >= c.len() {
                    break;
                }
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
        } else if at(0) == 'r'
            && (at(1) == '"' || (at(1) == '#' && (at(2) == '"' || at(2) == '#')))
            && !i.checked_sub(1).and_then(|p| c.get(p)).is_some_and(|p| p.is_alphanumeric() || *p == '_')
        {
            // Raw string r"..." / r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            j += 1;
            loop {
                if j >= c.len() {
                    break;
                }
                if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            i = j;
            out.push_str("\"\"");
        } else if at(0) == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if at(0) == '\'' && at(1) == '\\' {
            // An escaped char literal: '\n', '\'', '\u{..}'.
            i += 2;
            while i < c.len() && c[i] != '\'' {
                i += 1;
            }
            i += 1;
            out.push_str("' '");
        } else if at(0) == '\'' && at(2) == '\'' {
            i += 3;
            out.push_str("' '");
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn is_ident(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// Every path in `code` (`a::b::c`, with `a::{b, c::d}` groups expanded), with the byte
/// offset where it starts; a path not preceded by `::` or an identifier character.
fn paths(code: &str) -> Vec<(usize, Vec<String>)> {
    let b = code.as_bytes();
    let mut found = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = is_ident(b[i] as char)
            && !(b[i] as char).is_ascii_digit()
            && (i == 0 || !(is_ident(b[i - 1] as char) || (i >= 2 && &b[i - 2..i] == b"::")));
        if starts {
            let (end, mut ps) = path_at(code, i, Vec::new());
            found.extend(ps.drain(..).filter(|p| p.len() > 1).map(|p| (i, p)));
            i = end.max(i + 1);
        } else {
            i += 1;
        }
    }
    found
}

/// The path(s) starting at `i` after `prefix`: (end offset, paths).
fn path_at(code: &str, mut i: usize, mut prefix: Vec<String>) -> (usize, Vec<Vec<String>>) {
    let b = code.as_bytes();
    loop {
        let start = i;
        while i < b.len() && is_ident(b[i] as char) {
            i += 1;
        }
        if start == i {
            return (i, vec![prefix]);
        }
        prefix.push(code[start..i].to_string());
        let mut j = i;
        while j < b.len() && (b[j] as char).is_whitespace() {
            j += 1;
        }
        if !code[j..].starts_with("::") {
            return (i, vec![prefix]);
        }
        j += 2;
        while j < b.len() && (b[j] as char).is_whitespace() {
            j += 1;
        }
        if b.get(j) == Some(&b'{') {
            // A group: each member is a path under `prefix`.
            let mut all = Vec::new();
            j += 1;
            loop {
                while j < b.len() && (b[j] as char).is_whitespace() || b.get(j) == Some(&b',') {
                    j += 1;
                }
                match b.get(j) {
                    None => return (j, all),
                    Some(b'}') => return (j + 1, all),
                    Some(_) => {}
                }
                let (end, ps) = path_at(code, j, prefix.clone());
                all.extend(ps);
                // Skip `as alias`, `*` and anything else up to the next `,` or `}` at this depth.
                j = end;
                let mut depth = 0;
                while let Some(&ch) = b.get(j) {
                    match ch {
                        b'{' => depth += 1,
                        b'}' if depth == 0 => break,
                        b'}' => depth -= 1,
                        b',' if depth == 0 => break,
                        _ => {}
                    }
                    j += 1;
                }
            }
        }
        i = j;
    }
}

/// A crate's module graph: module path (`""` is the crate root, `sim::run`) -> the modules
/// it names.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let p = e.expect("directory entry").path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(src).expect("under src").with_extension("");
                let mut parts: Vec<String> = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
                if matches!(parts.last().map(String::as_str), Some("lib" | "main" | "mod")) {
                    parts.pop();
                }
                let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                files.insert(parts.join("::"), strip(&text));
            }
        }
    }
    let modules: BTreeSet<String> = files.keys().cloned().collect();
    let join = |segs: &[String]| segs.join("::");
    // The longest prefix of `segs` that is a module, and the segment after it.
    let longest = |segs: &[String]| -> (String, Option<String>) {
        for n in (0..=segs.len()).rev() {
            let m = join(&segs[..n]);
            if modules.contains(&m) {
                return (m, segs.get(n).cloned());
            }
        }
        (String::new(), segs.first().cloned())
    };
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    // Each file's raw edges as full paths, and its re-exports (name -> path).
    let mut raw: BTreeMap<String, Vec<Vec<String>>> = BTreeMap::new();
    let mut reexports: BTreeMap<(String, String), Vec<String>> = BTreeMap::new();
    for (m, code) in &files {
        let own: Vec<String> = if m.is_empty() { Vec::new() } else { m.split("::").map(String::from).collect() };
        // Inline modules (`mod arg { ... }`): `super::` inside one is this file's module.
        let mut inline = Vec::new();
        let b = code.as_bytes();
        for (at, _) in code.match_indices("mod ") {
            let rest = &code[at + 4..];
            let name_len = rest.chars().take_while(|c| is_ident(*c)).count();
            let after = rest[name_len..].trim_start();
            if name_len > 0 && after.starts_with('{') && (at == 0 || !is_ident(b[at - 1] as char)) {
                let open = at + 4 + name_len + (rest.len() - name_len - after.len());
                let (mut depth, mut j) = (0i32, open);
                while j < b.len() {
                    match b[j] {
                        b'{' => depth += 1,
                        b'}' => {
                            depth -= 1;
                            if depth == 0 {
                                break;
                            }
                        }
                        _ => {}
                    }
                    j += 1;
                }
                inline.push((open, j));
            }
        }
        let children: BTreeSet<String> = modules
            .iter()
            .filter_map(|c| {
                let parts: Vec<&str> = if c.is_empty() { Vec::new() } else { c.split("::").collect() };
                (parts.len() == own.len() + 1
                    && parts[..own.len()] == own.iter().map(String::as_str).collect::<Vec<_>>()[..])
                    .then(|| parts[own.len()].to_string())
            })
            .collect();
        let mut full_paths = Vec::new();
        for (at, p) in paths(code) {
            let in_inline = inline.iter().any(|&(a, z)| a <= at && at < z);
            let full: Vec<String> = match p[0].as_str() {
                "crate" => p[1..].to_vec(),
                "super" => {
                    let mut base = own.clone();
                    if !in_inline {
                        base.pop();
                    }
                    base.extend(p[1..].iter().cloned());
                    base
                }
                "self" => own.iter().chain(&p[1..]).cloned().collect(),
                c if children.contains(c) => own.iter().chain(&p).cloned().collect(),
                _ => continue,
            };
            // `pub use a::X;` / `pub(crate) use a::{X, Y};`: X re-exported here.
            let line_start = code[..at].rfind(['\n', ';', '}']).map_or(0, |i| i + 1);
            let line = code[line_start..at].trim();
            if (line.starts_with("pub use") || line.starts_with("pub(crate) use")) && full.len() > 1 {
                if let Some(name) = full.last() {
                    reexports.insert((m.clone(), name.clone()), full.clone());
                }
            }
            full_paths.push(full);
        }
        raw.insert(m.clone(), full_paths);
    }
    for (m, ps) in &raw {
        let edges = graph.entry(m.clone()).or_default();
        for p in ps {
            let mut target = longest(p);
            // Follow a re-export to the module that defines the item (a few hops at most).
            for _ in 0..4 {
                match target.1.as_ref().and_then(|n| reexports.get(&(target.0.clone(), n.clone()))) {
                    Some(next) if longest(next).0 != target.0 => target = longest(next),
                    _ => break,
                }
            }
            if &target.0 != m {
                edges.insert(target.0);
            }
        }
    }
    graph
}

/// The strongly connected components with more than one module (Tarjan).
fn cycles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct State<'g> {
        graph: &'g BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'g str, usize>,
        low: BTreeMap<&'g str, usize>,
        stack: Vec<&'g str>,
        on: BTreeSet<&'g str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'g>(s: &mut State<'g>, v: &'g str) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on.insert(v);
        let graph = s.graph;
        for w in graph.get(v).into_iter().flatten() {
            let w = w.as_str();
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(lw);
            } else if s.on.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut c = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on.remove(w);
                c.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if c.len() > 1 {
                c.sort();
                s.out.push(c);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.out
}

#[test]
fn listed_crates_have_no_module_cycle() {
    for src in ACYCLIC {
        let graph = module_graph(&root().join(src));
        assert!(graph.len() > 1, "{src}: no modules found");
        let found = cycles(&graph);
        assert!(found.is_empty(), "{src}: module cycles (\"\" is the crate root): {found:?}\ngraph: {graph:#?}");
    }
}

/// The reader is not vacuous: on small crates written here it finds the edges and cycles it
/// should, through `crate::`, `super::`, child paths, groups and re-exports, and none from
/// comments, strings or `mod` declarations.
#[test]
fn the_reader_finds_the_cycles_it_should() {
    let dir = std::env::temp_dir().join(format!("omr-module-cycles-{}", std::process::id()));
    let write = |files: &[(&str, &str)]| {
        let _ = std::fs::remove_dir_all(&dir);
        for (name, text) in files {
            let p = dir.join(name);
            std::fs::create_dir_all(p.parent().expect("parent")).expect("mkdir");
            std::fs::write(p, text).expect("write");
        }
        module_graph(&dir)
    };
    // a -> b through a group, b -> a through a re-export at the root: a cycle.
    let g = write(&[
        ("lib.rs", "mod a; mod b; mod x; pub use a::Thing;"),
        ("a.rs", "use crate::{b::{self, Other}, x};\npub struct Thing;"),
        ("b.rs", "fn f() -> crate::Thing { todo!() }"),
        ("x.rs", ""),
    ]);
    assert_eq!(cycles(&g), vec![vec!["a".to_string(), "b".to_string()]], "{g:?}");
    assert_eq!(g["a"], BTreeSet::from(["b".to_string(), "x".to_string()]), "{g:?}");
    // An item of the crate root named from a module the root names is a cycle too.
    let g = write(&[("lib.rs", "mod a; fn f() { a::g() } struct R;"), ("a.rs", "pub fn g() -> crate::R { todo!() }")]);
    assert_eq!(cycles(&g), vec![vec!["".to_string(), "a".to_string()]], "{g:?}");
    // Comments, strings, char literals and declarations are no edges; super:: in a child.
    let g = write(&[
        ("lib.rs", "mod a; mod b;"),
        ("a.rs", "// crate::b::x\n/* crate::b::y */ const S: &str = \"crate::b::z\"; const C: char = '\"';"),
        ("b.rs", "fn f() { super::a::g(); }"),
    ]);
    assert!(cycles(&g).is_empty(), "{g:?}");
    assert_eq!(g["b"], BTreeSet::from(["a".to_string()]), "{g:?}");
    assert!(g["a"].is_empty(), "{g:?}");
    // A folder module: parent -> child path and child -> parent item is a cycle.
    let g = write(&[
        ("lib.rs", "mod s;"),
        ("s/mod.rs", "mod r; pub(crate) fn h() { r::go() }"),
        ("s/r.rs", "pub(crate) fn go() { super::h() }"),
    ]);
    assert_eq!(cycles(&g), vec![vec!["s".to_string(), "s::r".to_string()]], "{g:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
