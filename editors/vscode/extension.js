// The VS Code client of the cvc language server: starts `cvc lsp` (the executable named by
// the `cvc.path` setting) over standard input/output for .cv and .xbb files.
"use strict";

const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const config = vscode.workspace.getConfiguration("cvc");
  const command = config.get("path") || "cvc";
  const docsUrl = config.get("diagnosticsDocsUrl");
  const serverOptions = {
    run: { command, args: ["lsp"], transport: TransportKind.stdio },
    debug: { command, args: ["lsp"], transport: TransportKind.stdio },
  };
  const clientOptions = {
    documentSelector: [
      { scheme: "file", language: "cv" },
      { scheme: "file", language: "xbb" },
    ],
    initializationOptions: docsUrl ? { diagnosticsDocsUrl: docsUrl } : {},
  };
  client = new LanguageClient("cvc", "cvc language server", serverOptions, clientOptions);
  context.subscriptions.push({ dispose: () => client && client.stop() });
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
