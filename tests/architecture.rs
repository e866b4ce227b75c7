//! The one-way data flow of `src/`, checked over its import paths: every `use crate::...` /
//! `use super::...` and every inline `crate::...` / `super::...` path of every `src/**/*.rs`
//! is resolved to the file that defines it (through the re-exports of `mod.rs` / `lib.rs`),
//! and no import may run from a stage up to a later one, nor may files import each other in a
//! circle. Unit-test modules (`#[cfg(test)] mod`) are not part of the library and may reach
//! across it (a test oracle). The stages, in order (docs/architecture.md): `source` and `diag` (foundations) <
//! `syntax` < `sema` < `ir` < `driver` < `sim` < `exec` < `rl` < `report` < `sweep` < `lsp` < the binary
//! (`main.rs`, `cli/`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Rank of a stage: an import may only go to the same or a lower rank.
fn stage_rank(file: &str) -> usize {
    let top = file
        .split('/')
        .next()
        .unwrap_or(file)
        .trim_end_matches(".rs");
    let order: &[&[&str]] = &[
        &["source", "diag"],
        &["syntax"],
        &["sema"],
        &["ir"],
        &["driver"],
        &["sim"],
        &["exec"],
        &["rl"],
        &["report"],
        // grids of training runs, merged with the report's statistics and figures
        &["sweep"],
        // the language server: a front end to the driver, like the binary
        &["lsp"],
        &["main", "cli"],
    ];
    order
        .iter()
        .position(|names| names.contains(&top))
        .unwrap_or_else(|| panic!("src/{file}: no stage for `{top}`: add it to stage_rank"))
}

/// Whether the file belongs to the binary (`main.rs`, `cli/`), whose `crate` is not the
/// library's and which reaches the library as `cvc::`.
fn in_binary(file: &str) -> bool {
    file == "main.rs" || file.starts_with("cli/")
}

/// Every `.rs` file under `dir`, as a path relative to `root` with `/` separators.
fn rust_files(root: &Path, dir: &Path, out: &mut Vec<String>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("readable src/")
        .map(|e| e.expect("dir entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(root, &p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            let rel = p.strip_prefix(root).expect("under src/");
            let parts: Vec<String> = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            out.push(parts.join("/"));
        }
    }
}

/// The module path a file defines (`exec/compile.rs` -> `exec::compile`, `exec/mod.rs` ->
/// `exec`, `lib.rs` -> ``); binary files get the prefix `bin` (`cli/run.rs` -> `bin::cli::run`).
fn module_of(file: &str) -> Vec<String> {
    let mut segs: Vec<String> = file
        .trim_end_matches(".rs")
        .split('/')
        .map(str::to_string)
        .collect();
    if segs
        .last()
        .is_some_and(|s| s == "mod" || s == "lib" || s == "main")
    {
        segs.pop();
    }
    if in_binary(file) {
        segs.insert(0, "bin".to_string());
    }
    segs
}

/// The source with comments, string and character literals blanked out (lengths kept), so
/// paths in docs and messages are not read as imports.
fn code_only(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < c.len() {
        let at = |k: usize| c.get(k).copied().unwrap_or('\0');
        if c[i] == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            loop {
                if i >= c.len() {
                    break;
                }
                if c[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(if c[i] == '\n' { '\n' } else { ' ' });
                    i += 1;
                }
            }
        } else if c[i] == 'r' && (at(i + 1) == '"' || (at(i + 1) == '#' && at(i + 2) != '[')) {
            // A raw string r"..." / r#"..."#: it ends at a quote followed by as many hashes.
            let mut j = i + 1;
            let mut hashes = 0;
            while at(j) == '#' {
                hashes += 1;
                j += 1;
            }
            if at(j) != '"' {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            while j < c.len() && !(c[j] == '"' && (1..=hashes).all(|h| at(j + h) == '#')) {
                j += 1;
            }
            let end = (j + 1 + hashes).min(c.len());
            out.extend(
                c[i..end]
                    .iter()
                    .map(|&x| if x == '\n' { '\n' } else { ' ' }),
            );
            i = end;
        } else if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(c.len());
            out.extend(
                c[i..end]
                    .iter()
                    .map(|&x| if x == '\n' { '\n' } else { ' ' }),
            );
            i = end;
        } else if c[i] == '\'' && at(i + 1) == '\\' {
            // An escaped character literal ('\n', '\'', '\u{..}'): skip the escaped character.
            let mut j = i + 3;
            while j < c.len() && c[j] != '\'' {
                j += 1;
            }
            let end = (j + 1).min(c.len());
            out.extend(std::iter::repeat_n(' ', end - i));
            i = end;
        } else if c[i] == '\'' && at(i + 2) == '\'' {
            out.push_str("   ");
            i += 3;
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// One path found in a file: its segments as written, and the inline modules (`mod tests {`)
/// around it, which `super::` climbs out of first.
struct PathRef {
    segs: Vec<String>,
    inline_depth: usize,
    /// The line it is written on (1-based).
    line: usize,
}

fn is_ident(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// Expands a use tree (`a::{b, c::{d, e as f}, *}`) into full paths.
fn expand_use_tree(tree: &str, prefix: &[String], out: &mut Vec<Vec<String>>) {
    let tree = tree.trim();
    if tree.is_empty() {
        return;
    }
    if let Some(open) = tree.find('{') {
        let head = tree[..open].trim().trim_end_matches("::");
        let mut base = prefix.to_vec();
        base.extend(
            head.split("::")
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_string),
        );
        let inner = &tree[open + 1..tree.rfind('}').expect("balanced use tree")];
        let mut depth = 0;
        let mut start = 0;
        for (k, ch) in inner.char_indices() {
            match ch {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    expand_use_tree(&inner[start..k], &base, out);
                    start = k + 1;
                }
                _ => {}
            }
        }
        expand_use_tree(&inner[start..], &base, out);
    } else {
        let path = tree.split(" as ").next().unwrap_or(tree);
        let mut full = prefix.to_vec();
        full.extend(
            path.split("::")
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_string),
        );
        out.push(full);
    }
}

