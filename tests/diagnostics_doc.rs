//! docs/diagnostics.md, generated: every code's meaning (the table below), its fixtures in
//! `tests/fixtures/frontend/errors/` (and `simulate/` for the `--simulate` lint) and their
//! rendered reports (`tests/snapshots/`, the `simulate/` fixture's beside it). The test fails
//! when the doc differs from what this produces; `CVC_BLESS_DOCS=1 cargo test --release --test
//! diagnostics_doc` rewrites the doc.

use std::path::Path;

/// The doc's opening, before the table of codes.
const INTRO: &str = "# cvc diagnostics

Every diagnostic `cvc check` prints has a stable code: `E01xx` syntax, `E02xx` checks, `E03xx`
lowering (unrolling, includes, defs), `W0xxx` lints (warnings; `--deny-warnings` makes them exit 2).
Each is found with its source span; `--format json` prints one object per line with
`code, severity, message, file, line, column, end {line, column}` (1-based; columns count
characters) plus `help` and `notes` when present.

Each code below has a fixture in `tests/fixtures/frontend/errors/` whose first line says where
the diagnostic must point; `tests/frontend.rs` checks that, and snapshots the rendered report
(shown here, colour off) in `tests/snapshots/`.

Exit codes of `cvc check`: 0 when no file has errors, 1 when any has, 2 under `--deny-warnings`
when there are warnings and no errors. Colour is used when stderr is a terminal and `NO_COLOR`
is unset. Malformed input never panics or hangs: besides the hand-made adversarial cases,
three property tests (arbitrary text, token soup, mutated corpus files; both dialects) run
256 cases each by default, 768 inputs in all, and `PROPTEST_CASES=20000 cargo test --release
--test frontend fuzz` runs 60,000 (see `docs/language.md`, \"How the front end is tested\").

W0011 comes only from `cvc check --simulate`: it runs the circuit (`src/exec/norm_lint.rs`,
outside the front end, which does not depend on the executor), so its fixture lives in
`tests/fixtures/frontend/simulate/` and is checked with the lint run.
";

/// (code, short meaning, what triggers it).
const CODES: &[(&str, &str, &str)] = &[
    ("E0001", "cannot read a file", "The file named on the command line does not exist or cannot be read. No fixture (it is about the file system)."),
    ("E0101", "syntax error", "A line does not fit any statement form: the report names the token found and what could come there. Ea ... (224 characters)"),
    ("E0102", "bad character or unterminated string", "A character no token accepts (`$`, `;`, ...), or a string without its closing `\"` on the same line. The line is skipped (one error, not a cascade). An invisible character is named by its code point: `U+FEFF (a byte-order mark)`, `U+0000 (a NUL byte)`, control characters and zero-width spaces."),
    ("E0103", "indentation matches no outer block", "A line is dedented to a width no enclosing block uses. Any consistent width is accepted, but a dedent must return to a level in use."),
    ("E0104", "unexpected indentation", "A line is indented but no `for`, `def` or array declaration starts above it."),
    ("E0105", "block without body", "A `for` or `def` header with no indented lines under it, or `float array A =` with neither a value nor rows."),
    ("E0106", "invalid number literal", "A numeric token that cannot be read as a number (reserved: the lexer's number patterns make this rare)."),
    ("E0107", "header line out of place", "`name`, `version` after the program's operations have begun."),
    ("E0108", "declaration only allowed at top level", "`input`, `param`, `output` and `def` inside a loop or `def` body."),
    ("E0109", "line too long", "More than 4000 tokens on one line; this bounds the parser's and checker's recursion. Split the expression with `let`."),
    ("E0201", "unknown name", "A name that no declaration, loop variable or `def` parameter in scope provides; the help suggests the nearest declared name. Loop variables are scoped to their loop."),
    ("E0202", "declared twice", "A top-level variable, input, param or output declared again; a name declared again inside the same loop or `def` body (the loop variable, a `def` parameter or an earlier declaration of the block); a `def` defined twice; a `def` whose parameters or mode names repeat a name."),
    ("E0203", "def used as a value", "The name of a `def` where a number was expected."),
    ("E0204", "type error in arithmetic", "Arithmetic on a string or bool, a complex value where a real is needed (symbolic expressions are real), or a complex argument to a real-only function."),
    ("E0205", "value does not fit the declared type", "E.g. `int n = 5/2` in a `.cv` file (a `.xbb` file truncates silently, as Blackbird), or a string in a `float`. A whole number too large for an `int` (magnitude 9e15 or more) is reported as out of range."),
    ("E0206", "shape mismatch", "Array rows of different lengths, ragged nested lists, elementwise arithmetic on arrays of different shapes, or an `output` whose value is an empty array."),
    ("E0207", "declared shape differs", "`float array A[3, 3] =` whose rows give another shape."),
    ("E0208", "index out of bounds", "Checked after unrolling, so `s[i]` in a loop is checked for every `i`; the note gives the array's shape."),
    ("E0209", "bad index", "A non-integer index, indexing a scalar, the wrong number of indices, or `A[i, j]` in a `.xbb` file (Blackbird indexes the flattened array)."),
    ("E0210", "unknown function or wrong arity", "A call to a function that does not exist (nearest name suggested), or with the wrong number of arguments."),
    ("E0211", "undefined arithmetic", "A constant expression without a finite value: undefined (`0.0/0.0`), infinite (`1/0`, `0**-1`, `log(0)`), beyond the float range (`1e308*10`, `exp(1000)`), or a literal too large for a float (`1e400`). Compile-time constants are always finite numbers."),
    ("E0212", "bad shape", "A shape that is not positive integers, or too large."),
    ("E0213", "must be a compile-time constant", "A value that depends on inputs or params where the compiler needs a number: target options, the angle of `Quad`, array elements passed to a gate."),
    ("E0214", "observable misuse", "`mean(...)`, `var(...)`, `norm()` outside an `output`, or `mean` of something that is not `X(m)`, `P(m)`, `Quad(m, phi)`, `N(m)`."),
    ("E0215", "program holds too many expression terms", "The declarations of one program hold more than 2,000,000 expression terms in all, each counting its own terms once: a `let` is one shared node that its uses refer to, so a chain of lets each using the one before (even twice) costs its length, never its inlined size; only arrays of many symbolic elements reach the limit. It bounds the memory lowering keeps until the program runs."),
    ("E0220", "too many arguments", "More positional arguments than the operation has parameters; the note shows the signature from the gate table."),
    ("E0221", "missing required argument", "A parameter without a default is not given."),
    ("E0222", "unknown keyword argument", "A `kw=value` whose name the operation does not have (nearest parameter name suggested)."),
    ("E0223", "argument order or repetition", "A positional argument after a keyword argument, a parameter given twice, or a `target`/`type` option (such as `cutoff_dim`) given twice."),
    ("E0224", "wrong type of argument", "A string for a number parameter (that does not read as a quoted number), a number for a string parameter, a scalar for a matrix, a symbolic array."),
    ("E0225", "operation needs its parentheses", "The alias form without parentheses (`MeasureX | 0`) is allowed only when every parameter has a default."),
    ("E0226", "wrong number of modes", "The operation (or `def`) acts on a different number of modes than given."),
    ("E0227", "bad mode", "A mode that is not a non-negative integer."),
    ("E0228", "repeated mode", "One mode twice in one operation (`BSgate(...) | [1, 1]`)."),
    ("E0229", "unknown operation", "The name is not in the gate table nor a `def`; the help suggests the nearest operation name (`gates::suggest`)."),
    ("E0230", "not supported by the backend", "The `target` line names a Strawberry Fields backend (`fock`, `gaussian`, `bosonic`, `t ... (224 characters)"),
    ("E0231", "def called with the wrong number of arguments", ""),
    ("E0232", "def shadows an operation", "A `def` may not take the name of an operation in the gate table."),
    ("E0233", "argument outside its domain", "A constant argument of a value its parameter cannot take (the gate table records each parameter's domain): `LossChannel(T)` with T outside [0, 1], `Thermal(n)` with n < 0, `Fock(n)` with n negative, fractional or not below the cutoff, an `Interferometer` matrix that is not square, not one row per mode, or not unitary (U^dagger U within 1e-6 of the identity). An array where a number belongs is E0224. An argument that depends on an input or param is checked when its value is known, in the same words: `cvc run` and `cvc grad` draw E0233 at the operation (\"outside the parameter's domain at run time\"), and training stops naming the agent and the episode. A run whose output has no finite value (an output divided by zero) exits with an error naming the output."),
    ("E0240", "bad loop range", "A range bound that is not an integer, or a zero step."),
    ("E0250", "unknown initialiser", "A param's `~ init` must be `zeros`, `const(v)`, `normal(mu, sigma)` or `uniform(lo, hi)`."),
    ("E0251", "bad initialiser arguments", "Wrong number of arguments, non-constant arguments, `sigma < 0`, `lo > hi`."),
    ("E0270", "state too large (memory guard)", "cutoff^modes complex amplitudes of 16 bytes would exceed the limit (cutoff^(2 x modes) for the density matrix a channel between gates or a mixed preparation needs; the label points at that operation; a loss after which nothing acts on its mode needs none), or the gate workspaces would (the two-mode gate tables hold about 2/3 cutoff^3 amplitudes, twice, whatever the number of modes: a one-mode circuit at cutoff 1000 needs 20 GB). The default limit is 1 GiB for `cvc check` (`--max-state-bytes N`) and `cvc run` (`--max-bytes N`) alike. Refused before anything is allocated."),
    ("E0271", "bad cutoff", "`cutoff_dim` must be a positive integer."),
    ("E0301", "def expands without end", "A `def` that (directly or through other defs) uses itself; the note shows the chain."),
    ("E0302", "program too large after unrolling", "More than 100,000 operations and loop iterations in all, or loops and defs nested more than 16 deep (guards against runaway files). The parser already refuses blocks nested more than 64 deep (and skips them), so no depth of nesting can exhaust the stack."),
    ("E0303", "include not found", "`include \"file\"` paths are relative to the including file."),
    ("E0304", "include cycle", "A file includes itself, directly or through other files."),
    ("W0001", "quoted value", "Strawberry Fields' writer puts numbers and free parameters in quotes (`Sgate(\"0.5\", 0)`, `Dgate(\"{a}\", ... (248 characters)"),
    ("W0002", "unused declaration", "A variable, input, param or let that is never read."),
    ("W0003", "param reaches no output", "A backward light cone from the modes the outputs observe (all modes for `norm()`): a param  ... (224 characters)"),
    ("W0004", "params but no output", "A circuit with trainable params but no `output` line."),
    ("W0005", "gate after measurement", "A gate, channel or decomposition on a mode measured earlier (and not prepared again)."),
    ("W0006", "precedence trap", "`-x**2` is `(-x)**2` in `.xbb` (Blackbird) and `-(x**2)` in `.cv` (Python); warned in both dialects where written without parentheses."),
    ("W0007", "name starts with q", "Strawberry Fields reads `q`-names as measured values (`q0`)."),
    ("W0008", "`.cv` file not portable to Blackbird", "A `.cv` file using only Blackbird statements that still uses something Blackbi ... (272 characters)"),
    ("W0009", "argument added by Strawberry Fields' writer", "SF 0.23 serializes `Fouriergate(1.5707963267948966)`; Blackbird accepts it, SF's loader does not. Kept as written so the op list matches Blackbird's."),
    ("W0010", "missing header line", "No `name` or no `version` line (Blackbird requires both)."),
    ("W0011", "norm lost to the cutoff (`--simulate`)", "At the initial parameters (drawn from their `~ init` with `--init-seed N`, default 0) over a grid of inputs (each input component over 5 points in [-1, 1]; 256 seeded uniform draws when that grid would exceed 1024 points; one run for a program without inputs), the median norm the final state loses to the Fock cutoff (1 - sum |psi|^2, or 1 - trace for a density matrix) exceeds 1%. Truncated gates are not unitary and neither Strawberry Fields nor cvc renormalises, so outputs are computed from a state that is partly missing. `circuits/cartpole_reupload.cv` gets it (median 6.5%, max 41.1%); a circuit the executor cannot run gets nothing (its other diagnostics speak)."),
    ("W0012", "Blackbird rejects a header", "A `.xbb` header Blackbird 0.5 does not parse: a version that is not MAJOR.MINOR (`version 1`, `version 1.0.0`), a program name that is not a letter followed by letters, digits or `_` (`name my-prog`), or headers out of Blackbird's order `name`, `version`, `target`, `type` (`target` before `version`, `type` before `target`). cvc reads the file; `blackbird.loads` (and so `sf.load`) fails on it with a syntax error."),
    ("W0013", "Blackbird reserved word as a name", "A variable or loop variable of a `.xbb` file named with a word Blackbird 0.5's lexer reserves: its keywords (`for`, `in`, `name`, `version`, `target`, `type`, `include`, the type names, `array`, `True`, `False`), `pi` and its 15 functions (`sin`, `exp`, ...). Blackbird rejects the file."),
    ("W0014", "untyped loop variable", "`for i in ...` in a `.xbb` file: Blackbird 0.5 needs the loop variable's type (`for int i in ...`) and rejects the file without it."),
    ("W0015", "Strawberry Fields skips a gate", "A gate whose first parameter folds to exactly 0 but which is not the identity (`MZgate`, `sMZgate`). Strawberry Fields 0.23's `Gate.apply` skips every gate whose first parameter is 0, so SF drops it; cvc applies it. `MZgate(2*pi, phi_ex)` is the same gate (its first parameter enters as e^{i phi_in}) and SF applies it; `cvc export` writes that."),
    ("W0016", "Strawberry Fields applies a gate to the wrong modes", "A two-mode gate whose second mode is 0 (`| [1, 0]`, `| [2, 0]`) while SF's state is still pure (before any channel or any preparation of some of the modes): SF 0.23's pure-state path moves the wrong tensor axis and applies `BSgate`, `MZgate`, `CXgate`, `CZgate` (and `S2gate` on `[k, 0]`, k >= 2, and decompositions such as `Interferometer` with mode 0 not first) to other modes. Its mixed-state path and cvc are right. `BSgate(theta, phi) | [b, a]` is `BSgate(theta, pi - phi) | [a, b]`; `cvc export` writes the ascending forms (docs/strawberryfields.md)."),
    ("W0017", "Strawberry Fields' DisplacedSqueezed is inexact", "`DisplacedSqueezed(r_d, phi_d, r_s, phi_s)` with constant, nonzero `r_d` and a small squeezing (1e-8 < |r_s|, |sinh 2 r_s| < 1e-2): SF 0.23 adds 1e-10 under the square root of e^{i phi_s} sinh(2 r_s) in its amplitudes, which moves the Hermite argument by about 1e-10 / |sinh 2 r_s| relative (amplitudes off by 2.1e-6 against the closed form at r_d = 1, r_s = 1e-5). cvc computes the closed form."),
    ("W0018", "Ket shorter than the cutoff", "A `Ket` with fewer amplitudes than cutoff^modes. cvc pads it with zeros; SF 0.23 raises a ValueError preparing it. Write every amplitude up to the cutoff."),
    ("W0020", "TDM not supported yet", "`type tdm` programs parse and check; the simulator does not run them yet (note-level warning; `check` passes)."),
    ("W0021", "feed-forward not supported yet", "Arguments using measured values `qN` parse and check; the simulator does not run them yet (note-level warning; `check` passes)."),
];

const FIXTURES: [&str; 2] = [
    "tests/fixtures/frontend/errors",
    "tests/fixtures/frontend/simulate",
];

/// The text of a repository file.
fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A line of a fixture or report as the doc shows it: past 200 characters, its first 120 and
/// its length (the 4,000-token fixture would otherwise fill pages).
fn clip(line: &str) -> String {
    let n = line.chars().count();
    if n <= 200 {
        line.to_string()
    } else {
        let head: String = line.chars().take(120).collect();
        format!("{head} ... ({n} characters)")
    }
}

/// docs/diagnostics.md as the fixtures and snapshots make it.
fn generate(root: &Path) -> String {
    let mut fixtures: Vec<(String, std::path::PathBuf)> = Vec::new();
    for dir in FIXTURES {
        for entry in std::fs::read_dir(root.join(dir)).expect("fixture dir") {
            let path = entry.expect("entry").path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.ends_with(".cv") || name.ends_with(".xbb") {
                fixtures.push((name.to_string(), path.clone()));
            }
        }
    }
    fixtures.sort();
    let mut out: Vec<String> = vec![
        INTRO.to_string(),
        "| code | meaning |".into(),
        "|---|---|".into(),
    ];
    for (c, t, _) in CODES {
        out.push(format!("| [{c}](#{}) | {t} |", c.to_lowercase()));
    }
    out.push(String::new());
    for (c, t, d) in CODES {
        out.push(format!("## {c}"));
        out.push(String::new());
        out.push(format!("**{t}.** {d}").trim_end().to_string());
        out.push(String::new());
        for (name, path) in fixtures
            .iter()
            .filter(|(n, _)| n.starts_with(&format!("{c}_")))
        {
            let text = read(path);
            // the first line is the fixture's `# expect:` line, for the test, not the reader
            let src = text.split_once('\n').map_or("", |(_, rest)| rest);
            out.push(format!("`{name}`:"));
            out.push(String::new());
            out.push("```".into());
            out.extend(src.trim_end().lines().map(clip));
            out.push("```".into());
            out.push(String::new());
            let snap = root
                .join("tests/snapshots")
                .join(format!("{}.snap", name.replace('.', "_")));
            if snap.exists() {
                let snap = read(&snap);
                let body = snap.splitn(3, "---\n").last().unwrap_or("");
                out.push("```text".into());
                out.extend(body.trim_end().lines().map(clip));
                out.push("```".into());
                out.push(String::new());
            }
        }
    }
    out.join("\n") + "\n"
}

#[test]
fn diagnostics_doc_is_generated_from_the_fixtures() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = root.join("docs/diagnostics.md");
    let want = generate(root);
    if std::env::var_os("CVC_BLESS_DOCS").is_some() {
        std::fs::write(&doc, &want).expect("write docs/diagnostics.md");
        return;
    }
    let have = read(&doc);
    if have != want {
        let line = have
            .lines()
            .zip(want.lines())
            .position(|(a, b)| a != b)
            .map_or(have.lines().count().min(want.lines().count()), |i| i);
        panic!(
            "docs/diagnostics.md differs from its fixtures from line {}: regenerate it with `CVC_BLESS_DOCS=1 cargo test --release --test diagnostics_doc`\n  doc:       {:?}\n  generated: {:?}",
            line + 1,
            have.lines().nth(line),
            want.lines().nth(line)
        );
    }
}

#[test]
fn every_code_has_a_section_and_every_fixture_a_code() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for dir in FIXTURES {
        for entry in std::fs::read_dir(root.join(dir)).expect("fixture dir") {
            let path = entry.expect("entry").path();
            let name = path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("")
                .to_string();
            if !(name.ends_with(".cv") || name.ends_with(".xbb")) {
                continue;
            }
            let code = name.split('_').next().unwrap_or("");
            let known = CODES.iter().any(|(c, _, _)| *c == code);
            // an included helper file has no code of its own
            assert!(
                known || !code.starts_with(['E', 'W']),
                "{name}: no code {code} in the table"
            );
        }
    }
}
