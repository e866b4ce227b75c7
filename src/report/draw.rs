//! Circuit diagrams from the IR in the quantikz style: one wire per mode, gate boxes with short
//! arguments, multi-mode gates spanning their wires, meters for measurements, outputs at the
//! wire ends, and loop iterations / `def` expansions in dashed labelled frames. Rendered as SVG
//! or as terminal text from one shared layout.

use super::svg::Svg;
use crate::ir::expr::{inlined_size_at_most, visit_leaves};
use crate::ir::program::{Arg, BinaryOp, Expr, Group, ObservableKind, Program, Stat, Value};

/// Longest argument text shown in a box before it is cut with "…".
pub const MAX_ARG_CHARS: usize = 14;

/// One op placed in the layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Placed {
    /// Index into `Program::ops`.
    pub op: usize,
    pub col: usize,
    /// Lowest and highest wire the box covers.
    pub lo: usize,
    pub hi: usize,
    /// The op's modes in its own order (a box over wires lo..=hi marks these).
    pub modes: Vec<usize>,
    /// Short name, e.g. `BS` for `BSgate`.
    pub name: String,
    /// Short arguments, e.g. `0.5, π/2`; empty if none.
    pub args: String,
    pub measurement: bool,
}

/// A dashed frame around one loop iteration or def expansion.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub id: usize,
    pub label: String,
    /// Nesting depth (0 = outermost).
    pub depth: usize,
    /// How many frames nest inside this one at most (sets its padding).
    pub inner: usize,
    pub col0: usize,
    pub col1: usize,
    pub lo: usize,
    pub hi: usize,
}

/// Everything the renderers need, independent of the output format.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub wires: usize,
    pub columns: usize,
    pub placed: Vec<Placed>,
    pub frames: Vec<Frame>,
    /// Columns that start a new group segment (renderers leave extra room before them).
    pub barriers: Vec<bool>,
    /// Per wire: output texts at its end, e.g. `mean(P) → logits[0]`.
    pub wire_outputs: Vec<Vec<String>>,
    /// Outputs that name no mode (e.g. `norm()`), shown under the wires.
    pub other_outputs: Vec<String>,
}