/// What one file says: the paths it imports (use lines and inline paths) and, for a
/// `mod.rs` / `lib.rs`, what it re-exports from its child modules by name or by glob.
#[derive(Default)]
struct FileScan {
    paths: Vec<PathRef>,
    /// Re-exported name -> the path it stands for (relative to the file's module).
    reexports: BTreeMap<String, Vec<String>>,
    /// `pub use child::*` targets.
    globs: Vec<Vec<String>>,
    /// Names the file itself defines (`fn`, `struct`, ...), which win over a glob.
    defines: BTreeSet<String>,
}

fn scan(src: &str, children: &BTreeSet<String>) -> FileScan {
    let code = code_only(src);
    let c: Vec<char> = code.chars().collect();
    let mut fs = FileScan::default();
    // Braces that opened an inline `mod name {`, by depth, and whether it is `#[cfg(test)]`.
    let mut brace_depth = 0usize;
    let mut inline_mods: Vec<(usize, bool)> = Vec::new();
    let mut pending_mod: Option<bool> = None;
    let mut line = 1;
    let mut i = 0;
    let word_at = |i: usize| -> String { c[i..].iter().take_while(|&&ch| is_ident(ch)).collect() };
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
        }
        let starts_word = is_ident(ch) && (i == 0 || !is_ident(c[i - 1]) && c[i - 1] != ':');
        if ch == '{' {
            brace_depth += 1;
            if let Some(test) = pending_mod.take() {
                inline_mods.push((brace_depth, test));
            }
            i += 1;
            continue;
        }
        if ch == ';' {
            pending_mod = None;
        }
        if ch == '}' {
            if inline_mods.last().map(|m| m.0) == Some(brace_depth) {
                inline_mods.pop();
            }
            brace_depth = brace_depth.saturating_sub(1);
            i += 1;
            continue;
        }
        if !starts_word {
            i += 1;
            continue;
        }
        let w = word_at(i);
        let next_word = |from: usize| -> (String, usize) {
            let mut j = from;
            while j < c.len() && c[j].is_whitespace() {
                j += 1;
            }
            (word_at(j), j)
        };
        match w.as_str() {
            "mod" => {
                let before: String = c[..i].iter().collect();
                pending_mod = Some(before.trim_end().ends_with("#[cfg(test)]"));
                i += w.len();
            }
            "fn" | "struct" | "enum" | "type" | "const" | "static" | "trait" | "union" => {
                let (name, _) = next_word(i + w.len());
                if brace_depth == 0 {
                    fs.defines.insert(name);
                }
                i += w.len();
            }
            "use" => {
                let end = (i..c.len()).find(|&k| c[k] == ';').unwrap_or(c.len());
                let tree: String = c[i + 3..end].iter().collect();
                let is_pub = {
                    let before: String = c[i.saturating_sub(12)..i].iter().collect();
                    before.trim_end().ends_with("pub") || before.trim_end().ends_with(')')
                };
                let in_test = inline_mods.iter().any(|m| m.1);
                let mut paths = Vec::new();
                expand_use_tree(&tree, &[], &mut paths);
                for p in paths {
                    let first = p.first().cloned().unwrap_or_default();
                    if is_pub && inline_mods.is_empty() && children.contains(&first) {
                        let name = p.last().cloned().unwrap_or_default();
                        if name == "*" {
                            fs.globs.push(p[..p.len() - 1].to_vec());
                        } else {
                            fs.reexports.insert(name, p);
                        }
                    } else if !in_test {
                        fs.paths.push(PathRef {
                            segs: p,
                            inline_depth: inline_mods.len(),
                            line,
                        });
                    }
                }
                line += c[i..end].iter().filter(|&&ch| ch == '\n').count();
                i = end;
            }
            "crate" | "super" | "cvc" if c.get(i + w.len()) == Some(&':') => {
                let mut segs = vec![w.clone()];
                let mut j = i + w.len();
                while c.get(j) == Some(&':') && c.get(j + 1) == Some(&':') {
                    j += 2;
                    let s = word_at(j);
                    if s.is_empty() {
                        break;
                    }
                    j += s.len();
                    segs.push(s);
                }
                if !inline_mods.iter().any(|m| m.1) {
                    fs.paths.push(PathRef {
                        segs,
                        inline_depth: inline_mods.len(),
                        line,
                    });
                }
                i = j;
            }
            _ => i += w.len(),
        }
    }
    fs
}

