//! The language server (`cvc lsp`): LSP 3.17 over a `lsp-server` connection. Each open
//! document is checked on every change (full text sync) and its diagnostics published; hover,
//! definition, references, completion, document symbols, formatting and inlay hints are
//! answered from that document's latest [`analysis::Analysis`].

pub mod analysis;
pub mod features;
pub mod text;

use analysis::Analysis;
use features::Doc;
use lsp_server::{Connection, Message, Notification, Request, Response};
use lsp_types as lt;
use std::collections::HashMap;
use std::path::PathBuf;
use text::{uri_to_path, Encoding, LineIndex};

/// Why the server stopped other than by `shutdown` + `exit`.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error("language server protocol error: {0}")]
    Protocol(#[from] lsp_server::ProtocolError),
    #[error("language server I/O error: {0}")]
    Io(#[from] std::io::Error),
    #[error("the client closed the connection")]
    Disconnected,
}

/// Where `docs/diagnostics.md` is when the client names no other address
/// (`initializationOptions.diagnosticsDocsUrl`): the copy in this source tree.
fn default_docs_url() -> String {
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/diagnostics.md");
    text::path_to_uri(std::path::Path::new(p))
        .map(|u| u.as_str().to_string())
        .unwrap_or_else(|| format!("file://{p}"))
}

/// One open document.
struct Document {
    text: String,
    lines: LineIndex,
    path: PathBuf,
    analysis: Analysis,
}

/// The server's state between messages.
pub struct Server {
    docs: HashMap<lt::Uri, Document>,
    enc: Encoding,
    docs_url: String,
    opts: crate::driver::Options,
}

/// The capabilities this server announces.
pub fn capabilities(enc: Encoding) -> lt::ServerCapabilities {
    lt::ServerCapabilities {
        position_encoding: Some(match enc {
            Encoding::Utf8 => lt::PositionEncodingKind::UTF8,
            Encoding::Utf16 => lt::PositionEncodingKind::UTF16,
        }),
        text_document_sync: Some(lt::TextDocumentSyncCapability::Kind(
            lt::TextDocumentSyncKind::FULL,
        )),
        hover_provider: Some(lt::HoverProviderCapability::Simple(true)),
        definition_provider: Some(lt::OneOf::Left(true)),
        references_provider: Some(lt::OneOf::Left(true)),
        completion_provider: Some(lt::CompletionOptions {
            trigger_characters: Some(vec!["(".into(), ",".into(), " ".into()]),
            ..Default::default()
        }),
        document_symbol_provider: Some(lt::OneOf::Left(true)),
        document_formatting_provider: Some(lt::OneOf::Left(true)),
        inlay_hint_provider: Some(lt::OneOf::Left(true)),
        ..Default::default()
    }
}

/// Runs the server on standard input/output until the client says `exit`.
pub fn serve_stdio() -> Result<(), ServerError> {
    let (conn, io) = Connection::stdio();
    serve(&conn)?;
    drop(conn);
    io.join()?;
    Ok(())
}

/// Runs the server on a connection: the initialize handshake, then the message loop.
pub fn serve(conn: &Connection) -> Result<(), ServerError> {
    let (id, params) = conn.initialize_start()?;
    let init: lt::InitializeParams = serde_json::from_value(params).unwrap_or_default();
    // UTF-8 positions when the client offers them (LSP 3.17), else the mandatory UTF-16.
    let enc = match init
        .capabilities
        .general
        .as_ref()
        .and_then(|g| g.position_encodings.as_ref())
    {
        Some(v) if v.contains(&lt::PositionEncodingKind::UTF8) => Encoding::Utf8,
        _ => Encoding::Utf16,
    };
    let docs_url = init
        .initialization_options
        .as_ref()
        .and_then(|o| o.get("diagnosticsDocsUrl"))
        .and_then(|v| v.as_str())
        .map(str::to_string)
        .unwrap_or_else(default_docs_url);
    let result = lt::InitializeResult {
        capabilities: capabilities(enc),
        server_info: Some(lt::ServerInfo {
            name: "cvc".into(),
            version: Some(env!("CARGO_PKG_VERSION").into()),
        }),
    };
    conn.initialize_finish(id, serde_json::to_value(result).unwrap_or_default())?;
    let mut server = Server {
        docs: HashMap::new(),
        enc,
        docs_url,
        opts: crate::driver::Options::default(),
    };
    for msg in &conn.receiver {
        match msg {
            Message::Request(req) => {
                if conn.handle_shutdown(&req)? {
                    return Ok(());
                }
                let resp = server.request(req);
                conn.sender
                    .send(resp.into())
                    .map_err(|_| ServerError::Disconnected)?;
            }
            Message::Notification(n) => {
                for out in server.notification(n) {
                    conn.sender
                        .send(out.into())
                        .map_err(|_| ServerError::Disconnected)?;
                }
            }
            Message::Response(_) => {}
        }
    }
    Ok(())
}

fn parse_params<P: serde::de::DeserializeOwned>(v: serde_json::Value) -> Result<P, String> {
    serde_json::from_value(v).map_err(|e| format!("invalid params: {e}"))
}

impl Server {
    /// Handles a notification; returns what to send (diagnostics).
    pub fn notification(&mut self, n: Notification) -> Vec<Notification> {
        match n.method.as_str() {
            "textDocument/didOpen" => {
                let Ok(p) = parse_params::<lt::DidOpenTextDocumentParams>(n.params) else {
                    return Vec::new();
                };
                let d = p.text_document;
                self.update(d.uri, d.text, Some(d.version))
            }
            "textDocument/didChange" => {
                let Ok(p) = parse_params::<lt::DidChangeTextDocumentParams>(n.params) else {
                    return Vec::new();
                };
                // full sync: the last change holds the whole text
                match p.content_changes.into_iter().last() {
                    Some(c) => {
                        self.update(p.text_document.uri, c.text, Some(p.text_document.version))
                    }
                    None => Vec::new(),
                }
            }
            "textDocument/didClose" => {
                let Ok(p) = parse_params::<lt::DidCloseTextDocumentParams>(n.params) else {
                    return Vec::new();
                };
                self.docs.remove(&p.text_document.uri);
                vec![publish(p.text_document.uri, Vec::new(), None)]
            }
            _ => Vec::new(),
        }
    }

    /// Replaces a document's text, re-analyses it and returns its diagnostics.
    fn update(&mut self, uri: lt::Uri, text: String, version: Option<i32>) -> Vec<Notification> {
        let path = uri_to_path(&uri).unwrap_or_else(|| PathBuf::from(uri.path().as_str()));
        let analysis = Analysis::new(&path, &text, &self.opts);
        let lines = LineIndex::new(&text);
        let doc = Document {
            text,
            lines,
            path,
            analysis,
        };
        let diags = {
            let view = Doc {
                text: &doc.text,
                lines: &doc.lines,
                enc: self.enc,
            };
            features::diagnostics(&doc.analysis, &view, &uri, &self.docs_url)
        };
        self.docs.insert(uri.clone(), doc);
        vec![publish(uri, diags, version)]
    }

    /// Answers a request.
    pub fn request(&mut self, req: Request) -> Response {
        let id = req.id.clone();
        match self.answer(req) {
            Ok(v) => Response::new_ok(id, v),
            Err((code, msg)) => Response::new_err(id, code as i32, msg),
        }
    }

    fn answer(
        &mut self,
        req: Request,
    ) -> Result<serde_json::Value, (lsp_server::ErrorCode, String)> {
        use lsp_server::ErrorCode;
        let bad = |e: String| (ErrorCode::InvalidParams, e);
        let to_json = |v: serde_json::Result<serde_json::Value>| {
            v.map_err(|e| (ErrorCode::InternalError, e.to_string()))
        };
        let enc = self.enc;
        macro_rules! with_doc {
            ($uri:expr, |$d:ident, $view:ident| $body:expr) => {{
                match self.docs.get(&$uri) {
                    Some($d) => {
                        let $view = Doc {
                            text: &$d.text,
                            lines: &$d.lines,
                            enc,
                        };
                        to_json(serde_json::to_value($body))
                    }
                    None => Ok(serde_json::Value::Null),
                }
            }};
        }
        match req.method.as_str() {
            "textDocument/hover" => {
                let p: lt::HoverParams = parse_params(req.params).map_err(bad)?;
                let tp = p.text_document_position_params;
                with_doc!(tp.text_document.uri, |d, v| {
                    let off = d.lines.offset(&d.text, tp.position, enc);
                    features::hover(&d.analysis, &v, off)
                })
            }
            "textDocument/definition" => {
                let p: lt::GotoDefinitionParams = parse_params(req.params).map_err(bad)?;
                let tp = p.text_document_position_params;
                let uri = tp.text_document.uri.clone();
                with_doc!(tp.text_document.uri, |d, v| {
                    let off = d.lines.offset(&d.text, tp.position, enc);
                    features::definition(&d.analysis, &v, &uri, off)
                        .map(lt::GotoDefinitionResponse::Scalar)
                })
            }
            "textDocument/references" => {
                let p: lt::ReferenceParams = parse_params(req.params).map_err(bad)?;
                let tp = p.text_document_position;
                let uri = tp.text_document.uri.clone();
                let decl = p.context.include_declaration;
                with_doc!(tp.text_document.uri, |d, v| {
                    let off = d.lines.offset(&d.text, tp.position, enc);
                    features::references(&d.analysis, &v, &uri, off, decl)
                })
            }
            "textDocument/completion" => {
                let p: lt::CompletionParams = parse_params(req.params).map_err(bad)?;
                let tp = p.text_document_position;
                with_doc!(tp.text_document.uri, |d, v| {
                    let off = d.lines.offset(&d.text, tp.position, enc);
                    lt::CompletionResponse::Array(features::completion(&d.analysis, &v, off))
                })
            }
            "textDocument/documentSymbol" => {
                let p: lt::DocumentSymbolParams = parse_params(req.params).map_err(bad)?;
                with_doc!(p.text_document.uri, |d, v| {
                    lt::DocumentSymbolResponse::Nested(features::document_symbols(&d.analysis, &v))
                })
            }
            "textDocument/formatting" => {
                let p: lt::DocumentFormattingParams = parse_params(req.params).map_err(bad)?;
                with_doc!(p.text_document.uri, |d, v| {
                    features::formatting(&v, crate::driver::dialect_of(&d.path))
                })
            }
            "textDocument/inlayHint" => {
                let p: lt::InlayHintParams = parse_params(req.params).map_err(bad)?;
                with_doc!(p.text_document.uri, |d, v| {
                    features::inlay_hints(&d.analysis, &v, p.range)
                })
            }
            m => Err((ErrorCode::MethodNotFound, format!("unknown method `{m}`"))),
        }
    }
}

fn publish(uri: lt::Uri, diagnostics: Vec<lt::Diagnostic>, version: Option<i32>) -> Notification {
    Notification::new(
        "textDocument/publishDiagnostics".into(),
        lt::PublishDiagnosticsParams {
            uri,
            diagnostics,
            version,
        },
    )
}
