//! Tests of `cvc report` (synthetic run directories from a seeded RNG) and `cvc draw`
//! (hand-built IR programs): statistics against direct computation, SVG structure parsed as XML,
//! PNG decoded with its size checked.

use cvc::ir::program::{
    Arg, BinaryOp, Expr, Group, InputDecl, Observable, ObservableKind, Op, OutputDecl, ParamDecl,
    ParamInit, Program, Stat, Value,
};
use cvc::report::run::{self, Filter};
use cvc::report::{draw, plot, table};
use cvc::source::Span;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

// ------------------------------------------------------------------ synthetic runs

/// How a synthetic agent behaves.
#[derive(Clone, Copy)]
enum Kind {
    /// Logistic learning curve centred on episode `t0`.
    Learns { t0: f64 },
    /// Stays near 20.
    Fails,
    /// First episode above 100 (the paper drops such agents), then learns.
    LuckyStart { t0: f64 },
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cvc-report-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes RUN/summary.json and RUN/agent_NNN/episodes.csv in the layout of `cvc train`.
/// Returns the returns written, per agent.
fn write_run(dir: &Path, label: &str, kinds: &[Kind], episodes: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    std::fs::create_dir_all(dir).unwrap();
    let mut all = Vec::new();
    let mut summaries = Vec::new();
    for (a, kind) in kinds.iter().enumerate() {
        let adir = dir.join(format!("agent_{a:03}"));
        std::fs::create_dir_all(&adir).unwrap();
        let mut csv = String::from(
            "episode,return,length,policy_loss,value_loss,entropy,approx_kl,clip_fraction,mean_state_norm,skipped_updates,wall_s,cpu_s\n",
        );
        let mut rets = Vec::new();
        let (mut wall, mut cpu) = (0.0, 0.0);
        for t in 1..=episodes {
            let noise: f64 = rng.random_range(-15.0..15.0);
            let r: f64 = match *kind {
                Kind::Learns { t0 } => 200.0 / (1.0 + (-(t as f64 - t0) / 30.0).exp()) + noise,
                Kind::Fails => 20.0 + noise,
                Kind::LuckyStart { t0 } => {
                    if t == 1 {
                        150.0
                    } else {
                        200.0 / (1.0 + (-(t as f64 - t0) / 30.0).exp()) + noise
                    }
                }
            };
            let r = r.round().clamp(8.0, 200.0);
            rets.push(r);
            cpu += 0.15 + 0.001 * r;
            wall += 0.1 + 0.001 * r;
            let norm = if t % 3 == 0 {
                String::new()
            } else {
                format!("{:.4}", 0.99)
            };
            csv.push_str(&format!(
                "{t},{r},{r},0.1,0.2,0.69,0.001,0.05,{norm},0,{wall:.4},{cpu:.4}\n"
            ));
        }
        std::fs::write(adir.join("episodes.csv"), csv).unwrap();
        summaries.push(format!(
            "{{\"agent\":{a},\"seed\":{},\"final_ma20\":0,\"first_ma_195\":null,\"cpu_s\":{cpu},\"wall_s\":{wall},\"skipped_updates\":0}}",
            seed + a as u64
        ));
        all.push(rets);
    }
    let summary = format!(
        "{{\"label\":\"{label}\",\"policy\":\"classical\",\"agents\":{},\"episodes\":{episodes},\"seed\":{seed},\"agents_summary\":[{}]}}",
        kinds.len(),
        summaries.join(",")
    );
    std::fs::write(dir.join("summary.json"), summary).unwrap();
    all
}

fn standard_kinds() -> Vec<Kind> {
    vec![
        Kind::Learns { t0: 150.0 },
        Kind::Learns { t0: 220.0 },
        Kind::Fails,
        Kind::Learns { t0: 300.0 },
        Kind::LuckyStart { t0: 200.0 },
    ]
}

#[test]
fn moving_stats_match_direct_windows() {
    let xs: Vec<f64> = (0..50).map(|i| ((i * 37) % 11) as f64).collect();
    let (ma, sd) = run::moving_stats(&xs, 7);
    for t in 0..xs.len() {
        let w = &xs[t.saturating_sub(6)..=t];
        let m = w.iter().sum::<f64>() / w.len() as f64;
        let v = w.iter().map(|x| (x - m).powi(2)).sum::<f64>() / w.len() as f64;
        assert!((ma[t] - m).abs() < 1e-12);
        assert!((sd[t] - v.sqrt()).abs() < 1e-12);
    }
    assert_eq!(
        run::first_reach_and_stay(&[1.0, 5.0, 2.0, 5.0, 6.0], 5.0),
        Some(3)
    );
    assert_eq!(run::first_reach_and_stay(&[5.0, 6.0], 5.0), Some(0));
    assert_eq!(run::first_reach_and_stay(&[5.0, 4.0], 5.0), None);
}

#[test]
fn paper_filter_and_table_numbers() {
    let dir = temp_dir("table");
    let rdir = dir.join("run_a");
    let rets = write_run(&rdir, "classical", &standard_kinds(), 600, 11);
    let r = run::load_run(&rdir).unwrap();
    assert_eq!(r.agents.len(), 5);
    assert_eq!(r.label, "classical");
    assert_eq!(r.agents[3].returns, rets[3]);

    let stats = run::run_stats(&r, Filter::PAPER, 20);
    assert_eq!(stats.kept, vec![0, 1, 3], "dropped: {:?}", stats.dropped);
    let dropped: Vec<usize> = stats.dropped.iter().map(|d| d.0).collect();
    assert_eq!(dropped, vec![2, 4]);
    let none = run::run_stats(&r, Filter::None, 20);
    assert_eq!(none.kept.len(), 5);
    // The drop reasons are the paper's two criteria.
    assert!(
        stats.dropped[0].1.contains("at episode 500"),
        "{:?}",
        stats.dropped
    );
    assert!(
        stats.dropped[1].1.contains("initial return 150"),
        "{:?}",
        stats.dropped
    );
    // A run shorter than 500 episodes is judged on its first episode only.
    let short = run::AgentCurve {
        agent: 0,
        episodes: (1..=300).collect(),
        returns: rets[2][..300].to_vec(),
        cpu_s: vec![0.0; 300],
        wall_s: vec![0.0; 300],
    };
    assert_eq!(run::filter_reason(&short, Filter::PAPER), None);

    // Mean return at episode 300 over kept agents, computed directly.
    let direct: f64 = [0usize, 1, 3].iter().map(|&a| rets[a][299]).sum::<f64>() / 3.0;
    assert!((stats.mean[299] - direct).abs() < 1e-9);

    let t = table::run_table(&r, &stats);
    assert_eq!(t.kept, 3);
    let eps: Vec<usize> = t.checkpoints.iter().map(|c| c.0).collect();
    assert_eq!(
        eps,
        vec![100, 200, 300, 500],
        "600 episodes reach no 1000 checkpoint"
    );
    assert!((t.checkpoints[2].1 - direct).abs() < 1e-9);
    // The mean MA20 first reaches 195 and stays at the episode computed directly here.
    let (mma, _) = run::moving_stats(&stats.mean, 20);
    let last_below = mma.iter().rposition(|&x| x < 195.0);
    assert_eq!(
        t.mean_ma_threshold,
        last_below.map(|i| i + 2).filter(|&e| e <= 600)
    );
    // CPU per 1000 episodes: mean over all 5 agents of their last cumulative cpu_s * 1000/600.
    let cpu: f64 = rets
        .iter()
        .map(|rs| rs.iter().map(|r| 0.15 + 0.001 * r).sum::<f64>() * 1000.0 / 600.0)
        .sum::<f64>()
        / 5.0;
    assert!((t.cpu_per_1000.unwrap() - cpu).abs() < 1e-2 * cpu);
    let md = t.to_markdown(20);
    assert!(
        md.contains("| agents kept by the filter | 3 of 5 |"),
        "{md}"
    );
    assert!(md.contains("agent 2:") && md.contains("agent 4:"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_csv_is_an_error_with_a_line_number() {
    let dir = temp_dir("badcsv");
    let adir = dir.join("agent_000");
    std::fs::create_dir_all(&adir).unwrap();
    std::fs::write(adir.join("episodes.csv"), "episode,return\n1,10\n2,abc\n").unwrap();
    let err = run::load_run(&dir).unwrap_err().to_string();
    assert!(err.contains(":3:") && err.contains("abc"), "{err}");
    let empty = temp_dir("noagents");
    assert!(run::load_run(&empty).is_err());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&empty);
}

// ------------------------------------------------------------------ SVG / PNG helpers

/// (stroke or fill colour, element name) of every drawn element, from the parsed SVG.
fn elements(svg: &str) -> Vec<(String, String, String)> {
    let doc = roxmltree::Document::parse(svg).expect("SVG is well-formed XML");
    doc.descendants()
        .filter(|n| n.is_element())
        .map(|n| {
            (
                n.tag_name().name().to_string(),
                n.attribute("stroke").unwrap_or("").to_ascii_lowercase(),
                n.attribute("fill").unwrap_or("").to_ascii_lowercase(),
            )
        })
        .collect()
}

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().expect("PNG header decodes");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG data decodes");
    // The image is not blank: some pixels are dark (axes, text, curves).
    let dark = buf[..info.buffer_size()]
        .chunks(3)
        .filter(|p| p.iter().all(|&v| v < 80))
        .count();
    assert!(dark > 500, "PNG looks blank ({dark} dark pixels)");
    (info.width, info.height)
}

#[test]
fn run_figure_has_one_curve_and_band_per_kept_agent() {
    let dir = temp_dir("fig");
    let rdir = dir.join("run");
    write_run(&rdir, "single encoding", &standard_kinds(), 500, 5);
    let r = run::load_run(&rdir).unwrap();
    let stats = run::run_stats(&r, Filter::PAPER, 20);
    let k = stats.kept.len();
    assert_eq!(k, 3);
    let fig = plot::run_figure(&stats).unwrap();
    let els = elements(&fig.svg);
    // Agent curves: polylines stroked in palette colours (the mean is in its own colour).
    for (i, c) in plot::PALETTE.iter().take(k).enumerate() {
        let h = hex(*c);
        let lines = els.iter().filter(|e| e.0 == "polyline" && e.1 == h).count();
        let bands = els.iter().filter(|e| e.0 == "polygon" && e.2 == h).count();
        assert_eq!((lines, bands), (1, 1), "agent {i} colour {h}");
    }
    let unused = hex(plot::PALETTE[k]);
    assert!(!els.iter().any(|e| e.1 == unused || e.2 == unused));
    let mean = hex(plot::MEAN_COLOR);
    assert_eq!(
        els.iter()
            .filter(|e| e.0 == "polyline" && e.1 == mean)
            .count(),
        1
    );
    assert_eq!(
        els.iter()
            .filter(|e| e.0 == "polygon" && e.2 == mean)
            .count(),
        1
    );
    // The mean polyline has one point per episode.
    let doc = roxmltree::Document::parse(&fig.svg).unwrap();
    let mean_line = doc
        .descendants()
        .find(|n| {
            n.tag_name().name() == "polyline"
                && n.attribute("stroke")
                    .is_some_and(|s| s.eq_ignore_ascii_case(&mean))
        })
        .unwrap();
    assert_eq!(
        mean_line
            .attribute("points")
            .unwrap()
            .split_whitespace()
            .count(),
        500
    );
    // Titles and axis descriptions are text.
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect();
    assert!(
        texts.iter().any(|t| t.contains("single encoding")),
        "{texts:?}"
    );
    assert!(texts.iter().filter(|t| t.as_str() == "episode").count() == 2);
    assert_eq!(png_size(&fig.png), plot::RUN_SIZE);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_writes_figures_comparison_and_summary() {
    let dir = temp_dir("cmp");
    let labels = ["classical", "single", "re-uploading"];
    let mut dirs = Vec::new();
    for (i, l) in labels.iter().enumerate() {
        let d = dir.join(l);
        write_run(&d, l, &standard_kinds(), 250, 100 + i as u64);
        dirs.push(d);
    }
    let out = dir.join("out");
    let rep = cvc::report::report(&dirs, &out, Filter::None, 20).unwrap();
    for l in labels {
        assert!(out.join(format!("{l}.svg")).exists());
        assert!(out.join(format!("{l}.png")).exists());
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert_eq!(md.matches("## ").count(), 3);
    assert_eq!(rep.files.len(), 3 * 2 + 2 + 1);
    let svg = std::fs::read_to_string(out.join("compare.svg")).unwrap();
    let els = elements(&svg);
    for (i, c) in plot::PALETTE.iter().take(3).enumerate() {
        let h = hex(*c);
        // One curve per run; the legend swatch is a filled rect, not a polyline.
        assert_eq!(
            els.iter().filter(|e| e.0 == "polyline" && e.1 == h).count(),
            1,
            "run {i}"
        );
        assert_eq!(
            els.iter().filter(|e| e.0 == "polygon" && e.2 == h).count(),
            1,
            "run {i}"
        );
    }
    let png = std::fs::read(out.join("compare.png")).unwrap();
    assert_eq!(png_size(&png), plot::COMPARE_SIZE);
    let _ = std::fs::remove_dir_all(&dir);
}

// ------------------------------------------------------------------ circuits

fn op(name: &str, args: Vec<Arg>, modes: Vec<usize>, groups: Vec<Group>) -> Op {
    Op {
        name: name.into(),
        args,
        kwargs: vec![],
        modes,
        has_parens: true,
        span: Span::default(),
        groups,
        inserted: None,
    }
}

fn f(x: f64) -> Arg {
    Arg::Value(Value::Float(x))
}

fn param(i: usize) -> Arg {
    Arg::Expr(Expr::Param { param: 0, index: i })
}

fn empty_program(name: &str, modes: usize) -> Program {
    Program {
        name: name.into(),
        version: "1.0".into(),
        target: None,
        program_type: None,
        modes,
        cutoff: Some(16),
        inputs: vec![],
        params: vec![],
        free_params: vec![],
        outputs: vec![],
        ops: vec![],
    }
}

/// The paper's re-uploading circuit with `layers` layers, each a loop iteration.
fn paper_circuit(layers: usize) -> Program {
    let mut p = empty_program("reupload", 2);
    p.inputs.push(InputDecl {
        name: "x".into(),
        shape: vec![2],
        span: Span::default(),
    });
    p.params.push(ParamDecl {
        name: "w".into(),
        shape: vec![14 * layers],
        init: ParamInit::Normal {
            mean: 0.0,
            std: 0.1,
        },
        span: Span::default(),
    });
    for m in 0..2 {
        p.ops
            .push(op("Sgate", vec![f(0.5), f(0.0)], vec![m], vec![]));
    }
    let half_pi = f(std::f64::consts::FRAC_PI_2);
    for l in 0..layers {
        let g = vec![Group {
            id: l,
            label: format!("for l = {l}"),
        }];
        let mut k = 14 * l;
        let mut next = || {
            k += 1;
            param(k - 1)
        };
        for m in 0..2 {
            let x = Arg::Expr(Expr::Input { input: 0, index: m });
            p.ops
                .push(op("Dgate", vec![x, half_pi.clone()], vec![m], g.clone()));
        }
        p.ops
            .push(op("BSgate", vec![next(), next()], vec![0, 1], g.clone()));
        for name in ["Dgate", "Rgate"] {
            for m in 0..2 {
                let args = if name == "Dgate" {
                    vec![next(), f(0.0)]
                } else {
                    vec![next()]
                };
                p.ops.push(op(name, args, vec![m], g.clone()));
            }
        }
        p.ops
            .push(op("BSgate", vec![next(), next()], vec![0, 1], g.clone()));
        for name in ["Sgate", "Rgate", "Kgate"] {
            for m in 0..2 {
                let args = if name == "Sgate" {
                    vec![next(), f(0.0)]
                } else {
                    vec![next()]
                };
                p.ops.push(op(name, args, vec![m], g.clone()));
            }
        }
    }
    let tau = Expr::Const(1.0);
    p.outputs.push(OutputDecl {
        name: "logits".into(),
        shape: vec![2],
        elements: (0..2)
            .map(|m| {
                Expr::Binary(
                    BinaryOp::Div,
                    Box::new(Expr::Observable(Observable {
                        stat: Stat::Mean,
                        kind: ObservableKind::P(m),
                    })),
                    Box::new(tau.clone()),
                )
            })
            .collect(),
        span: Span::default(),
    });
    p
}

/// With CVC_TEST_DUMP=DIR set, drawings are also written there for a person to look at.
fn dump(name: &str, text: &str) {
    if let Ok(d) = std::env::var("CVC_TEST_DUMP") {
        let _ = std::fs::write(Path::new(&d).join(name), text);
    }
}

fn count_class(svg: &str, tag: &str, class: &str) -> usize {
    let doc = roxmltree::Document::parse(svg).expect("SVG is well-formed XML");
    doc.descendants()
        .filter(|n| n.tag_name().name() == tag && n.attribute("class") == Some(class))
        .count()
}

#[test]
fn paper_circuit_drawing_structure() {
    let p = paper_circuit(3);
    let svg = draw::to_svg(&p);
    dump("paper.svg", &svg);
    dump("paper.txt", &draw::to_text(&p));
    assert_eq!(count_class(&svg, "line", "wire"), 2);
    assert_eq!(count_class(&svg, "rect", "gate"), p.ops.len());
    assert_eq!(p.ops.len(), 2 + 3 * 14);
    assert_eq!(count_class(&svg, "rect", "frame"), 3);
    assert_eq!(count_class(&svg, "rect", "meas"), 0);
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let texts: Vec<&str> = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .filter_map(|n| n.text())
        .collect();
    for want in [
        "for l = 0",
        "for l = 2",
        "BS",
        "w[0], w[1]",
        "x[1], π/2",
        "mean(P) → logits[1]",
    ] {
        assert!(texts.contains(&want), "missing text {want:?} in {texts:?}");
    }
    // Two-mode gates span both wires: their boxes are taller than one-mode boxes.
    let heights: Vec<f64> = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("gate"))
        .map(|n| n.attribute("height").unwrap().parse().unwrap())
        .collect();
    let tall = heights.iter().filter(|&&h| h > 60.0).count();
    assert_eq!(tall, 2 * 3, "{heights:?}");

    // Layout: frames are disjoint in columns and in order; ops of layer l lie inside frame l.
    let l = draw::layout(&p);
    assert_eq!(l.frames.len(), 3);
    for w in l.frames.windows(2) {
        assert!(w[0].col1 < w[1].col0);
    }
    // Per layer: D, BS, D, R, BS, S, R, K = 8 columns (modes packed in parallel).
    assert_eq!(l.columns, 1 + 3 * 8);
}

#[test]
fn measurements_nested_groups_and_text_rendering() {
    let mut p = empty_program("teleport", 3);
    p.free_params.push("phi".into());
    let outer = Group {
        id: 0,
        label: "prep(0.1) | [0, 1]".into(),
    };
    let inner = Group {
        id: 1,
        label: "for k = 0".into(),
    };
    p.ops.push(op(
        "Coherent",
        vec![f(0.1), f(0.0)],
        vec![0],
        vec![outer.clone()],
    ));
    p.ops.push(op(
        "Sgate",
        vec![Arg::Expr(Expr::Free("phi".into())), f(0.0)],
        vec![1],
        vec![outer.clone(), inner.clone()],
    ));
    p.ops.push(op(
        "BSgate",
        vec![f(std::f64::consts::FRAC_PI_4), f(0.0)],
        vec![2, 0],
        vec![],
    ));
    p.ops.push(op(
        "Xgate",
        vec![Arg::Expr(Expr::Binary(
            BinaryOp::Mul,
            Box::new(Expr::Measured(0)),
            Box::new(Expr::Binary(
                BinaryOp::Add,
                Box::new(Expr::Const(1.0)),
                Box::new(Expr::Const(2.5)),
            )),
        ))],
        vec![2],
        vec![],
    ));
    p.ops.push(op("MeasureX", vec![], vec![0], vec![]));
    let mut hom = op("MeasureHomodyne", vec![], vec![1], vec![]);
    hom.kwargs.push(("phi".into(), f(std::f64::consts::PI)));
    p.ops.push(hom);
    p.outputs.push(OutputDecl {
        name: "n".into(),
        shape: vec![],
        elements: vec![Expr::Observable(Observable {
            stat: Stat::Mean,
            kind: ObservableKind::Norm,
        })],
        span: Span::default(),
    });

    let svg = draw::to_svg(&p);
    dump("teleport.svg", &svg);
    dump("teleport.txt", &draw::to_text(&p));
    assert_eq!(count_class(&svg, "line", "wire"), 3);
    assert_eq!(count_class(&svg, "rect", "gate"), 4);
    assert_eq!(count_class(&svg, "rect", "meas"), 2);
    assert_eq!(count_class(&svg, "path", "meter"), 2);
    assert_eq!(count_class(&svg, "rect", "frame"), 2);
    // BS | (2, 0) spans wires 0..=2 and marks its mode order.
    let l = draw::layout(&p);
    let bs = l.placed.iter().find(|q| q.name == "BS").unwrap();
    assert_eq!((bs.lo, bs.hi), (0, 2));
    assert_eq!(bs.args, "π/4, 0");
    let x = l.placed.iter().find(|q| q.name == "X").unwrap();
    assert_eq!(x.args, "q0*(1+2.5)");
    let inner_frame = l.frames.iter().find(|f| f.id == 1).unwrap();
    let outer_frame = l.frames.iter().find(|f| f.id == 0).unwrap();
    assert_eq!(
        (inner_frame.depth, outer_frame.depth, outer_frame.inner),
        (1, 0, 1)
    );
    assert!(outer_frame.lo <= inner_frame.lo && inner_frame.hi <= outer_frame.hi);
    assert_eq!(l.other_outputs, vec!["norm() → n".to_string()]);

    let txt = draw::to_text(&p);
    let lines: Vec<&str> = txt.lines().collect();
    assert!(lines[0] == "teleport");
    for want in [
        "S({phi}, 0)",
        "M:X",
        "M:Homodyne(phi=π)",
        "BS(π/4, 0)",
        "prep(0.1) | [0, 1]",
        "for k = 0",
    ] {
        assert!(txt.contains(want), "missing {want:?} in\n{txt}");
    }
    // Three wire rows, each starting with its label.
    for w in 0..3 {
        assert_eq!(
            lines
                .iter()
                .filter(|l| l.starts_with(&format!("q{w}:")))
                .count(),
            1,
            "\n{txt}"
        );
    }
    // The measured wire rows end in a box edge then wire, never in a stray character.
    assert!(txt.contains("outputs: norm() → n"));
}

#[test]
fn number_formatting() {
    assert_eq!(draw::num_text(std::f64::consts::FRAC_PI_2), "π/2");
    assert_eq!(draw::num_text(-3.0 * std::f64::consts::FRAC_PI_4), "-3π/4");
    assert_eq!(draw::num_text(std::f64::consts::PI), "π");
    assert_eq!(draw::num_text(0.5), "0.5");
    assert_eq!(draw::num_text(0.12345), "0.123");
    assert_eq!(draw::num_text(12.345), "12.3");
    assert_eq!(draw::num_text(2.0), "2");
    assert_eq!(draw::num_text(1.0e-5), "1.00e-5");
    // Long symbolic args are cut.
    let mut p = empty_program("", 1);
    p.params.push(ParamDecl {
        name: "weights".into(),
        shape: vec![100],
        init: ParamInit::Zeros,
        span: Span::default(),
    });
    let long = Expr::Binary(
        BinaryOp::Add,
        Box::new(Expr::Param {
            param: 0,
            index: 42,
        }),
        Box::new(Expr::Param {
            param: 0,
            index: 43,
        }),
    );
    p.ops
        .push(op("Rgate", vec![Arg::Expr(long)], vec![0], vec![]));
    let l = draw::layout(&p);
    assert_eq!(l.placed[0].args.chars().count(), draw::MAX_ARG_CHARS);
    assert!(l.placed[0].args.ends_with('…'));
}

// ------------------------------------------------------------------ circuits from files

fn compile_fixture(name: &str) -> Program {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/report")
        .join(name);
    match cvc::compile(&path, &cvc::Options::default()) {
        Ok(p) => p,
        Err(d) => panic!("{name} does not compile: {d:?}"),
    }
}

fn texts_of(svg: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(svg).expect("SVG is well-formed XML");
    doc.descendants()
        .filter(|n| n.tag_name().name() == "text")
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect()
}

#[test]
fn reupload_file_drawing() {
    let p = compile_fixture("cartpole_reupload.cv");
    let svg = draw::to_svg(&p);
    dump("cartpole_reupload.svg", &svg);
    // The paper's circuit: 2 squeezers, then 3 layers of 2 encoding D + 12 trainable gates.
    assert_eq!(p.ops.len(), 2 + 3 * 14);
    assert_eq!(count_class(&svg, "line", "wire"), 2);
    assert_eq!(count_class(&svg, "rect", "gate"), 44);
    assert_eq!(count_class(&svg, "rect", "frame"), 3);
    let texts = texts_of(&svg);
    for want in [
        "th[0,0], th[0,1]",
        "th[2,12]",
        "0.5, 0",
        "mean(P) → logits[0]",
        "mean(P) → logits[1]",
    ] {
        assert!(
            texts.iter().any(|t| t == want),
            "missing {want:?} in {texts:?}"
        );
    }
    // Symbolic encoding args are shortened with an ellipsis, the phase stays readable.
    assert!(texts.iter().any(|t| t.ends_with("…, π/2")), "{texts:?}");
    let txt = draw::to_text(&p);
    assert_eq!(txt.lines().filter(|l| l.starts_with('q')).count(), 2);
    assert_eq!(txt.matches("for l = ").count(), 3);
}

#[test]
fn def_inside_loop_nests_frames() {
    let p = compile_fixture("cvnn_layer.cv");
    let svg = draw::to_svg(&p);
    dump("cvnn_layer.svg", &svg);
    let l = draw::layout(&p);
    // 4 loop iterations, each holding one cv_layer expansion.
    let outer: Vec<_> = l.frames.iter().filter(|f| f.depth == 0).collect();
    let inner: Vec<_> = l.frames.iter().filter(|f| f.depth == 1).collect();
    assert_eq!((outer.len(), inner.len()), (4, 4));
    for (o, i) in outer.iter().zip(&inner) {
        assert!(o.col0 <= i.col0 && i.col1 <= o.col1 && o.inner == 1 && i.inner == 0);
    }
    assert_eq!(count_class(&svg, "rect", "frame"), 8);
    assert_eq!(count_class(&svg, "rect", "gate"), p.ops.len());
    // Long def labels are cut (ending in …) to fit their frame's width.
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let group = doc
        .descendants()
        .find(|n| n.attribute("class") == Some("frames"))
        .unwrap();
    let kids: Vec<_> = group.children().filter(|n| n.is_element()).collect();
    assert_eq!(kids.len(), 16);
    let mut cut = 0;
    for pair in kids.chunks(2) {
        let width: f64 = pair[0].attribute("width").unwrap().parse().unwrap();
        let label = pair[1].text().unwrap_or("");
        // 11 px italic DejaVu Sans advances ~0.62 em per glyph.
        assert!(
            label.chars().count() as f64 * 11.0 * 0.62 <= width,
            "{label}"
        );
        cut += usize::from(label.ends_with('…'));
    }
    assert_eq!(
        cut, 4,
        "the four def labels are long, the loop labels are not"
    );
    assert_eq!(l.other_outputs, vec!["norm() → norm".to_string()]);
}

#[test]
fn measurements_go_last_unless_fed_forward() {
    let p = compile_fixture("measure_feedforward.cv");
    let svg = draw::to_svg(&p);
    dump("measure_feedforward.svg", &svg);
    dump("measure_feedforward.txt", &draw::to_text(&p));
    assert_eq!(count_class(&svg, "line", "wire"), 3);
    assert_eq!(count_class(&svg, "rect", "meas"), 3);
    assert_eq!(count_class(&svg, "rect", "gate"), 4);
    let l = draw::layout(&p);
    let col = |name: &str| l.placed.iter().find(|q| q.name == name).unwrap().col;
    let last = l.columns - 1;
    // X(q0) reads MeasureX's outcome: the meter stays before it.
    let mx = l
        .placed
        .iter()
        .find(|q| q.measurement && q.name == "X")
        .unwrap();
    let xg = l
        .placed
        .iter()
        .find(|q| !q.measurement && q.name == "X")
        .unwrap();
    assert!(mx.col < xg.col);
    // The other two meters end their wires.
    assert_eq!(col("Homodyne"), last);
    assert_eq!(col("Fock"), last);
    // BS | [2, 0] spans all three wires and marks its mode order.
    let bs = l.placed.iter().find(|q| q.name == "BS").unwrap();
    assert_eq!((bs.lo, bs.hi, bs.modes.clone()), (0, 2, vec![2, 0]));
}

#[test]
fn draw_cli_picks_svg_from_the_out_extension() {
    let dir = temp_dir("draw_cli");
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/circuits/cartpole_single.cv");
    let run = |out: &Path, extra: &[&str]| {
        let st = std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
            .arg("draw")
            .arg(file)
            .arg("--out")
            .arg(out)
            .args(extra)
            .status()
            .expect("run cvc draw");
        assert!(st.success());
        std::fs::read_to_string(out).expect("drawing")
    };
    let svg = run(&dir.join("c.svg"), &[]);
    let doc = roxmltree::Document::parse(&svg).expect("the .svg output is SVG");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let txt = run(&dir.join("c.txt"), &[]);
    assert!(
        txt.contains("q0:") && !txt.contains("<svg"),
        "text by default"
    );
    let forced = run(&dir.join("d.txt"), &["--format", "svg"]);
    assert!(forced.contains("<svg"), "--format wins over the extension");
    let _ = std::fs::remove_dir_all(dir);
}