/// Builds the layout: ops are packed into columns left to right (an op goes to the first column
/// after the last op on any wire it spans), except that a change of group (a new loop iteration
/// or def expansion, or leaving one) starts a fresh column for all wires so that each group's
/// frame is a clean rectangle.
pub fn layout(prog: &Program) -> Layout {
    let max_mode = prog
        .ops
        .iter()
        .flat_map(|o| o.modes.iter().copied())
        .max()
        .map_or(0, |m| m + 1);
    let wires = prog.modes.max(max_mode).max(1);
    let mut next_free = vec![0usize; wires];
    let mut barrier = 0usize;
    let mut barriers = Vec::new();
    let mut prev: &[Group] = &[];
    let mut placed = Vec::with_capacity(prog.ops.len());
    // Column of the latest measurement of each mode.
    let mut measured_at = std::collections::HashMap::new();
    for (i, op) in prog.ops.iter().enumerate() {
        let (lo, hi) = match (op.modes.iter().min(), op.modes.iter().max()) {
            (Some(&lo), Some(&hi)) => (lo, hi),
            _ => (0, wires - 1),
        };
        if !same_groups(prev, &op.groups) {
            barrier = next_free.iter().copied().max().unwrap_or(0);
            if barrier > 0 {
                if barriers.len() <= barrier {
                    barriers.resize(barrier + 1, false);
                }
                barriers[barrier] = true;
            }
        }
        prev = &op.groups;
        // Feed-forward: an op reading `qN` goes after the measurement of mode N.
        let mut read = Vec::new();
        for a in op.args.iter().chain(op.kwargs.iter().map(|(_, a)| a)) {
            if let Arg::Expr(e) = a {
                collect_measured(e, &mut read);
            }
        }
        let after_meas = read
            .iter()
            .filter_map(|m| measured_at.get(m).copied())
            .max()
            .map_or(0, |c| c + 1);
        let col = next_free[lo..=hi]
            .iter()
            .copied()
            .max()
            .unwrap_or(0)
            .max(barrier)
            .max(after_meas);
        for f in &mut next_free[lo..=hi] {
            *f = col + 1;
        }
        let measurement = op.name.starts_with("Measure");
        if measurement {
            for &m in &op.modes {
                measured_at.insert(m, col);
            }
        }
        placed.push(Placed {
            op: i,
            col,
            lo,
            hi,
            modes: op.modes.clone(),
            name: short_name(&op.name),
            args: short_args(prog, &op.args, &op.kwargs),
            measurement,
        });
    }
    let columns = next_free.iter().copied().max().unwrap_or(0);
    barriers.resize(columns.max(1), false);

    // Frames: one per group id, covering its ops' columns and wires.
    let mut frames: Vec<Frame> = Vec::new();
    for p in &placed {
        let groups = &prog.ops[p.op].groups;
        for (depth, g) in groups.iter().enumerate() {
            let inner = groups.len() - 1 - depth;
            match frames.iter_mut().find(|f| f.id == g.id) {
                Some(f) => {
                    f.col0 = f.col0.min(p.col);
                    f.col1 = f.col1.max(p.col);
                    f.lo = f.lo.min(p.lo);
                    f.hi = f.hi.max(p.hi);
                    f.inner = f.inner.max(inner);
                }
                None => frames.push(Frame {
                    id: g.id,
                    label: g.label.clone(),
                    depth,
                    inner,
                    col0: p.col,
                    col1: p.col,
                    lo: p.lo,
                    hi: p.hi,
                }),
            }
        }
    }
    // An outer frame covers the wires of everything inside it.
    frames.sort_by_key(|f| std::cmp::Reverse(f.depth));
    for i in 0..frames.len() {
        let (inner, rest) = frames.split_at_mut(i + 1);
        let f = &inner[i];
        for o in rest.iter_mut() {
            if o.depth < f.depth && o.col0 <= f.col0 && f.col1 <= o.col1 {
                o.lo = o.lo.min(f.lo);
                o.hi = o.hi.max(f.hi);
            }
        }
    }
    frames.sort_by_key(|f| (f.depth, f.col0));

    // Measurements at the end: a top-level measurement after which nothing touches its wires
    // moves to the last column (quantikz style), unless a frame covers that spot.
    if columns > 0 {
        let last = columns - 1;
        for i in 0..placed.len() {
            let p = &placed[i];
            if !p.measurement || p.col == last || !prog.ops[p.op].groups.is_empty() {
                continue;
            }
            let (lo, hi) = (p.lo, p.hi);
            // Nothing later on its wires, and no later op reads its outcome (feed-forward).
            let later = placed[i + 1..]
                .iter()
                .any(|q| (q.lo <= hi && lo <= q.hi) || reads_measured(&prog.ops[q.op], &p.modes));
            let framed = frames
                .iter()
                .any(|f| f.col0 <= last && last <= f.col1 && f.lo <= hi && lo <= f.hi);
            if !later && !framed {
                placed[i].col = last;
            }
        }
    }

    // Per wire, the observables each output reads there, grouped by output element:
    // `mean(X), var(X) → loss`.
    let mut per_wire: Vec<Vec<(String, Vec<String>)>> = vec![Vec::new(); wires];
    let mut other_outputs = Vec::new();
    for out in &prog.outputs {
        for (i, e) in out.elements.iter().enumerate() {
            let target = if out.shape.is_empty() {
                out.name.clone()
            } else {
                format!("{}[{i}]", out.name)
            };
            let mut obs = Vec::new();
            collect_observables(e, &mut obs);
            if obs.is_empty() {
                other_outputs.push(target.clone());
            }
            for (stat, kind) in obs {
                let text = observable_text(stat, kind);
                match observable_mode(kind) {
                    Some(m) if m < wires => {
                        let list = &mut per_wire[m];
                        match list.iter_mut().find(|(t, _)| *t == target) {
                            Some((_, v)) => {
                                if !v.contains(&text) {
                                    v.push(text);
                                }
                            }
                            None => list.push((target.clone(), vec![text])),
                        }
                    }
                    _ => other_outputs.push(format!("{text} → {target}")),
                }
            }
        }
    }
    let wire_outputs = per_wire
        .into_iter()
        .map(|list| {
            list.into_iter()
                .map(|(t, v)| format!("{} → {t}", v.join(", ")))
                .collect()
        })
        .collect();
    Layout {
        wires,
        columns,
        placed,
        frames,
        barriers,
        wire_outputs,
        other_outputs,
    }
}

