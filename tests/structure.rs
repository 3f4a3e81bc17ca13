//! The crate's structure, as `src/lib.rs` documents it, checked on the source so that CI keeps
//! it:
//! - every `crate::<module>` a file uses is allowed by the dependency table in `src/lib.rs`
//!   ("may depend on"), and by its own file's `May depend on:` line when it has one;
//! - each top-level module's own doc names the same modules as the table;
//! - no file-level import cycle inside a module (edges from a module file to the files below
//!   it, its declarations and re-exports, are not counted: a child using its parent is how
//!   Rust modules work);
//! - no function over 120 lines, at most 10 over 80 (tests aside).
//!
//! The source is read as text, with comments and string contents blanked first.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const SRC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/src");

/// Most lines a function may have.
const MAX_LINES: usize = 120;
/// Lines above which a function counts as long.
const LONG_LINES: usize = 80;
/// How many long functions the crate may have.
const MAX_LONG: usize = 10;

/// A source file: its path under `src/`, its module path, its text with comments and string
/// contents blanked (same lines), and its module doc.
struct SourceFile {
    rel: String,
    module: Vec<String>,
    code: String,
    doc: String,
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file under `src/` (`planner/heuristic.rs` -> `planner::heuristic`).
fn module_of(rel: &str) -> Vec<String> {
    let mut parts: Vec<String> = rel.split('/').map(String::from).collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

/// `text` with comments blanked and string and char literal contents replaced by spaces,
/// newlines kept, so that line numbers and braces of code stay where they are.
fn blank(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let keep_newlines = |s: &[char], out: &mut String| {
        for &ch in s {
            out.push(if ch == '\n' { '\n' } else { ' ' });
        }
    };
    let mut i = 0;
    while i < c.len() {
        if c[i] == '/' && c.get(i + 1) == Some(&'/') {
            let end = (i..c.len()).find(|&j| c[j] == '\n').unwrap_or(c.len());
            keep_newlines(&c[i..end], &mut out);
            i = end;
        } else if c[i] == '/' && c.get(i + 1) == Some(&'*') {
            let (mut j, mut depth) = (i + 2, 1);
            while j < c.len() && depth > 0 {
                if c[j] == '/' && c.get(j + 1) == Some(&'*') {
                    depth += 1;
                    j += 1;
                } else if c[j] == '*' && c.get(j + 1) == Some(&'/') {
                    depth -= 1;
                    j += 1;
                }
                j += 1;
            }
            keep_newlines(&c[i..j.min(c.len())], &mut out);
            i = j;
        } else if c[i] == 'r'
            && matches!(c.get(i + 1), Some('"') | Some('#'))
            && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_'))
        {
            let hashes = c[i + 1..].iter().take_while(|&&ch| ch == '#').count();
            if c.get(i + 1 + hashes) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            let body = i + 2 + hashes;
            let close: Vec<char> = std::iter::once('"')
                .chain(std::iter::repeat_n('#', hashes))
                .collect();
            let end = (body..c.len())
                .find(|&j| c[j..].starts_with(&close))
                .unwrap_or(c.len());
            out.push_str("r\"");
            keep_newlines(&c[body..end], &mut out);
            out.push('"');
            i = (end + close.len()).min(c.len());
        } else if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            out.push('"');
            keep_newlines(&c[i + 1..j.min(c.len())], &mut out);
            out.push('"');
            i = j + 1;
        } else if c[i] == '\'' {
            // a char literal ('x', '\n', '\u{..}') or a lifetime ('a)
            let end = if c.get(i + 1) == Some(&'\\') {
                (i + 2..c.len()).find(|&j| c[j] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    out.push_str("' '");
                    i = e + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// The `//!` lines at the top of a file.
fn module_doc(text: &str) -> String {
    text.lines()
        .skip_while(|l| l.trim().is_empty())
        .take_while(|l| l.trim_start().starts_with("//!") || l.trim().is_empty())
        .map(|l| l.trim_start().trim_start_matches("//!"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn sources() -> Vec<SourceFile> {
    let mut paths = Vec::new();
    rust_files(Path::new(SRC), &mut paths);
    paths
        .iter()
        .map(|p| {
            let rel = p
                .strip_prefix(SRC)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            let text = std::fs::read_to_string(p).unwrap();
            SourceFile {
                module: module_of(&rel),
                code: blank(&text),
                doc: module_doc(&text),
                rel,
            }
        })
        .collect()
}

/// Whether a file is a test file (`tests.rs`, or under a `tests/` folder of `src/`).
fn is_test_file(rel: &str) -> bool {
    rel.ends_with("/tests.rs") || rel.contains("/tests/")
}

/// The byte ranges of `#[cfg(test)] mod ... { ... }` blocks.
fn test_blocks(code: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("#[cfg(test)]") {
        let at = from + k;
        from = at + 1;
        let rest = &code[at + "#[cfg(test)]".len()..];
        let trimmed = rest.trim_start();
        if !(trimmed.starts_with("mod ") || trimmed.starts_with("pub mod ")) {
            continue;
        }
        let Some(open) = rest.find(['{', ';']) else {
            continue;
        };
        if rest.as_bytes()[open] == b';' {
            continue;
        }
        let start = at + "#[cfg(test)]".len() + open;
        if let Some(end) = matching_brace(code, start) {
            out.push((at, end));
        }
    }
    out
}

/// The byte index of the `}` that closes the `{` at `open`.
fn matching_brace(code: &str, open: usize) -> Option<usize> {
    let mut depth = 0usize;
    for (k, b) in code.as_bytes()[open..].iter().enumerate() {
        match b {
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(open + k);
                }
            }
            _ => {}
        }
    }
    None
}

/// Lines of each function outside tests: `(lines, "file:line name")`.
fn function_lengths(files: &[SourceFile]) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for f in files.iter().filter(|f| !is_test_file(&f.rel)) {
        let tests = test_blocks(&f.code);
        let bytes = f.code.as_bytes();
        let mut from = 0;
        while let Some(k) = f.code[from..].find("fn ") {
            let at = from + k;
            from = at + 3;
            let word_start =
                at == 0 || !(bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
            if !word_start || tests.iter().any(|&(a, b)| at > a && at < b) {
                continue;
            }
            let name: String = f.code[at + 3..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if name.is_empty() {
                continue;
            }
            // the body: the first `{` before any `;` (a declaration without body has none)
            let rest = &f.code[at..];
            let Some(open) = rest.find(['{', ';']) else {
                continue;
            };
            if rest.as_bytes()[open] == b';' {
                continue;
            }
            let Some(close) = matching_brace(&f.code, at + open) else {
                continue;
            };
            let line = f.code[..at].matches('\n').count() + 1;
            let lines = f.code[at..=close].matches('\n').count() + 1;
            out.push((lines, format!("src/{}:{line} {name}", f.rel)));
        }
    }
    out.sort_by(|a, b| b.cmp(a));
    out
}

/// The dependency table of `src/lib.rs`: module -> what it may depend on.
fn dependency_table(lib_doc: &str) -> BTreeMap<String, BTreeSet<String>> {
    let mut table = BTreeMap::new();
    for line in lib_doc.lines() {
        let cells: Vec<&str> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        if cells.len() < 3 || !cells[0].starts_with("[`") {
            continue;
        }
        let module = cells[0]
            .trim_start_matches("[`")
            .trim_end_matches("`]")
            .to_string();
        let deps = cells[cells.len() - 1]
            .split(',')
            .map(|d| d.trim().trim_matches('`').to_string())
            .filter(|d| !d.is_empty() && d != "nothing")
            .collect();
        table.insert(module, deps);
    }
    table
}

/// The modules a `May depend on:` paragraph names (up to its first full stop, parentheses
/// aside), among `modules`. `None` when the doc has no such line.
fn doc_dependencies(doc: &str, modules: &BTreeSet<String>) -> Option<BTreeSet<String>> {
    let at = doc.find("May depend on:")?;
    let text = &doc[at + "May depend on:".len()..];
    let mut sentence = String::new();
    let mut depth = 0;
    for ch in text.chars() {
        match ch {
            '(' => depth += 1,
            ')' => depth -= 1,
            '.' if depth == 0 => break,
            _ if depth == 0 => sentence.push(ch),
            _ => {}
        }
    }
    let words: BTreeSet<String> = sentence
        .split(|c: char| !(c.is_alphanumeric() || c == '_'))
        .map(String::from)
        .collect();
    Some(modules.intersection(&words).cloned().collect())
}

/// The crate's top-level modules a file's code names (`crate::x`), its own aside.
fn used_modules(f: &SourceFile) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (k, _) in f.code.match_indices("crate::") {
        let name: String = f.code[k + 7..]
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if Some(&name) != f.module.first() {
            out.insert(name);
        }
    }
    out
}

fn top_level_files(files: &[SourceFile]) -> impl Iterator<Item = &SourceFile> {
    files
        .iter()
        .filter(|f| !f.rel.starts_with("bin/") && f.rel != "main.rs" && f.rel != "lib.rs")
}

#[test]
fn every_import_is_allowed_by_the_dependency_table() {
    let files = sources();
    let lib = std::fs::read_to_string(format!("{SRC}/lib.rs")).unwrap();
    let table = dependency_table(&module_doc(&lib));
    assert!(
        table.len() >= 10,
        "the table in src/lib.rs has {} rows",
        table.len()
    );
    let modules: BTreeSet<String> = table.keys().cloned().collect();
    let mut wrong = Vec::new();
    for f in top_level_files(&files) {
        let top = &f.module[0];
        let Some(allowed) = table.get(top) else {
            wrong.push(format!(
                "src/{}: module `{top}` is not in the table of src/lib.rs",
                f.rel
            ));
            continue;
        };
        let own = doc_dependencies(&f.doc, &modules);
        for used in used_modules(f) {
            if !allowed.contains(&used) {
                wrong.push(format!(
                    "src/{}: uses crate::{used}; `{top}` may depend on {allowed:?}",
                    f.rel
                ));
            } else if own.as_ref().is_some_and(|o| !o.contains(&used)) {
                wrong.push(format!(
                    "src/{}: uses crate::{used}; its doc says it may depend on {:?}",
                    f.rel,
                    own.as_ref().unwrap()
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the documented structure:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn each_module_doc_names_what_the_table_names() {
    let files = sources();
    let lib = std::fs::read_to_string(format!("{SRC}/lib.rs")).unwrap();
    let table = dependency_table(&module_doc(&lib));
    let modules: BTreeSet<String> = table.keys().cloned().collect();
    let mut wrong = Vec::new();
    for (module, allowed) in &table {
        let Some(f) = files.iter().find(|f| f.module == [module.clone()]) else {
            wrong.push(format!(
                "{module}: no src/{module}.rs or src/{module}/mod.rs"
            ));
            continue;
        };
        let named = doc_dependencies(&f.doc, &modules).map(|mut n| {
            n.remove(module);
            n
        });
        match named {
            None => wrong.push(format!("src/{}: no `May depend on:` line", f.rel)),
            Some(named) if &named != allowed => wrong.push(format!(
                "src/{}: its doc names {named:?}, src/lib.rs's table {allowed:?}",
                f.rel
            )),
            _ => {}
        }
    }
    assert!(
        wrong.is_empty(),
        "module docs disagree with src/lib.rs:\n{}",
        wrong.join("\n")
    );
}

/// The file a module path lives in, taking the longest prefix that is a file.
fn file_of<'a>(path: &[String], files: &'a BTreeMap<Vec<String>, usize>) -> Option<&'a usize> {
    (1..=path.len())
        .rev()
        .find_map(|n| files.get(&path[..n].to_vec()))
}

/// The paths a piece of code names from `crate::`, `super::` or `self::`, with `use` groups
/// expanded one level (`use super::{a::X, b}` names `super::a` and `super::b`).
fn named_paths(code: &str) -> Vec<Vec<String>> {
    let b = code.as_bytes();
    let ident = |from: usize| -> usize {
        let mut j = from;
        while j < b.len() && (b[j].is_ascii_alphanumeric() || b[j] == b'_') {
            j += 1;
        }
        j
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let boundary =
            i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b':');
        let end = ident(i);
        let word = &code[i..end];
        if !boundary
            || !matches!(word, "crate" | "super" | "self")
            || !code[end..].starts_with("::")
        {
            i = if end > i { end } else { i + 1 };
            continue;
        }
        let mut path = vec![word.to_string()];
        let mut j = end;
        while code[j..].starts_with("::") {
            let k = ident(j + 2);
            if k == j + 2 {
                break;
            }
            path.push(code[j + 2..k].to_string());
            j = k;
        }
        if code[j..].starts_with("::{")
            && let Some(close) = matching_brace(code, j + 2)
        {
            let group = &code[j + 3..close];
            let mut depth = 0;
            let mut start = 0;
            let mut items = Vec::new();
            for (k, ch) in group.char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        items.push(&group[start..k]);
                        start = k + 1;
                    }
                    _ => {}
                }
            }
            items.push(&group[start..]);
            for item in items {
                let name: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() && name != "self" {
                    let mut p = path.clone();
                    p.push(name);
                    out.push(p);
                }
            }
            j = close;
        }
        out.push(path);
        i = j.max(i + 1);
    }
    out
}

/// File-level edges inside modules: every `super::x`, `crate::m::x` or `self::x` path in a
/// file's code (nested test modules aside), to the file it names.
fn file_edges(files: &[SourceFile]) -> BTreeMap<usize, BTreeSet<usize>> {
    let index: BTreeMap<Vec<String>, usize> = files
        .iter()
        .enumerate()
        .map(|(k, f)| (f.module.clone(), k))
        .collect();
    let mut edges: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    for (k, f) in files.iter().enumerate() {
        if is_test_file(&f.rel) || f.module.is_empty() {
            continue;
        }
        let mut code = f.code.clone();
        for (a, b) in test_blocks(&f.code) {
            code.replace_range(a..=b, &" ".repeat(b - a + 1));
        }
        let is_mod_file = f.rel.ends_with("mod.rs");
        // `super` of a file `a/b.rs` is `a`; of `a/mod.rs` it is the crate
        let parent: Vec<String> = f.module[..f.module.len() - 1].to_vec();
        for mut segs in named_paths(&code) {
            let mut target: Vec<String> = match segs[0].as_str() {
                "crate" => vec![],
                "super" => parent.clone(),
                _ => f.module.clone(),
            };
            segs.remove(0);
            while segs.first().map(String::as_str) == Some("super") {
                segs.remove(0);
                target.pop();
            }
            target.extend(segs);
            let Some(&to) = file_of(&target, &index) else {
                continue;
            };
            let below = is_mod_file && files[to].module.starts_with(&f.module);
            if to != k && !below && files[to].module.first() == f.module.first() {
                edges.entry(k).or_default().insert(to);
            }
        }
    }
    edges
}

#[test]
fn no_file_level_import_cycle() {
    let files = sources();
    let edges = file_edges(&files);
    let mut cycles = Vec::new();
    for (&a, outs) in &edges {
        for &b in outs {
            // is there a way back from b to a?
            let mut seen = BTreeSet::from([b]);
            let mut stack = vec![b];
            let mut back = false;
            while let Some(x) = stack.pop() {
                if x == a {
                    back = true;
                    break;
                }
                for &y in edges.get(&x).into_iter().flatten() {
                    if seen.insert(y) {
                        stack.push(y);
                    }
                }
            }
            if back && a < b {
                cycles.push(format!("src/{} <-> src/{}", files[a].rel, files[b].rel));
            }
        }
    }
    assert!(
        cycles.is_empty(),
        "file-level import cycles:\n{}",
        cycles.join("\n")
    );
}

#[test]
fn functions_are_short() {
    let lengths = function_lengths(&sources());
    assert!(
        lengths.len() > 500,
        "only {} functions found: the scan is broken",
        lengths.len()
    );
    let too_long: Vec<_> = lengths.iter().filter(|(n, _)| *n > MAX_LINES).collect();
    let long: Vec<_> = lengths.iter().filter(|(n, _)| *n > LONG_LINES).collect();
    let show = |v: &[&(usize, String)]| {
        v.iter()
            .map(|(n, w)| format!("{n:5} {w}"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert!(
        too_long.is_empty(),
        "functions over {MAX_LINES} lines:\n{}",
        show(&too_long)
    );
    assert!(
        long.len() <= MAX_LONG,
        "{} functions over {LONG_LINES} lines (at most {MAX_LONG}):\n{}",
        long.len(),
        show(&long)
    );
}

#[test]
fn the_scanner_finds_what_it_should() {
    let code = blank(
        "fn a() {\n    let s = \"}{\"; // }\n    let c = '}';\n}\nfn b<'x>(v: &'x str) { }\n",
    );
    assert_eq!(code.matches('{').count(), 2, "{code}");
    let f = SourceFile {
        rel: "x/y.rs".into(),
        module: module_of("x/y.rs"),
        code,
        doc: String::new(),
    };
    let lengths = function_lengths(&[f]);
    assert_eq!(
        lengths,
        vec![
            (4, "src/x/y.rs:1 a".to_string()),
            (1, "src/x/y.rs:5 b".to_string())
        ]
    );
    let doc = "Things.\n\nMay depend on: planner (the `ast`), kb. Not skills.\n";
    let modules: BTreeSet<String> = ["planner", "kb", "skills", "world"]
        .map(String::from)
        .into();
    assert_eq!(
        doc_dependencies(doc, &modules),
        Some(["kb", "planner"].map(String::from).into())
    );
    assert_eq!(module_of("planner/mod.rs"), vec!["planner".to_string()]);
    assert_eq!(
        module_of("planner/heuristic.rs"),
        vec!["planner".to_string(), "heuristic".to_string()]
    );
}
