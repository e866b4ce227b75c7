//! `cvc lsp` as an editor uses it: the binary started as a child process, spoken to in
//! JSON-RPC over its standard input/output (LSP base protocol framing), every reply asserted.
//! Diagnostics are compared with what `cvc check --format json` reports for the same text.

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

struct Client {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    next_id: i64,
    /// Notifications that arrived while waiting for a response.
    pending: Vec<Value>,
}

impl Client {
    fn start() -> Client {
        let mut child = Command::new(env!("CARGO_BIN_EXE_cvc"))
            .arg("lsp")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start cvc lsp");
        let stdin = child.stdin.take().expect("stdin");
        let stdout = BufReader::new(child.stdout.take().expect("stdout"));
        Client {
            child,
            stdin,
            stdout,
            next_id: 1,
            pending: Vec::new(),
        }
    }

    fn send(&mut self, msg: Value) {
        let body = msg.to_string();
        write!(self.stdin, "Content-Length: {}\r\n\r\n{body}", body.len()).expect("write");
        self.stdin.flush().expect("flush");
    }

    fn read(&mut self) -> Value {
        let mut len = None;
        loop {
            let mut line = String::new();
            let n = self.stdout.read_line(&mut line).expect("read header");
            assert!(n > 0, "server closed its output");
            let line = line.trim_end();
            if line.is_empty() {
                break;
            }
            if let Some(v) = line.strip_prefix("Content-Length: ") {
                len = Some(v.parse::<usize>().expect("length"));
            }
        }
        let mut body = vec![0; len.expect("Content-Length header")];
        self.stdout.read_exact(&mut body).expect("read body");
        serde_json::from_slice(&body).expect("json body")
    }

    fn notify(&mut self, method: &str, params: Value) {
        self.send(json!({"jsonrpc": "2.0", "method": method, "params": params}));
    }

    fn request(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        self.send(json!({"jsonrpc": "2.0", "id": id, "method": method, "params": params}));
        loop {
            let msg = self.read();
            if msg.get("id") == Some(&json!(id)) {
                assert!(msg.get("error").is_none(), "{method}: {msg}");
                return msg["result"].clone();
            }
            self.pending.push(msg);
        }
    }

    /// The next `publishDiagnostics` for `uri`.
    fn diagnostics(&mut self, uri: &str) -> Value {
        if let Some(i) = self.pending.iter().position(|m| {
            m["method"] == "textDocument/publishDiagnostics" && m["params"]["uri"] == uri
        }) {
            return self.pending.remove(i)["params"].clone();
        }
        loop {
            let msg = self.read();
            if msg["method"] == "textDocument/publishDiagnostics" && msg["params"]["uri"] == uri {
                return msg["params"].clone();
            }
            self.pending.push(msg);
        }
    }
}

const MAIN: &str = "\
name lsp_demo
version 1.0
target fock (cutoff_dim=6)
include \"consts.cv\"

input s[2]
param th[2, 3] ~ normal(0.0, 0.1)
param k ~ zeros
let x = arctan(s)

def mix(a, b) | [m, n]
    BSgate(a, b) | [m, n]

for int l in 0:2
    mix(th[l, 0], th[l, 1]) | [0, 1]
    Rgate(th[l, 2]) | l
Dgate(x[0], phi=theta) | 0
Kgate(k) | 1
Sgate(th[1, 2]) | 0

output y = mean(X(0)) + mean(P(1))
";

fn uri_of(p: &Path) -> String {
    format!("file://{}", p.display())
}

/// (line, character) of the first occurrence of `needle` in `text`, plus `shift` characters.
fn pos(text: &str, needle: &str, shift: usize) -> Value {
    let at = text.find(needle).expect("needle in text") + shift;
    let line = text[..at].matches('\n').count();
    let col = at - text[..at].rfind('\n').map(|i| i + 1).unwrap_or(0);
    json!({"line": line, "character": col})
}

fn scratch() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cvc-lsp-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    std::fs::write(dir.join("consts.cv"), "float theta = 0.25\n").expect("write include");
    dir
}