fn collect_measured(e: &Expr, out: &mut Vec<usize>) {
    visit_leaves(e, &mut |x| {
        if let Expr::Measured(m) = x {
            out.push(*m)
        }
    });
}

/// Whether an op's arguments use the outcome `qN` of a measurement on one of `modes`.
fn reads_measured(op: &crate::ir::program::Op, modes: &[usize]) -> bool {
    let mut read = Vec::new();
    for a in op.args.iter().chain(op.kwargs.iter().map(|(_, a)| a)) {
        if let Arg::Expr(e) = a {
            collect_measured(e, &mut read);
        }
    }
    read.iter().any(|m| modes.contains(m))
}

fn same_groups(a: &[Group], b: &[Group]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.id == y.id)
}

/// `BSgate` -> `BS`, `Sgate` -> `S`; measurements lose `Measure`; other names stay.
pub fn short_name(name: &str) -> String {
    if let Some(rest) = name.strip_prefix("Measure") {
        if !rest.is_empty() {
            return rest.to_string();
        }
    }
    match name.strip_suffix("gate") {
        Some(s) if !s.is_empty() => s.to_string(),
        _ => name.to_string(),
    }
}

fn short_args(prog: &Program, args: &[Arg], kwargs: &[(String, Arg)]) -> String {
    let mut parts: Vec<String> = args.iter().map(|a| shorten(&arg_text(prog, a))).collect();
    parts.extend(
        kwargs
            .iter()
            .map(|(k, a)| format!("{k}={}", shorten(&arg_text(prog, a)))),
    );
    parts.join(", ")
}

/// `s` cut to at most `max` characters, the last one `…` when cut.
pub fn fit(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        s.to_string()
    } else if max == 0 {
        String::new()
    } else {
        let mut t: String = s.chars().take(max - 1).collect();
        t.push('…');
        t
    }
}

fn shorten(s: &str) -> String {
    fit(s, MAX_ARG_CHARS)
}

fn arg_text(prog: &Program, a: &Arg) -> String {
    match a {
        Arg::Value(v) => value_text(v),
        Arg::Expr(e) => expr_text(prog, e, 0),
    }
}

/// A number: multiples of π with small denominators as `π/2`, `-3π/4`; else 3 significant
/// digits.
pub fn num_text(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x != 0.0 {
        for d in [1.0, 2.0, 3.0, 4.0, 6.0, 8.0] {
            let k = x * d / std::f64::consts::PI;
            let kr = k.round();
            if kr != 0.0 && kr.abs() <= 16.0 && (k - kr).abs() < 1e-9 {
                let sign = if kr < 0.0 { "-" } else { "" };
                let k = kr.abs() as i64;
                let num = if k == 1 {
                    "π".to_string()
                } else {
                    format!("{k}π")
                };
                return if d == 1.0 {
                    format!("{sign}{num}")
                } else {
                    format!("{sign}{num}/{d}")
                };
            }
        }
    }
    if x == x.round() && x.abs() < 1e6 {
        return format!("{}", x as i64);
    }
    let ax = x.abs();
    if !(1e-3..1e4).contains(&ax) {
        return format!("{x:.2e}");
    }
    // 3 significant digits, trailing zeros trimmed.
    let decimals = (2 - ax.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Int(i) => i.to_string(),
        Value::Float(f) => num_text(*f),
        Value::Complex(c) => {
            if c.im == 0.0 {
                num_text(c.re)
            } else if c.re == 0.0 {
                format!("{}i", num_text(c.im))
            } else {
                let sign = if c.im < 0.0 { "-" } else { "+" };
                format!("{}{sign}{}i", num_text(c.re), num_text(c.im.abs()))
            }
        }
        Value::Bool(b) => b.to_string(),
        Value::Str(s) => s.clone(),
        Value::Array(a) => {
            let dims: Vec<String> = a.shape.iter().map(|d| d.to_string()).collect();
            format!("[{}]", dims.join("×"))
        }
    }
}

