// The TextMate grammar against the example circuits: every `circuits/*.cv` is tokenised with
// vscode-textmate (VS Code's own engine) and its keywords, gates, numbers and comments must
// get their scopes; a few lines are checked token by token.
"use strict";

const test = require("node:test");
const assert = require("node:assert");
const fs = require("node:fs");
const path = require("node:path");
const vsctm = require("vscode-textmate");
const oniguruma = require("vscode-oniguruma");

const root = path.join(__dirname, "..", "..", "..");
const syntaxes = path.join(__dirname, "..", "syntaxes");

async function loadGrammar(scope) {
  const wasm = fs.readFileSync(require.resolve("vscode-oniguruma/release/onig.wasm"));
  await oniguruma.loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength));
  const registry = new vsctm.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
      createOnigString: (s) => new oniguruma.OnigString(s),
    }),
    loadGrammar: async (name) => {
      const file = { "source.cv": "cv.tmLanguage.json", "source.xbb": "xbb.tmLanguage.json" }[name];
      if (!file) return null;
      const p = path.join(syntaxes, file);
      return vsctm.parseRawGrammar(fs.readFileSync(p, "utf8"), p);
    },
  });
  return registry.loadGrammar(scope);
}

/** Each token of a text as [text, innermost scope]. */
function tokenize(grammar, text) {
  let stack = vsctm.INITIAL;
  const out = [];
  for (const line of text.split("\n")) {
    const r = grammar.tokenizeLine(line, stack);
    for (const t of r.tokens) {
      out.push([line.slice(t.startIndex, t.endIndex), t.scopes[t.scopes.length - 1]]);
    }
    stack = r.ruleStack;
  }
  return out;
}

const scopeOf = (tokens, text) => tokens.filter(([t]) => t === text).map(([, s]) => s);

test("every example circuit gets keyword, gate, number and comment scopes", async () => {
  const grammar = await loadGrammar("source.cv");
  const files = fs.readdirSync(path.join(root, "circuits")).filter((f) => f.endsWith(".cv"));
  assert.ok(files.length >= 5, `circuits: ${files}`);
  for (const f of files) {
    const text = fs.readFileSync(path.join(root, "circuits", f), "utf8");
    const tokens = tokenize(grammar, text);
    const has = (scope) => tokens.some(([, s]) => s.startsWith(scope));
    for (const scope of [
      "comment.line.number-sign.cv",
      "keyword.other.header.cv",
      "support.function.gate.cv",
      "constant.numeric",
      "keyword.operator.modes.cv",
    ]) {
      assert.ok(has(scope), `${f}: no token scoped ${scope}`);
    }
    // every comment line is one comment token from its `#`
    text.split("\n").forEach((line) => {
      const at = line.indexOf("#");
      if (at >= 0 && !line.slice(0, at).includes('"')) {
        const lineTokens = tokenize(grammar, line);
        const last = lineTokens[lineTokens.length - 1];
        assert.strictEqual(last[0], line.slice(at), `${f}: ${line}`);
        assert.strictEqual(last[1], "comment.line.number-sign.cv", `${f}: ${line}`);
      }
    });
    // every gate name written as an operation is scoped as a gate
    for (const m of text.matchAll(/^\s*([A-Z][A-Za-z0-9]*)(?=[(\s|])/gm)) {
      assert.ok(
        scopeOf(tokens, m[1]).every((s) => s === "support.function.gate.cv"),
        `${f}: ${m[1]} -> ${scopeOf(tokens, m[1])}`
      );
    }
  }
});

test("one line, token by token", async () => {
  const grammar = await loadGrammar("source.cv");
  const tokens = tokenize(grammar, "    Dgate(x[0], pi/2) | 0  # encode").filter(([t]) => t.trim());
  assert.deepStrictEqual(tokens, [
    ["Dgate", "support.function.gate.cv"],
    ["(", "punctuation.bracket.cv"],
    ["x", "variable.other.cv"],
    ["[", "punctuation.bracket.cv"],
    ["0", "constant.numeric.cv"],
    ["]", "punctuation.bracket.cv"],
    [",", "punctuation.separator.comma.cv"],
    ["pi", "constant.language.cv"],
    ["/", "keyword.operator.arithmetic.cv"],
    ["2", "constant.numeric.cv"],
    [")", "punctuation.bracket.cv"],
    ["|", "keyword.operator.modes.cv"],
    ["0", "constant.numeric.cv"],
    ["# encode", "comment.line.number-sign.cv"],
  ]);
  const decl = tokenize(grammar, "param th[3, 14] ~ normal(0.0, 0.1)").filter(([t]) => t.trim());
  assert.deepStrictEqual(decl.slice(0, 2), [
    ["param", "keyword.declaration.cv"],
    ["th", "variable.other.declaration.cv"],
  ]);
  assert.deepStrictEqual(scopeOf(decl, "normal"), ["support.function.init.cv"]);
  const loop = tokenize(grammar, "for int l in 0:3").filter(([t]) => t.trim());
  assert.deepStrictEqual(loop, [
    ["for", "keyword.control.loop.cv"],
    ["int", "storage.type.cv"],
    ["l", "variable.other.cv"],
    ["in", "keyword.control.loop.cv"],
    ["0", "constant.numeric.cv"],
    [":", "keyword.operator.assignment.cv"],
    ["3", "constant.numeric.cv"],
  ]);
  const cx = tokenize(grammar, "complex z = -0.43e-4+0.912j").filter(([t]) => t.trim());
  assert.deepStrictEqual(scopeOf(cx, "0.43e-4+0.912j"), ["constant.numeric.complex.cv"]);
});

test("the .xbb grammar reads as the .cv one", async () => {
  const grammar = await loadGrammar("source.xbb");
  const tokens = tokenize(grammar, "MeasureX | 0 # m");
  assert.deepStrictEqual(scopeOf(tokens, "MeasureX"), ["support.function.gate.cv"]);
  assert.deepStrictEqual(scopeOf(tokens, "# m"), ["comment.line.number-sign.cv"]);
});