struct Tree {
    /// Module path -> file.
    files_by_module: BTreeMap<Vec<String>, String>,
    scans: BTreeMap<String, FileScan>,
}

impl Tree {
    /// The file defining `path` (absolute module path + item), following re-exports.
    fn resolve(&self, path: &[String], hops: usize) -> Option<String> {
        let mut k = path.len();
        while k > 0 && !self.files_by_module.contains_key(&path[..k]) {
            k -= 1;
        }
        let file = self.files_by_module.get(&path[..k])?.clone();
        let (Some(name), Some(scan)) = (path.get(k), self.scans.get(&file)) else {
            return Some(file);
        };
        if hops > 8 {
            return Some(file);
        }
        let module = &path[..k];
        let target = if let Some(re) = scan.reexports.get(name) {
            Some([module, &re[..], &path[k + 1..]].concat())
        } else if !scan.defines.contains(name) && !scan.globs.is_empty() {
            // The glob whose module defines the name, else the first.
            let defined_in = |g: &Vec<String>| {
                let m = [module, &g[..]].concat();
                self.files_by_module
                    .get(&m)
                    .and_then(|f| self.scans.get(f))
                    .is_some_and(|s| s.defines.contains(name))
            };
            let g = scan
                .globs
                .iter()
                .find(|g| defined_in(g))
                .unwrap_or(&scan.globs[0]);
            Some([module, &g[..], &path[k..]].concat())
        } else {
            None
        };
        match target {
            Some(t) => self.resolve(&t, hops + 1).or(Some(file)),
            None => Some(file),
        }
    }
}

/// Every import edge (importing file, imported file) with a line it is written on.
fn import_edges() -> BTreeMap<(String, String), usize> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&root, &root, &mut files);
    let files_by_module: BTreeMap<Vec<String>, String> =
        files.iter().map(|f| (module_of(f), f.clone())).collect();
    let mut scans = BTreeMap::new();
    for f in &files {
        let m = module_of(f);
        let children: BTreeSet<String> = files_by_module
            .keys()
            .filter(|k| k.len() == m.len() + 1 && k.starts_with(&m))
            .map(|k| k[m.len()].clone())
            .collect();
        let src = std::fs::read_to_string(root.join(f)).expect("readable source");
        scans.insert(f.clone(), scan(&src, &children));
    }
    let tree = Tree {
        files_by_module,
        scans,
    };
    let mut edges = BTreeMap::new();
    for f in &files {
        let module = module_of(f);
        for p in &tree.scans[f].paths {
            // The module the path is written in: the file's, plus its inline modules.
            let mut here = module.clone();
            here.extend((0..p.inline_depth).map(|_| "(inline)".to_string()));
            let mut segs = p.segs.iter().peekable();
            let absolute: Vec<String> = match segs.peek().map(|s| s.as_str()) {
                Some("crate") if in_binary(f) => {
                    segs.next();
                    ["bin".to_string()]
                        .into_iter()
                        .chain(segs.cloned())
                        .collect()
                }
                Some("crate") | Some("cvc") => {
                    segs.next();
                    segs.cloned().collect()
                }
                Some("super") => {
                    while segs.peek().map(|s| s.as_str()) == Some("super") {
                        segs.next();
                        here.pop();
                    }
                    here.retain(|s| s != "(inline)");
                    here.into_iter().chain(segs.cloned()).collect()
                }
                Some("self") => {
                    segs.next();
                    here.retain(|s| s != "(inline)");
                    here.into_iter().chain(segs.cloned()).collect()
                }
                // Another crate (std, serde, ...) or a child module of a `mod.rs`.
                _ => continue,
            };
            let Some(target) = tree.resolve(&absolute, 0) else {
                continue;
            };
            if &target != f && target != "lib.rs" && target != "main.rs" {
                edges.entry((f.clone(), target)).or_insert(p.line);
            }
        }
    }
    edges
}