/// `w[3]`, or `th[1,2]` for a 2-D param (row-major flat index unravelled).
fn indexed(name: &str, shape: &[usize], index: usize) -> String {
    if shape.is_empty() {
        return name.to_string();
    }
    let mut rest = index;
    let mut idx = vec![0usize; shape.len()];
    for (k, &d) in shape.iter().enumerate().rev() {
        let d = d.max(1);
        idx[k] = rest % d;
        rest /= d;
    }
    let parts: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
    format!("{name}[{}]", parts.join(","))
}

fn prec(op: BinaryOp) -> u8 {
    match op {
        BinaryOp::Add | BinaryOp::Sub => 1,
        BinaryOp::Mul | BinaryOp::Div => 2,
        BinaryOp::Pow => 3,
    }
}

/// An expression in infix form; `outer` is the precedence of the context (0 = none), so
/// parentheses appear only where needed.
pub fn expr_text(prog: &Program, e: &Expr, outer: u8) -> String {
    match e {
        Expr::Const(c) => num_text(*c),
        Expr::Input { input, index } => match prog.inputs.get(*input) {
            Some(d) => indexed(&d.name, &d.shape, *index),
            None => format!("in{input}[{index}]"),
        },
        Expr::Param { param, index } => match prog.params.get(*param) {
            Some(d) => indexed(&d.name, &d.shape, *index),
            None => format!("p{param}[{index}]"),
        },
        Expr::Free(n) => format!("{{{n}}}"),
        Expr::Measured(m) => format!("q{m}"),
        Expr::Neg(x) => format!("-{}", expr_text(prog, x, 4)),
        Expr::Binary(op, a, b) => {
            let p = prec(*op);
            let sym = match op {
                BinaryOp::Add => "+",
                BinaryOp::Sub => "-",
                BinaryOp::Mul => "*",
                BinaryOp::Div => "/",
                BinaryOp::Pow => "^",
            };
            // Left-associative except `^`: the right operand of - and / needs parentheses
            // at equal precedence.
            let (lp, rp) = if *op == BinaryOp::Pow {
                (p + 1, p)
            } else {
                (p, p + 1)
            };
            let s = format!("{}{sym}{}", expr_text(prog, a, lp), expr_text(prog, b, rp));
            if p < outer {
                format!("({s})")
            } else {
                s
            }
        }
        Expr::Call(f, args) => {
            let name = format!("{f:?}").to_lowercase();
            let a: Vec<String> = args.iter().map(|x| expr_text(prog, x, 0)).collect();
            format!("{name}({})", a.join(","))
        }
        Expr::Observable(o) => observable_text(o.stat, o.kind),
        // a short let is drawn inline; a long one (a chain of lets) by its name
        Expr::Let(s) if inlined_size_at_most(&s.expr, DRAW_INLINE_NODES) => {
            expr_text(prog, &s.expr, outer)
        }
        Expr::Let(s) => s.name.clone(),
    }
}

/// Most terms a `let` drawn inline may hold.
const DRAW_INLINE_NODES: usize = 64;

fn collect_observables(e: &Expr, out: &mut Vec<(Stat, ObservableKind)>) {
    visit_leaves(e, &mut |x| {
        if let Expr::Observable(o) = x {
            out.push((o.stat, o.kind))
        }
    });
}

fn observable_mode(k: ObservableKind) -> Option<usize> {
    match k {
        ObservableKind::X(m) | ObservableKind::P(m) | ObservableKind::N(m) => Some(m),
        ObservableKind::Quad(m, _) => Some(m),
        ObservableKind::Norm => None,
    }
}

fn observable_text(stat: Stat, k: ObservableKind) -> String {
    let inner = match k {
        ObservableKind::X(_) => "X".to_string(),
        ObservableKind::P(_) => "P".to_string(),
        ObservableKind::N(_) => "N".to_string(),
        ObservableKind::Quad(_, phi) => format!("Quad({})", num_text(phi)),
        ObservableKind::Norm => return "norm()".to_string(),
    };
    match stat {
        Stat::Mean => format!("mean({inner})"),
        Stat::Var => format!("var({inner})"),
    }
}

// ---------------------------------------------------------------- SVG

