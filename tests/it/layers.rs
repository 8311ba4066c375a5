//! The library's top-level modules form one-way layers (src/lib.rs, "layers").
//!
//! Every `src/**/*.rs` file of the library is read; its `crate::X` paths (`use crate::X::…`,
//! `crate::{X, Y}`, `crate::X::f()` in code) and the `super::` paths that climb out of its
//! top-level module name the modules it uses. Comments and string literals are skipped: a doc
//! link is not a dependency. The test fails when
//!
//! - a module uses one that [`LAYERS`] does not allow it to (an upward or sideways reach),
//! - the graph of uses has a cycle (printed, with the line of each edge),
//! - two files use each other, directly or round a longer circle, also inside one module
//!   (a file's uses of the modules below it, its own children, are not counted: a parent owns
//!   and re-exports its children),
//! - a library module is missing from [`LAYERS`], or [`LAYERS`] itself is not one-way,
//! - a library file names `clap` other than in `#[derive(…, clap::ValueEnum)]` (the command line
//!   lives in `src/cli/`, the binary; an option enum may carry its spelling),
//! - a [`TEMPORARY`] allowance is no longer needed (then delete it: the table only tightens).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Each library module and the modules it may use, bottom layer first.
const LAYERS: &[(&str, &[&str])] = &[
    ("real", &[]),
    ("record", &[]),
    ("error", &[]),
    ("params", &["error"]),
    ("stats", &["params", "real", "error"]),
    ("model", &["stats", "params", "real", "error"]),
    ("integrate", &["model", "stats", "params", "real", "error"]),
    (
        "engine",
        &[
            "integrate",
            "stats",
            "model",
            "params",
            "real",
            "record",
            "error",
        ],
    ),
    (
        "output",
        &["engine", "stats", "model", "params", "record", "error"],
    ),
    (
        "sweep",
        &[
            "output",
            "engine",
            "integrate",
            "stats",
            "model",
            "params",
            "real",
            "record",
            "error",
        ],
    ),
];

/// Uses that break the layering and are allowed for now: (from, to, why). They are left out of
/// the cycle check. Each must still occur; delete a row once its use is gone.
const TEMPORARY: &[(&str, &str, &str)] = &[];

/// One use of module `to` by module `from`, seen at `file:line`.
#[derive(Debug, Clone)]
struct Use {
    to: String,
    at: String,
}

#[test]
fn the_library_modules_form_one_way_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let modules = declared_modules(&src.join("lib.rs"));
    let binary: BTreeSet<String> = declared_modules(&src.join("main.rs")).into_iter().collect();
    let uses = module_uses(&src, &modules, &binary);
    let mut faults = Vec::new();
    faults.extend(table_faults(&modules));
    faults.extend(edge_faults(&uses));
    if let Some(cycle) = find_cycle(&module_edges(&uses)) {
        faults.push(format!("a cycle between modules: {}", cycle.join(" → ")));
    }
    if let Some(cycle) = find_cycle(&file_edges(&src, &binary)) {
        faults.push(format!("a cycle between files: {}", cycle.join(" → ")));
    }
    faults.extend(clap_faults(&src, &binary));
    assert!(
        faults.is_empty(),
        "layering faults:\n  {}",
        faults.join("\n  ")
    );
}

/// The module names a crate root declares (`mod x;`, `pub mod x;`).
fn declared_modules(root: &Path) -> Vec<String> {
    let text = code_only(&std::fs::read_to_string(root).expect("crate root readable"));
    let tokens = tokens(&text);
    let mut out = Vec::new();
    for w in tokens.windows(3) {
        if w[0].text == "mod" && is_ident(&w[1].text) && w[2].text == ";" {
            out.push(w[1].text.clone());
        }
    }
    out
}

fn table_faults(modules: &[String]) -> Vec<String> {
    let mut faults = Vec::new();
    let rank: BTreeMap<&str, usize> = LAYERS
        .iter()
        .enumerate()
        .map(|(i, (m, _))| (*m, i))
        .collect();
    for m in modules {
        if !rank.contains_key(m.as_str()) {
            faults.push(format!(
                "module `{m}` is not in LAYERS: give it a row (which modules it may use)"
            ));
        }
    }
    for (i, (m, allowed)) in LAYERS.iter().enumerate() {
        if !modules.iter().any(|x| x == m) {
            faults.push(format!(
                "LAYERS names `{m}`, which src/lib.rs does not declare"
            ));
        }
        for a in *allowed {
            match rank.get(a) {
                Some(&j) if j < i => {}
                Some(_) => faults.push(format!(
                    "LAYERS lets `{m}` use `{a}`, which is not below it in the table"
                )),
                None => faults.push(format!("LAYERS lets `{m}` use unknown `{a}`")),
            }
        }
    }
    faults
}

