//! The language server's latency as an editor sees it: the time from a `didChange` of a
//! 1,000-line file to the `publishDiagnostics` that answers it, the server running in its own
//! thread on an in-memory connection (the same loop `cvc lsp` runs on stdio). The target is
//! 50 ms (docs/editors.md).
//!
//! `cargo bench --bench lsp`

use criterion::{criterion_group, criterion_main, Criterion};
use lsp_server::{Connection, Message, Notification, Request, RequestId};
use serde_json::json;
use std::time::Duration;

/// A 1,000-line circuit: header, declarations, a def, loops, 950 operations and comments.
fn thousand_lines(edit: usize) -> String {
    let mut s = String::from(
        "name bench_1000\nversion 1.0\ntarget fock (cutoff_dim=6)\n\ninput s[2]\n\
         param th[480, 2] ~ normal(0.0, 0.1)\nlet x = arctan(s)\n\n\
         def mix(a, b) | [m, n]\n    BSgate(a, b) | [m, n]\n    Rgate(b) | m\n\n",
    );
    let mut lines = s.lines().count();
    let mut k = 0;
    while lines < 998 {
        let line = match k % 5 {
            0 => format!("# layer {k}\n"),
            1 => format!("Rgate(th[{}, 0]) | 0\n", k / 2),
            2 => format!("mix(th[{}, 0], th[{}, 1]) | [0, 1]\n", k / 2, k / 2),
            3 => format!("Dgate(x[0] * {}.5, pi/2) | 1\n", k % 7),
            _ => format!("Sgate(0.{}) | 0\n", (k + edit) % 9 + 1),
        };
        s.push_str(&line);
        lines += 1;
        k += 1;
    }
    s.push_str("\noutput y = mean(X(0)) + mean(P(1))\n");
    s
}

struct Client {
    conn: Connection,
    server: Option<std::thread::JoinHandle<()>>,
}

impl Client {
    fn start() -> Client {
        let (server_side, client_side) = Connection::memory();
        let server = std::thread::spawn(move || {
            if let Err(e) = cvc::lsp::serve(&server_side) {
                eprintln!("server: {e}");
            }
        });
        let c = Client {
            conn: client_side,
            server: Some(server),
        };
        c.send(Message::Request(Request::new(
            RequestId::from(1),
            "initialize".into(),
            json!({"processId": null, "rootUri": null, "capabilities": {}}),
        )));
        c.recv_response();
        c.notify("initialized", json!({}));
        c
    }

    fn send(&self, m: Message) {
        self.conn.sender.send(m).expect("server alive");
    }

    fn notify(&self, method: &str, params: serde_json::Value) {
        self.send(Message::Notification(Notification::new(
            method.into(),
            params,
        )));
    }

    fn recv_response(&self) {
        loop {
            if let Message::Response(_) = self.conn.receiver.recv().expect("reply") {
                return;
            }
        }
    }

    /// Waits for the diagnostics of a version; returns how many there were.
    fn diagnostics(&self, version: i32) -> usize {
        loop {
            if let Message::Notification(n) = self.conn.receiver.recv().expect("diagnostics") {
                if n.method == "textDocument/publishDiagnostics" && n.params["version"] == version {
                    return n.params["diagnostics"].as_array().map_or(0, Vec::len);
                }
            }
        }
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        self.send(Message::Request(Request::new(
            RequestId::from(2),
            "shutdown".into(),
            serde_json::Value::Null,
        )));
        self.recv_response();
        self.notify("exit", serde_json::Value::Null);
        if let Some(h) = self.server.take() {
            let _ = h.join();
        }
    }
}

fn bench_did_change(c: &mut Criterion) {
    let dir = std::env::temp_dir();
    let uri = format!("file://{}/cvc_bench_1000.cv", dir.display());
    let client = Client::start();
    let texts = [thousand_lines(0), thousand_lines(1)];
    assert!(
        texts[0].lines().count() >= 1000,
        "{}",
        texts[0].lines().count()
    );
    client.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "cv", "version": 0, "text": texts[0]}}),
    );
    client.diagnostics(0);
    let mut version = 0;
    let mut change = |text: &str| {
        version += 1;
        client.notify(
            "textDocument/didChange",
            json!({"textDocument": {"uri": uri, "version": version},
                   "contentChanges": [{"text": text}]}),
        );
        client.diagnostics(version)
    };
    let mut g = c.benchmark_group("lsp");
    g.bench_function("did_change_to_diagnostics_1000_lines", |b| {
        let mut i = 0;
        b.iter(|| {
            i += 1;
            change(&texts[i % 2])
        })
    });
    let broken = texts[1].replace("Rgate(th[1, 0]) | 0", "Rgat(th[1, 0]) | 0");
    g.bench_function("did_change_to_diagnostics_1000_lines_with_an_error", |b| {
        let mut i = 0;
        b.iter(|| {
            i += 1;
            let n = change(if i % 2 == 0 { &texts[0] } else { &broken });
            assert!(i % 2 == 0 || n > 0);
            n
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = bench_did_change
}
criterion_main!(benches);