const NAME_PX: f64 = 14.0;
const ARG_PX: f64 = 11.0;
/// Average advance of a sans-serif glyph, in ems (DejaVu Sans is ~0.6).
const EM_ADV: f64 = 0.62;
const WIRE_GAP: f64 = 70.0;
const BOX_HALF: f64 = 21.0;
const COL_GAP: f64 = 16.0;
const LEFT: f64 = 56.0;

fn pad_x(inner: usize) -> f64 {
    6.0 + 8.0 * inner as f64
}

fn pad_y(inner: usize) -> f64 {
    5.0 + 20.0 * inner as f64
}

/// Label space at the top of a frame.
const FRAME_LABEL: f64 = 15.0;

fn text_w(s: &str, px: f64) -> f64 {
    s.chars().count() as f64 * px * EM_ADV
}

/// The text under a meter: `X`, `Homodyne(phi=π)`.
fn meter_label(p: &Placed) -> String {
    if p.args.is_empty() {
        p.name.clone()
    } else {
        format!("{}({})", p.name, p.args)
    }
}

fn box_w(p: &Placed) -> f64 {
    if p.measurement {
        (text_w(&meter_label(p), ARG_PX) + 12.0).max(44.0)
    } else {
        (text_w(&p.name, NAME_PX).max(text_w(&p.args, ARG_PX)) + 14.0).max(34.0)
    }
}

const STYLE: &str = "\
.wire{stroke:#000;stroke-width:1.2}\
.gate{fill:#fff;stroke:#000;stroke-width:1.3}\
.meas{fill:#f4f4f4;stroke:#000;stroke-width:1.3}\
.meter{fill:none;stroke:#000;stroke-width:1.1}\
.frame{fill:none;stroke:#555;stroke-width:1;stroke-dasharray:5,3}\
.port{fill:#000}\
text{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;fill:#000}\
.name{font-size:14px}.args{font-size:11px;fill:#333}\
.wirelabel{font-size:13px}.framelabel{font-size:11px;fill:#555;font-style:italic}\
.output{font-size:12px}.title{font-size:15px;font-weight:bold}";