fn edge_faults(uses: &BTreeMap<String, Vec<Use>>) -> Vec<String> {
    let mut faults = Vec::new();
    for (from, list) in uses {
        let allowed: &[&str] = LAYERS
            .iter()
            .find(|(m, _)| m == from)
            .map(|(_, a)| *a)
            .unwrap_or(&[]);
        let mut seen = BTreeSet::new();
        for u in list {
            let temporary = TEMPORARY.iter().any(|(f, t, _)| f == from && *t == u.to);
            if !allowed.contains(&u.to.as_str()) && !temporary && seen.insert(u.to.clone()) {
                faults.push(format!(
                    "`{from}` may not use `{}` (at {}; LAYERS allows {:?})",
                    u.to, u.at, allowed
                ));
            }
        }
    }
    for (from, to, why) in TEMPORARY {
        let used = uses
            .get(*from)
            .is_some_and(|l| l.iter().any(|u| u.to == *to));
        if !used {
            faults.push(format!(
                "TEMPORARY allows `{from}` → `{to}` ({why}), but it is gone: delete that row"
            ));
        }
    }
    faults
}

/// The graph of module uses, TEMPORARY edges left out: from → (to → where first seen).
fn module_edges(uses: &BTreeMap<String, Vec<Use>>) -> BTreeMap<String, BTreeMap<String, String>> {
    uses.iter()
        .map(|(from, list)| {
            let mut to = BTreeMap::new();
            for u in list {
                if !TEMPORARY.iter().any(|(f, t, _)| f == from && *t == u.to) {
                    to.entry(u.to.clone()).or_insert(u.at.clone());
                }
            }
            (from.clone(), to)
        })
        .collect()
}