/// `cvc check --format json` on a file with this text: (code, line, column, help) each.
fn cvc_check_json(path: &Path, text: &str) -> Vec<(String, u64, u64, Option<String>)> {
    std::fs::write(path, text).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_cvc"))
        .args(["check", "--format", "json"])
        .arg(path)
        .output()
        .expect("cvc check");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).expect("json line");
            (
                v["code"].as_str().unwrap_or("").to_string(),
                v["line"].as_u64().unwrap_or(0),
                v["column"].as_u64().unwrap_or(0),
                v["help"].as_str().map(str::to_string),
            )
        })
        .collect()
}

fn errors(d: &Value) -> Vec<&Value> {
    d["diagnostics"]
        .as_array()
        .expect("diagnostics array")
        .iter()
        .filter(|d| d["severity"] == 1)
        .collect()
}

#[test]
fn a_session_as_an_editor_drives_it() {
    let dir = scratch();
    let path = dir.join("main.cv");
    std::fs::write(&path, MAIN).expect("write main");
    let uri = uri_of(&path);
    let mut c = Client::start();

    let init = c.request(
        "initialize",
        json!({"processId": null, "rootUri": null, "capabilities": {}}),
    );
    let caps = &init["capabilities"];
    for cap in [
        "hoverProvider",
        "definitionProvider",
        "referencesProvider",
        "completionProvider",
        "documentSymbolProvider",
        "documentFormattingProvider",
        "inlayHintProvider",
    ] {
        assert!(!caps[cap].is_null(), "missing {cap}: {caps}");
    }
    assert_eq!(caps["positionEncoding"], "utf-16");
    c.notify("initialized", json!({}));

    // open: a clean file
    c.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "cv", "version": 1, "text": MAIN}}),
    );
    let d = c.diagnostics(&uri);
    assert_eq!(d["version"], 1);
    assert!(errors(&d).is_empty(), "{d}");

    // an error typed in: the same code, place and help as `cvc check`
    let broken = MAIN.replace("Kgate(k) | 1", "Kgat(k) | 1");
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 2}, "contentChanges": [{"text": broken}]}),
    );
    let d = c.diagnostics(&uri);
    assert_eq!(d["version"], 2);
    let errs = errors(&d);
    let check = cvc_check_json(&dir.join("broken.cv"), &broken);
    let check_errs: Vec<_> = check.iter().filter(|e| e.0.starts_with('E')).collect();
    assert_eq!(errs.len(), check_errs.len(), "{d} vs {check:?}");
    let (code, line, col, help) = check_errs[0];
    let e = errs[0];
    assert_eq!(e["code"], code.as_str());
    assert_eq!(e["range"]["start"]["line"], line - 1);
    assert_eq!(e["range"]["start"]["character"], col - 1);
    let msg = e["message"].as_str().expect("message");
    assert!(msg.contains(help.as_deref().expect("help")), "{msg}");
    let href = e["codeDescription"]["href"].as_str().expect("href");
    assert!(href.ends_with("diagnostics.md#e0229"), "{href}");
    assert_eq!(e["source"], "cvc");

    // fixed again: the error is gone
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 3}, "contentChanges": [{"text": MAIN}]}),
    );
    let d = c.diagnostics(&uri);
    assert!(errors(&d).is_empty(), "{d}");

    // hover: a gate from the gate table, a keyword argument, a declaration
    let h = c.request(
        "textDocument/hover",
        json!({"textDocument": {"uri": uri}, "position": pos(MAIN, "Rgate(", 2)}),
    );
    let v = h["contents"]["value"].as_str().expect("markdown");
    assert!(v.contains("Rgate(theta) | 1 mode"), "{v}");
    assert!(
        v.contains("exp(i theta n)") && v.contains("rotation angle"),
        "{v}"
    );
    let h = c.request(
        "textDocument/hover",
        json!({"textDocument": {"uri": uri}, "position": pos(MAIN, "phi=theta", 1)}),
    );
    let v = h["contents"]["value"].as_str().expect("markdown");
    assert!(
        v.contains("**`phi`**") && v.contains("Dgate(r, phi=0.0) | 1 mode"),
        "{v}"
    );
    let h = c.request(
        "textDocument/hover",
        json!({"textDocument": {"uri": uri}, "position": pos(MAIN, "Sgate(th", 7)}),
    );
    let v = h["contents"]["value"].as_str().expect("markdown");
    assert!(v.contains("param th[2, 3] ~ normal(0.0, 0.1)"), "{v}");
    assert!(v.contains("flat indices 0..5 (6 values)"), "{v}");
    assert_eq!(h["range"]["start"], pos(MAIN, "Sgate(th", 6));

    // definition: into the included file, and a def
    let loc = c.request(
        "textDocument/definition",
        json!({"textDocument": {"uri": uri}, "position": pos(MAIN, "phi=theta", 6)}),
    );
    assert!(
        loc["uri"].as_str().expect("uri").ends_with("/consts.cv"),
        "{loc}"
    );
    assert_eq!(loc["range"]["start"], json!({"line": 0, "character": 6}));
    let loc = c.request(
        "textDocument/definition",
        json!({"textDocument": {"uri": uri}, "position": pos(MAIN, "    mix(", 5)}),
    );
    assert_eq!(loc["uri"], uri.as_str());
    assert_eq!(loc["range"]["start"], pos(MAIN, "mix(a", 0));
    // a loop variable resolves to its loop
    let loc = c.request(
        "textDocument/definition",
        json!({"textDocument": {"uri": uri}, "position": pos(MAIN, "| l\n", 2)}),
    );
    assert_eq!(loc["range"]["start"], pos(MAIN, "l in", 0));

    // references of `th`: four uses, plus the declaration when asked
    let refs = c.request(
        "textDocument/references",
        json!({"textDocument": {"uri": uri}, "position": pos(MAIN, "th[2", 0),
               "context": {"includeDeclaration": true}}),
    );
    assert_eq!(refs.as_array().expect("locations").len(), 5, "{refs}");
    let refs = c.request(
        "textDocument/references",
        json!({"textDocument": {"uri": uri}, "position": pos(MAIN, "th[2", 0),
               "context": {"includeDeclaration": false}}),
    );
    assert_eq!(refs.as_array().expect("locations").len(), 4, "{refs}");

    // document symbols
    let syms = c.request(
        "textDocument/documentSymbol",
        json!({"textDocument": {"uri": uri}}),
    );
    let names: Vec<&str> = syms
        .as_array()
        .expect("symbols")
        .iter()
        .filter_map(|s| s["name"].as_str())
        .collect();
    for want in [
        "lsp_demo",
        "s",
        "th",
        "k",
        "x",
        "mix",
        "for int l in 0:2",
        "y",
    ] {
        assert!(names.contains(&want), "{want} not in {names:?}");
    }

    // inlay hints: each param's flat indices, and an element's flat index
    let hints = c.request(
        "textDocument/inlayHint",
        json!({"textDocument": {"uri": uri},
               "range": {"start": {"line": 0, "character": 0}, "end": {"line": 40, "character": 0}}}),
    );
    let labels: Vec<&str> = hints
        .as_array()
        .expect("hints")
        .iter()
        .filter_map(|h| h["label"].as_str())
        .collect();
    assert_eq!(labels, vec!["#0..#5", "#6", "#5"], "{hints}");
    assert_eq!(hints[0]["position"], pos(MAIN, "th[2, 3]", 8));

    // completion: gate names and defs where a statement starts; keyword arguments and
    // declared names inside a gate's parentheses
    let typing = format!("{MAIN}Sgate(");
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 4}, "contentChanges": [{"text": typing}]}),
    );
    let _ = c.diagnostics(&uri);
    let last_line = typing.matches('\n').count();
    let items = c.request(
        "textDocument/completion",
        json!({"textDocument": {"uri": uri}, "position": {"line": last_line, "character": 6}}),
    );
    let labels: Vec<&str> = items
        .as_array()
        .expect("items")
        .iter()
        .filter_map(|i| i["label"].as_str())
        .collect();
    for want in ["r=", "phi=", "th", "x", "theta", "arctan", "pi"] {
        assert!(labels.contains(&want), "{want} not in {labels:?}");
    }
    assert!(
        !labels.contains(&"BSgate"),
        "no gate names inside arguments"
    );
    let items = c.request(
        "textDocument/completion",
        json!({"textDocument": {"uri": uri}, "position": {"line": last_line, "character": 2}}),
    );
    let labels: Vec<&str> = items
        .as_array()
        .expect("items")
        .iter()
        .filter_map(|i| i["label"].as_str())
        .collect();
    for want in ["Sgate", "BSgate", "MeasureX", "mix", "for"] {
        assert!(labels.contains(&want), "{want} not in {labels:?}");
    }

    // formatting: the whole document replaced by what `cvc fmt` writes
    let messy = MAIN.replace("Kgate(k) | 1", "Kgate( k )|1");
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 5}, "contentChanges": [{"text": messy}]}),
    );
    let _ = c.diagnostics(&uri);
    let edits = c.request(
        "textDocument/formatting",
        json!({"textDocument": {"uri": uri}, "options": {"tabSize": 4, "insertSpaces": true}}),
    );
    let edits = edits.as_array().expect("edits");
    assert_eq!(edits.len(), 1);
    assert_eq!(edits[0]["newText"], MAIN);
    assert_eq!(
        edits[0]["range"]["start"],
        json!({"line": 0, "character": 0})
    );

    // shutdown and exit: the process ends with status 0
    let r = c.request("shutdown", Value::Null);
    assert!(r.is_null());
    c.notify("exit", Value::Null);
    let status = c.child.wait().expect("wait");
    assert!(status.success(), "{status}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_error_in_an_included_file_is_shown_on_the_include_line() {
    let dir = std::env::temp_dir().join(format!("cvc-lsp-include-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(dir.join("bad.xbb"), "Sgat(0.5) | 0\n").expect("write");
    let main = "name m\nversion 1.0\ninclude \"bad.xbb\"\n";
    let path = dir.join("main.xbb");
    let uri = uri_of(&path);
    let mut c = Client::start();
    c.request(
        "initialize",
        json!({"processId": null, "rootUri": null, "capabilities": {}}),
    );
    c.notify("initialized", json!({}));
    c.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "xbb", "version": 1, "text": main}}),
    );
    let d = c.diagnostics(&uri);
    let errs = errors(&d);
    assert_eq!(errs.len(), 1, "{d}");
    assert_eq!(errs[0]["code"], "E0229");
    assert_eq!(
        errs[0]["range"]["start"],
        json!({"line": 2, "character": 8})
    );
    let msg = errs[0]["message"].as_str().expect("message");
    assert!(msg.contains("bad.xbb:1:1"), "{msg}");
    let related = &errs[0]["relatedInformation"][0]["location"];
    assert!(
        related["uri"].as_str().expect("uri").ends_with("/bad.xbb"),
        "{related}"
    );
    c.request("shutdown", Value::Null);
    c.notify("exit", Value::Null);
    assert!(c.child.wait().expect("wait").success());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_editor_grammar_knows_every_gate_of_the_table() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("editors/vscode/syntaxes/cv.tmLanguage.json");
    let grammar: Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("grammar")).expect("json");
    let patterns = grammar["repository"]["expression"]["patterns"]
        .as_array()
        .expect("patterns");
    let gates = patterns
        .iter()
        .find(|p| p["name"] == "support.function.gate.cv")
        .and_then(|p| p["match"].as_str())
        .expect("gate pattern");
    let inner = gates
        .strip_prefix("\\b(")
        .and_then(|s| s.strip_suffix(")\\b"))
        .expect("\\b(...)\\b");
    let mut listed: Vec<&str> = inner.split('|').collect();
    listed.sort();
    let mut table: Vec<&str> = cvc::sema::gates::all_names().collect();
    table.sort();
    assert_eq!(listed, table);
}