/// The diagram as an SVG document. Element classes: `wire` (one `line` per mode), `gate` /
/// `meas` (one `rect` per op), `frame` (one dashed `rect` per group), `output` texts.
pub fn to_svg(prog: &Program) -> String {
    let l = layout(prog);
    let max_inner = l.frames.iter().map(|f| f.inner + 1).max().unwrap_or(0);
    let frame_room = if max_inner > 0 {
        pad_y(max_inner - 1) + FRAME_LABEL
    } else {
        0.0
    };
    let title_h = if prog.name.is_empty() { 0.0 } else { 24.0 };
    let top = 16.0 + title_h + frame_room + BOX_HALF;
    let wire_y = |w: usize| top + w as f64 * WIRE_GAP;

    // Column x centres.
    let mut widths = vec![0f64; l.columns];
    for p in &l.placed {
        widths[p.col] = widths[p.col].max(box_w(p));
    }
    let barrier_gap = if max_inner > 0 {
        2.0 * pad_x(max_inner - 1) + 6.0
    } else {
        0.0
    };
    let mut centers = Vec::with_capacity(l.columns);
    let mut x = LEFT + 12.0 + barrier_gap / 2.0;
    for (c, w) in widths.iter().enumerate() {
        if l.barriers.get(c).copied().unwrap_or(false) {
            x += barrier_gap;
        }
        centers.push(x + w / 2.0);
        x += w + COL_GAP;
    }
    let wire_end = x + barrier_gap / 2.0 + 8.0;
    let out_w = l
        .wire_outputs
        .iter()
        .map(|v| text_w(&v.join(", "), 12.0))
        .fold(0.0, f64::max);
    let bottom_extra = if l.other_outputs.is_empty() {
        0.0
    } else {
        22.0
    };
    let width = (wire_end + 10.0 + out_w + 16.0).max(200.0);
    let height = wire_y(l.wires - 1) + BOX_HALF + frame_room + bottom_extra + 16.0;
    let mut svg = Svg::new(width, height, STYLE);

    if !prog.name.is_empty() {
        svg.text(12.0, 22.0, &prog.name, "title", "start");
    }
    svg.open_group("wires");
    for w in 0..l.wires {
        let y = wire_y(w);
        svg.text(LEFT - 8.0, y + 4.5, &format!("q{w}"), "wirelabel", "end");
        svg.line(LEFT, y, wire_end, y, "wire");
    }
    svg.close_group();

    svg.open_group("frames");
    for f in &l.frames {
        let (x0, x1) = (
            centers[f.col0] - widths[f.col0] / 2.0 - pad_x(f.inner),
            centers[f.col1] + widths[f.col1] / 2.0 + pad_x(f.inner),
        );
        let y0 = wire_y(f.lo) - BOX_HALF - pad_y(f.inner) - FRAME_LABEL;
        let y1 = wire_y(f.hi) + BOX_HALF + pad_y(f.inner);
        svg.rect(x0, y0, x1 - x0, y1 - y0, "frame");
        let max_chars = ((x1 - x0 - 8.0) / (11.0 * EM_ADV)).max(0.0) as usize;
        svg.text(
            x0 + 4.0,
            y0 + 11.5,
            &fit(&f.label, max_chars),
            "framelabel",
            "start",
        );
    }
    svg.close_group();

    svg.open_group("ops");
    for p in &l.placed {
        let cx = centers[p.col];
        let w = widths[p.col].max(box_w(p));
        let y0 = wire_y(p.lo) - BOX_HALF;
        let y1 = wire_y(p.hi) + BOX_HALF;
        let mid = (y0 + y1) / 2.0;
        svg.rect(
            cx - w / 2.0,
            y0,
            w,
            y1 - y0,
            if p.measurement { "meas" } else { "gate" },
        );
        if p.measurement {
            // Meter: an arc over a needle, then the measured quantity below.
            let (mx, my) = (cx, mid + 1.0);
            svg.path(
                &format!(
                    "M {:.1} {:.1} A 11 11 0 0 1 {:.1} {:.1}",
                    mx - 11.0,
                    my,
                    mx + 11.0,
                    my
                ),
                "meter",
            );
            svg.line(mx, my, mx + 8.0, my - 11.0, "meter");
            svg.text(cx, my + 13.0, &meter_label(p), "args", "middle");
        } else if p.args.is_empty() {
            svg.text(cx, mid + 5.0, &p.name, "name", "middle");
        } else {
            svg.text(cx, mid - 2.0, &p.name, "name", "middle");
            svg.text(cx, mid + 12.0, &p.args, "args", "middle");
        }
        // Mode order marks when a multi-mode op's modes are not ascending.
        let ascending = p.modes.windows(2).all(|m| m[0] < m[1]);
        if p.modes.len() > 1 && !ascending {
            for (k, &m) in p.modes.iter().enumerate() {
                svg.text(
                    cx - w / 2.0 + 3.0,
                    wire_y(m) + 4.0,
                    &k.to_string(),
                    "args",
                    "start",
                );
            }
        } else if p.modes.len() > 1 && p.hi - p.lo + 1 > p.modes.len() {
            // Non-adjacent modes: dots on the wires the op acts on.
            for &m in &p.modes {
                svg.circle(cx - w / 2.0, wire_y(m), 3.0, "port");
            }
        }
    }
    svg.close_group();

    svg.open_group("outputs");
    for (w, outs) in l.wire_outputs.iter().enumerate() {
        if !outs.is_empty() {
            svg.text(
                wire_end + 8.0,
                wire_y(w) + 4.0,
                &outs.join(", "),
                "output",
                "start",
            );
        }
    }
    if !l.other_outputs.is_empty() {
        let y = wire_y(l.wires - 1) + BOX_HALF + frame_room + 18.0;
        let t = format!("outputs: {}", l.other_outputs.join(", "));
        svg.text(LEFT, y, &t, "output", "start");
    }
    svg.close_group();
    svg.finish()
}

// ---------------------------------------------------------------- text