/// A cycle of a graph (from → (to → where the edge is seen)), each edge with where it is seen.
fn find_cycle(edges: &BTreeMap<String, BTreeMap<String, String>>) -> Option<Vec<String>> {
    let edges: BTreeMap<&str, BTreeMap<&str, &str>> = edges
        .iter()
        .map(|(from, to)| {
            let to = to.iter().map(|(t, at)| (t.as_str(), at.as_str())).collect();
            (from.as_str(), to)
        })
        .collect();
    // Depth-first search; a back edge closes a cycle.
    fn visit<'a>(
        n: &'a str,
        edges: &BTreeMap<&'a str, BTreeMap<&'a str, &'a str>>,
        state: &mut BTreeMap<&'a str, u8>,
        path: &mut Vec<&'a str>,
    ) -> Option<Vec<String>> {
        state.insert(n, 1);
        path.push(n);
        for (&m, _) in edges.get(n).into_iter().flatten() {
            match state.get(m).copied().unwrap_or(0) {
                1 => {
                    let start = path.iter().position(|&p| p == m).expect("on the path");
                    let mut cycle: Vec<&str> = path[start..].to_vec();
                    cycle.push(m);
                    return Some(
                        cycle
                            .windows(2)
                            .map(|w| format!("{} ({})", w[0], edges[w[0]][w[1]]))
                            .chain(std::iter::once(m.to_string()))
                            .collect(),
                    );
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(n, 2);
        None
    }
    let mut state = BTreeMap::new();
    for &n in edges.keys() {
        if state.get(n).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, &edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// `clap` in a library file beyond `derive(…, clap::ValueEnum)` on an enum: the library's option
/// enums carry their command-line spelling (so that it is written once), but the command line
/// itself (parsers, arguments, commands) lives in `src/cli/`.
fn clap_faults(src: &Path, binary: &BTreeSet<String>) -> Vec<String> {
    library_files(src, binary)
        .into_iter()
        .filter_map(|file| {
            let text = code_only(&std::fs::read_to_string(&file).expect("readable"));
            clap_use_line(&text).map(|line| {
                format!(
                    "{}:{line}: `clap` in the library beyond `derive(clap::ValueEnum)` (keep the \
                     command line in src/cli/)",
                    rel(src, &file)
                )
            })
        })
        .collect()
}

/// The first line of `code` that names `clap` other than as `clap::ValueEnum` in a derive.
fn clap_use_line(code: &str) -> Option<usize> {
    let t = tokens(code);
    let text_at = |k: usize| t.get(k).map(|t| t.text.as_str());
    t.iter().enumerate().find_map(|(i, token)| {
        let value_enum =
            text_at(i + 1) == Some("::") && text_at(i + 2) == Some("ValueEnum") && in_derive(&t, i);
        (token.text == "clap" && !value_enum).then_some(token.line)
    })
}

/// Whether token `i` stands inside a `#[derive(…)]` list.
fn in_derive(t: &[Token], i: usize) -> bool {
    let mut k = i;
    while k > 0 {
        k -= 1;
        match t[k].text.as_str() {
            "(" => return k > 0 && t[k - 1].text == "derive",
            ")" | ";" | "{" | "}" => return false,
            _ => {}
        }
    }
    false
}

/// The library's files: every `src/**/*.rs` but the crate roots and the binary's modules.
fn library_files(src: &Path, binary: &BTreeSet<String>) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .expect("src readable")
            .map(|e| e.expect("entry").path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    let mut all = Vec::new();
    walk(src, &mut all);
    all.into_iter()
        .filter(|p| {
            let top = top_module(src, p);
            !matches!(top.as_str(), "lib" | "main") && !binary.contains(&top)
        })
        .collect()
}

fn rel(src: &Path, file: &Path) -> String {
    format!(
        "src/{}",
        file.strip_prefix(src).expect("under src").display()
    )
}

/// The top-level module of a file: `src/x.rs` and `src/x/**` are `x`.
fn top_module(src: &Path, file: &Path) -> String {
    let first = file
        .strip_prefix(src)
        .expect("under src")
        .components()
        .next()
        .expect("a component");
    let name = first.as_os_str().to_string_lossy();
    name.strip_suffix(".rs").unwrap_or(&name).to_string()
}

/// How deep a file's module is: `src/x.rs`, `src/x/mod.rs` → 1, `src/x/y.rs` → 2, ….
fn file_depth(src: &Path, file: &Path) -> usize {
    let parts = file
        .strip_prefix(src)
        .expect("under src")
        .components()
        .count();
    if file.file_name().is_some_and(|n| n == "mod.rs") {
        parts - 1
    } else {
        parts
    }
}

/// Every library module's uses of the others.
fn module_uses(
    src: &Path,
    modules: &[String],
    binary: &BTreeSet<String>,
) -> BTreeMap<String, Vec<Use>> {
    let mut uses: BTreeMap<String, Vec<Use>> = BTreeMap::new();
    for file in library_files(src, binary) {
        let from = top_module(src, &file);
        let text = code_only(&std::fs::read_to_string(&file).expect("readable"));
        let found = paths_out_of(&tokens(&text), file_depth(src, &file));
        let list = uses.entry(from.clone()).or_default();
        for (to, line) in found {
            if to != from && modules.contains(&to) {
                list.push(Use {
                    to,
                    at: format!("{}:{line}", rel(src, &file)),
                });
            }
        }
    }
    uses
}

/// The module path of a file: `src/x.rs`, `src/x/mod.rs` → `[x]`, `src/x/y.rs` → `[x, y]`.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let mut parts: Vec<String> = file
        .strip_prefix(src)
        .expect("under src")
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// The graph of uses between library files (`src/output/store.rs` → `src/output/parts.rs`), with
/// where each edge is first seen. A path is resolved to the deepest file that its segments name
/// (`crate::output::store::Store` → `src/output/store.rs`, `super::OutputError` from there →
/// `src/output/mod.rs`). A file's uses of its own children are left out.
fn file_edges(src: &Path, binary: &BTreeSet<String>) -> BTreeMap<String, BTreeMap<String, String>> {
    let files = library_files(src, binary);
    let by_module: BTreeMap<Vec<String>, String> = files
        .iter()
        .map(|f| (module_path(src, f), rel(src, f)))
        .collect();
    let mut edges: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for file in &files {
        let from = module_path(src, file);
        let from_name = rel(src, file);
        let text = code_only(&std::fs::read_to_string(file).expect("readable"));
        let out = edges.entry(from_name.clone()).or_default();
        for (path, line) in absolute_paths(&tokens(&text), &from) {
            let Some(target) = (0..=path.len())
                .rev()
                .find(|&k| by_module.contains_key(&path[..k]))
                .map(|k| &path[..k])
            else {
                continue;
            };
            // The file itself, or one of its children (`target` below `from`): not an edge.
            if target.starts_with(&from) {
                continue;
            }
            out.entry(by_module[target].clone())
                .or_insert(format!("{from_name}:{line}"));
        }
    }
    edges
}

/// Every `crate::…`, `super::…` and `self::…` path in `tokens`, written out from the crate root
/// for a file of module path `module` (inline `mod m { … }` blocks extend it), with its line.
/// Groups are expanded: `super::{a::B, c}` from `[x, y]` gives `[x, a, B]` and `[x, c]`.
fn absolute_paths(tokens: &[Token], module: &[String]) -> Vec<(Vec<String>, usize)> {
    let mut out = Vec::new();
    // Braces opened so far, with the name of the module where a `mod m {` opened one.
    let mut braces: Vec<Option<String>> = Vec::new();
    let mut i = 0;
    while i < tokens.len() {
        let t = tokens[i].text.as_str();
        match t {
            "{" => {
                let is_mod = i >= 2 && tokens[i - 2].text == "mod" && is_ident(&tokens[i - 1].text);
                braces.push(is_mod.then(|| tokens[i - 1].text.clone()));
            }
            "}" => {
                braces.pop();
            }
            _ => {}
        }
        let starts_path = (i == 0 || tokens[i - 1].text != "::")
            && tokens.get(i + 1).is_some_and(|n| n.text == "::");
        if starts_path && matches!(t, "crate" | "super" | "self") {
            let mut here: Vec<String> = module.to_vec();
            here.extend(braces.iter().flatten().cloned());
            let mut j = i;
            let base = match t {
                "crate" => {
                    j += 2;
                    Vec::new()
                }
                "self" => {
                    j += 2;
                    here
                }
                _ => {
                    while tokens.get(j).is_some_and(|n| n.text == "super")
                        && tokens.get(j + 1).is_some_and(|n| n.text == "::")
                    {
                        here.pop();
                        j += 2;
                    }
                    here
                }
            };
            for tail in path_tails(tokens, j) {
                let mut path = base.clone();
                path.extend(tail);
                out.push((path, tokens[i].line));
            }
        }
        i += 1;
    }
    out
}

/// The paths that start at `tokens[j]`: `a::b::C`, or each item of a `{ … }` group, nested
/// groups expanded (`self` in a group is the group's own prefix, `*` ends a path).
fn path_tails(tokens: &[Token], j: usize) -> Vec<Vec<String>> {
    let Some(t) = tokens.get(j) else {
        return vec![Vec::new()];
    };
    if t.text == "{" {
        let mut out = Vec::new();
        let (mut level, mut item_start) = (0, Some(j + 1));
        for (k, t) in tokens.iter().enumerate().skip(j + 1) {
            match t.text.as_str() {
                "{" => level += 1,
                "}" if level == 0 => break,
                "}" => level -= 1,
                "," if level == 0 => item_start = Some(k + 1),
                _ => {}
            }
            if let Some(start) = item_start.take() {
                if tokens.get(start).is_some_and(|n| n.text == "self") {
                    out.push(Vec::new());
                } else {
                    out.extend(path_tails(tokens, start));
                }
            }
        }
        return out;
    }
    if !is_ident(&t.text) || t.text == "self" {
        return vec![Vec::new()];
    }
    let head = t.text.clone();
    if tokens.get(j + 1).is_some_and(|n| n.text == "::") {
        path_tails(tokens, j + 2)
            .into_iter()
            .map(|mut tail| {
                tail.insert(0, head.clone());
                tail
            })
            .collect()
    } else {
        vec![vec![head]]
    }
}

#[derive(Debug, Clone)]
struct Token {
    text: String,
    line: usize,
}

fn is_ident(s: &str) -> bool {
    s.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
}

/// Identifiers, `::` and single punctuation characters, with their line numbers.
fn tokens(code: &str) -> Vec<Token> {
    let chars: Vec<char> = code.chars().collect();
    let (mut out, mut line, mut i) = (Vec::new(), 1, 0);
    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c.is_alphanumeric() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            out.push(Token { text, line });
        } else if c == ':' && chars.get(i + 1) == Some(&':') {
            out.push(Token {
                text: "::".into(),
                line,
            });
            i += 2;
        } else {
            out.push(Token {
                text: c.to_string(),
                line,
            });
            i += 1;
        }
    }
    out
}

/// The top-level modules that paths in `tokens` name outside their own module, with the line:
/// `crate::X`, `crate::{X, …}`, and `super::…::X` chains that climb to the crate root from a
/// module `depth` levels down (inline `mod m { … }` blocks count as levels).
fn paths_out_of(tokens: &[Token], depth: usize) -> Vec<(String, usize)> {
    let mut out = Vec::new();
    // Braces opened so far, true where a `mod m {` opened it.
    let mut braces: Vec<bool> = Vec::new();
    let mut i = 0;
    while i < tokens.len() {
        let t = tokens[i].text.as_str();
        match t {
            "{" => {
                let is_mod = i >= 2 && tokens[i - 2].text == "mod" && is_ident(&tokens[i - 1].text);
                braces.push(is_mod);
            }
            "}" => {
                braces.pop();
            }
            _ => {}
        }
        let here = depth + braces.iter().filter(|m| **m).count();
        let at_root = if t == "crate"
            || t == "$" && tokens.get(i + 1).is_some_and(|n| n.text == "crate")
        {
            let skip = if t == "$" { 2 } else { 1 };
            (tokens.get(i + skip).map(|n| n.text.as_str()) == Some("::")).then_some(i + skip + 1)
        } else if t == "super" && (i == 0 || tokens[i - 1].text != "::") {
            let mut j = i;
            let mut climbs = 0;
            while tokens.get(j).is_some_and(|n| n.text == "super")
                && tokens.get(j + 1).is_some_and(|n| n.text == "::")
            {
                climbs += 1;
                j += 2;
            }
            (climbs == here).then_some(j)
        } else {
            None
        };
        if let Some(j) = at_root {
            out.extend(first_segments(tokens, j));
        }
        i += 1;
    }
    out
}

/// The first path segments at `tokens[j]`: one identifier, or each item of a `{ … }` group.
fn first_segments(tokens: &[Token], j: usize) -> Vec<(String, usize)> {
    let Some(t) = tokens.get(j) else {
        return Vec::new();
    };
    if is_ident(&t.text) {
        return vec![(t.text.clone(), t.line)];
    }
    if t.text == "*" {
        return vec![("*".into(), t.line)];
    }
    if t.text != "{" {
        return Vec::new();
    }
    let (mut out, mut level, mut expect_item) = (Vec::new(), 0, true);
    for t in &tokens[j + 1..] {
        match t.text.as_str() {
            "{" => level += 1,
            "}" if level == 0 => break,
            "}" => level -= 1,
            "," if level == 0 => expect_item = true,
            s if expect_item && level == 0 && is_ident(s) => {
                out.push((s.to_string(), t.line));
                expect_item = false;
            }
            _ => expect_item = false,
        }
    }
    out
}

/// `text` with comments, string and character literals blanked out (newlines kept).
fn code_only(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |out: &mut String, s: &[char]| {
        for ch in s {
            out.push(if *ch == '\n' { '\n' } else { ' ' });
        }
    };
    let mut i = 0;
    while i < c.len() {
        let rest = &c[i..];
        let ident_before = i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_');
        let end = if rest.starts_with(&['/', '/']) {
            // to the end of the line
            rest.iter().position(|&ch| ch == '\n').unwrap_or(rest.len())
        } else if rest.starts_with(&['/', '*']) {
            let (mut level, mut k) = (0, 0);
            while k < rest.len() {
                if rest[k..].starts_with(&['/', '*']) {
                    level += 1;
                    k += 2;
                } else if rest[k..].starts_with(&['*', '/']) {
                    level -= 1;
                    k += 2;
                    if level == 0 {
                        break;
                    }
                } else {
                    k += 1;
                }
            }
            k
        } else if !ident_before && raw_string_start(rest).is_some() {
            let (hashes, open) = raw_string_start(rest).expect("checked");
            let close: Vec<char> = std::iter::once('"')
                .chain(std::iter::repeat_n('#', hashes))
                .collect();
            let body = &rest[open..];
            open + (0..body.len())
                .find(|&k| body[k..].starts_with(&close))
                .map(|k| k + close.len())
                .unwrap_or(body.len())
        } else if rest[0] == '"' || (!ident_before && rest.starts_with(&['b', '"'])) {
            let mut k = if rest[0] == '"' { 1 } else { 2 };
            while k < rest.len() && rest[k] != '"' {
                k += if rest[k] == '\\' { 2 } else { 1 };
            }
            k + 1
        } else if rest[0] == '\'' {
            // A character literal ('x', '\n', '\u{..}'); otherwise a lifetime or label.
            if rest.get(1) == Some(&'\\') {
                2 + rest[2..].iter().position(|&ch| ch == '\'').unwrap_or(0) + 1
            } else if rest.get(2) == Some(&'\'') {
                3
            } else {
                0
            }
        } else {
            0
        };
        if end == 0 {
            out.push(c[i]);
            i += 1;
        } else {
            let end = end.min(rest.len());
            blank(&mut out, &rest[..end]);
            i += end;
        }
    }
    out
}

/// `r"`, `r#"`, `br##"` …: the number of `#` and the length of the opening.
fn raw_string_start(s: &[char]) -> Option<(usize, usize)> {
    let mut k = 0;
    if s.first() == Some(&'b') {
        k += 1;
    }
    if s.get(k) != Some(&'r') {
        return None;
    }
    k += 1;
    let hashes = s[k..].iter().take_while(|&&ch| ch == '#').count();
    k += hashes;
    (s.get(k) == Some(&'"')).then_some((hashes, k + 1))
}

/// The scanner itself: each kind of path it must see, and what it must not take for one.
#[test]
fn the_scanner_finds_crate_and_super_paths_and_skips_comments_and_strings() {
    let code = r##"
use crate::params::Params;
use crate::{model::catenary, stats};
// use crate::engine::Hidden;
/* crate::sweep:: in a /* nested */ block */
const S: &str = "crate::output::x";
const R: &str = r#"crate::output::y"#;
const C: char = '"';
fn f<'a>(x: &'a str) -> usize { crate::integrate::g(x) }
mod inner {
    use super::super::error::E;
    use super::Local;
}
"##;
    let found: BTreeSet<String> = paths_out_of(&tokens(&code_only(code)), 1)
        .into_iter()
        .map(|(m, _)| m)
        .collect();
    let want: BTreeSet<String> = ["params", "model", "stats", "integrate", "error"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(found, want);
    // From a file one level down (src/x/y.rs), `super::` stays in x and `super::super::` leaves.
    let nested = "use super::sibling::A;\nuse super::super::engine::B;\n";
    let found: Vec<String> = paths_out_of(&tokens(nested), 2)
        .into_iter()
        .map(|(m, _)| m)
        .collect();
    assert_eq!(found, vec!["engine".to_string()]);
}

/// The file-level scanner: paths written out from the crate root, groups expanded.
#[test]
fn the_file_scanner_writes_paths_out_from_the_crate_root() {
    let code = r##"
use super::merge::{merge, MergeOutcome};
use super::parts::{self, check::{one, two}};
use crate::record::hash8;
// use super::hidden::X;
fn f() { super::write_atomically(); self::g(); }
mod tests {
    use super::*;
    use super::super::parquet::read;
}
"##;
    let module = ["output".to_string(), "store".to_string()];
    let found: Vec<String> = absolute_paths(&tokens(&code_only(code)), &module)
        .into_iter()
        .map(|(p, _)| p.join("::"))
        .collect();
    let want = [
        "output::merge::merge",
        "output::merge::MergeOutcome",
        "output::parts",
        "output::parts::check::one",
        "output::parts::check::two",
        "record::hash8",
        "output::write_atomically",
        "output::store::g",
        "output::store",
        "output::parquet::read",
    ];
    assert_eq!(found, want);
}

#[test]
fn the_clap_rule_allows_a_value_enum_derive_only() {
    assert_eq!(
        clap_use_line("#[derive(Debug, Clone, clap::ValueEnum)]\npub enum A { B }\n"),
        None
    );
    assert_eq!(clap_use_line("use clap::Parser;\n"), Some(1));
    assert_eq!(
        clap_use_line("\nfn f() { clap::ValueEnum::value_variants(); }"),
        Some(2)
    );
    assert_eq!(clap_use_line("#[derive(clap::Args)]\nstruct S;"), Some(1));
}
