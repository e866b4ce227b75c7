//! `cvc lsp`: the language server on standard input/output (the protocol lives in the
//! library's `lsp` module).

/// `cvc lsp`: returns when the client has sent `shutdown` and `exit`.
pub fn lsp_command() -> anyhow::Result<()> {
    cvc::lsp::serve_stdio()?;
    Ok(())
}