/// The diagram as terminal text (box-drawing characters). Frames are shown as labelled
/// brackets above the columns they cover, one row per nesting depth.
pub fn to_text(prog: &Program) -> String {
    let l = layout(prog);
    let label = |p: &Placed| -> String {
        let n = if p.measurement {
            format!("M:{}", p.name)
        } else {
            p.name.clone()
        };
        if p.args.is_empty() {
            n
        } else {
            format!("{n}({})", p.args)
        }
    };
    let mut widths = vec![0usize; l.columns];
    for p in &l.placed {
        widths[p.col] = widths[p.col].max(label(p).chars().count() + 4);
    }
    let depth_rows = l.frames.iter().map(|f| f.depth + 1).max().unwrap_or(0);
    let prefix = format!("q{}: ", l.wires - 1).chars().count();
    let mut starts = Vec::with_capacity(l.columns);
    let mut x = prefix + 1;
    for (c, w) in widths.iter().enumerate() {
        if l.barriers.get(c).copied().unwrap_or(false) {
            x += 2;
        }
        starts.push(x);
        x += w + 1;
    }
    let wire_end = x + 1;
    let out_w = l
        .wire_outputs
        .iter()
        .map(|v| v.join(", ").chars().count() + 1)
        .max()
        .unwrap_or(0);
    let width = wire_end + out_w;
    let height = depth_rows + 3 * l.wires;
    let mut g = vec![vec![' '; width]; height];
    let wire_row = |w: usize| depth_rows + 3 * w + 1;
    let put = |g: &mut Vec<Vec<char>>, r: usize, c: usize, s: &str| {
        for (k, ch) in s.chars().enumerate() {
            if let Some(cell) = g.get_mut(r).and_then(|row| row.get_mut(c + k)) {
                *cell = ch;
            }
        }
    };
    for w in 0..l.wires {
        let r = wire_row(w);
        put(&mut g, r, 0, &format!("q{w}:"));
        g[r][prefix..wire_end].fill('─');
        let outs = l.wire_outputs[w].join(", ");
        if !outs.is_empty() {
            put(&mut g, r, wire_end + 1, &outs);
        }
    }
    for f in &l.frames {
        let x0 = starts[f.col0].saturating_sub(1);
        let x1 = starts[f.col1] + widths[f.col1];
        let r = f.depth;
        g[r][x0..=x1].fill('╌');
        g[r][x0] = '┌';
        g[r][x1] = '┐';
        let room = (x1 - x0 - 1).saturating_sub(2);
        put(&mut g, r, x0 + 1, &format!(" {} ", fit(&f.label, room)));
    }
    for p in &l.placed {
        let x0 = starts[p.col];
        let x1 = x0 + widths[p.col] - 1;
        let (r0, r1) = (wire_row(p.lo) - 1, wire_row(p.hi) + 1);
        for row in g.iter_mut().take(r1 + 1).skip(r0) {
            for cell in row.iter_mut().take(x1 + 1).skip(x0) {
                *cell = ' ';
            }
        }
        g[r0][x0..=x1].fill('─');
        g[r1][x0..=x1].fill('─');
        for row in g.iter_mut().take(r1).skip(r0 + 1) {
            row[x0] = '│';
            row[x1] = '│';
        }
        g[r0][x0] = '┌';
        g[r0][x1] = '┐';
        g[r1][x0] = '└';
        g[r1][x1] = '┘';
        for w in p.lo..=p.hi {
            let r = wire_row(w);
            if p.modes.contains(&w) {
                g[r][x0] = '┤';
                g[r][x1] = '├';
            }
        }
        let text = label(p);
        let mid = (r0 + r1) / 2;
        let tx = x0 + (widths[p.col] - text.chars().count()) / 2;
        put(&mut g, mid, tx, &text);
        let ascending = p.modes.windows(2).all(|m| m[0] < m[1]);
        if p.modes.len() > 1 && !ascending {
            for (k, &m) in p.modes.iter().enumerate() {
                put(&mut g, wire_row(m), x0 + 1, &k.to_string());
            }
        }
    }
    let mut s = String::new();
    if !prog.name.is_empty() {
        s.push_str(&prog.name);
        s.push('\n');
    }
    for row in g {
        let line: String = row.into_iter().collect();
        s.push_str(line.trim_end());
        s.push('\n');
    }
    if !l.other_outputs.is_empty() {
        s.push_str(&format!("outputs: {}\n", l.other_outputs.join(", ")));
    }
    s
}