/// Files in circles: the strongly connected components of more than one file (Tarjan).
fn circles(edges: &BTreeSet<(String, String)>) -> Vec<BTreeSet<String>> {
    let mut nodes: BTreeSet<&str> = BTreeSet::new();
    let mut next: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for (a, b) in edges {
        nodes.insert(a);
        nodes.insert(b);
        next.entry(a.as_str()).or_default().push(b.as_str());
    }
    struct State<'a> {
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on_stack: BTreeSet<&'a str>,
        out: Vec<BTreeSet<String>>,
    }
    fn visit<'a>(v: &'a str, next: &BTreeMap<&'a str, Vec<&'a str>>, s: &mut State<'a>) {
        let i = s.index.len();
        s.index.insert(v, i);
        s.low.insert(v, i);
        s.stack.push(v);
        s.on_stack.insert(v);
        for &w in next.get(v).map(|x| x.as_slice()).unwrap_or(&[]) {
            if !s.index.contains_key(w) {
                visit(w, next, s);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = BTreeSet::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack.remove(w);
                comp.insert(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                s.out.push(comp);
            }
        }
    }
    let mut s = State {
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in nodes {
        if !s.index.contains_key(v) {
            visit(v, &next, &mut s);
        }
    }
    s.out
}

/// The imports that break the flow: upward ones, and the files of each circle.
fn violations(
    edges: &BTreeSet<(String, String)>,
) -> (Vec<(String, String)>, Vec<BTreeSet<String>>) {
    let upward = edges
        .iter()
        .filter(|(a, b)| stage_rank(b) > stage_rank(a))
        .cloned()
        .collect();
    (upward, circles(edges))
}

#[test]
fn imports_run_one_way_without_circles() {
    let edges = import_edges();
    let all: BTreeSet<(String, String)> = edges.keys().cloned().collect();
    let (upward, circles) = violations(&all);
    let mut problems: Vec<String> = upward
        .iter()
        .map(|(a, b)| {
            format!(
                "src/{a}:{}: imports src/{b}, a later stage",
                edges[&(a.clone(), b.clone())]
            )
        })
        .collect();
    for comp in &circles {
        let files: Vec<&String> = comp.iter().collect();
        let inside: Vec<String> = all
            .iter()
            .filter(|(a, b)| comp.contains(a) && comp.contains(b))
            .map(|(a, b)| format!("src/{a}:{} -> src/{b}", edges[&(a.clone(), b.clone())]))
            .collect();
        problems.push(format!("circle between {files:?}: {}", inside.join(", ")));
    }
    assert!(
        problems.is_empty(),
        "imports against the flow:\n{}",
        problems.join("\n")
    );
}

#[test]
fn scanner_reads_use_trees_inline_paths_and_skips_comments() {
    let children: BTreeSet<String> = ["child".to_string()].into();
    let src = "//! see crate::doc::only\n\
        use crate::a::{b, c::{d, e as f}};\n\
        pub use child::{G, H};\n\
        pub use child::*;\n\
        fn x() { let s = \"crate::in_string\"; crate::inline::call(); }\n\
        mod inner {\n    use super::x;\n}\n\
        #[cfg(test)]\nmod tests {\n    use crate::only::in_tests;\n}\n";
    let s = scan(src, &children);
    let paths: Vec<(String, usize)> = s
        .paths
        .iter()
        .map(|p| (p.segs.join("::"), p.inline_depth))
        .collect();
    assert_eq!(
        paths,
        [
            ("crate::a::b".to_string(), 0),
            ("crate::a::c::d".to_string(), 0),
            ("crate::a::c::e".to_string(), 0),
            ("crate::inline::call".to_string(), 0),
            ("super::x".to_string(), 1),
        ]
    );
    assert_eq!(s.reexports.keys().collect::<Vec<_>>(), ["G", "H"]);
    assert_eq!(s.globs, [vec!["child".to_string()]]);
    assert!(s.defines.contains("x"));
    let up: BTreeSet<(String, String)> = [("sema/a.rs".into(), "ir/b.rs".into())].into();
    assert_eq!(violations(&up).0.len(), 1);
    let circle: BTreeSet<(String, String)> = [
        ("ir/a.rs".into(), "ir/b.rs".into()),
        ("ir/b.rs".into(), "ir/c.rs".into()),
        ("ir/c.rs".into(), "ir/a.rs".into()),
    ]
    .into();
    assert_eq!(violations(&circle).1.len(), 1);
}
