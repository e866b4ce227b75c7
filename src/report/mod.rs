//! Pictures: learning-curve reports from `cvc train` run directories (`run`, `plot`, `table`)
//! and circuit diagrams from the IR (`draw`).

pub mod draw;
pub mod plot;
pub mod run;
pub mod svg;
pub mod table;

use std::path::{Path, PathBuf};

/// Errors of the report and drawing code.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}:{line}: {msg}")]
    Csv {
        path: PathBuf,
        line: usize,
        msg: String,
    },
    #[error("{0}: no agent_*/episodes.csv found")]
    NoAgents(PathBuf),
    #[error("plotting failed: {0}")]
    Plot(String),
}

/// What `cvc report` wrote.
#[derive(Debug, Default)]
pub struct ReportOutput {
    pub files: Vec<PathBuf>,
    /// The Markdown summary of all runs (also written to `summary.md`).
    pub markdown: String,
}

fn write(path: &Path, bytes: &[u8], out: &mut ReportOutput) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|e| ReportError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    out.files.push(path.to_path_buf());
    Ok(())
}

/// A file-name-safe form of a run label.
pub fn slug(label: &str) -> String {
    let s: String = label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "run".into()
    } else {
        s
    }
}

/// `cvc report`: for each run directory the paper's figure (`<label>.svg/.png`) and its table,
/// for two or more runs also `compare.svg/.png`, and all tables in `summary.md`, under `out`.
pub fn report(
    dirs: &[PathBuf],
    out_dir: &Path,
    filter: run::Filter,
    window: usize,
) -> Result<ReportOutput, ReportError> {
    std::fs::create_dir_all(out_dir).map_err(|e| ReportError::Io {
        path: out_dir.to_path_buf(),
        source: e,
    })?;
    let mut out = ReportOutput::default();
    let mut all = Vec::new();
    let mut used = std::collections::HashSet::new();
    for dir in dirs {
        let r = run::load_run(dir)?;
        let stats = run::run_stats(&r, filter, window);
        let mut name = slug(&r.label);
        let mut k = 2;
        while !used.insert(name.clone()) {
            name = format!("{}_{k}", slug(&r.label));
            k += 1;
        }
        let fig = plot::run_figure(&stats)?;
        write(
            &out_dir.join(format!("{name}.svg")),
            fig.svg.as_bytes(),
            &mut out,
        )?;
        write(&out_dir.join(format!("{name}.png")), &fig.png, &mut out)?;
        let t = table::run_table(&r, &stats);
        out.markdown.push_str(&t.to_markdown(window));
        out.markdown.push('\n');
        all.push(stats);
    }
    if all.len() > 1 {
        let fig = plot::compare_figure(&all)?;
        write(&out_dir.join("compare.svg"), fig.svg.as_bytes(), &mut out)?;
        write(&out_dir.join("compare.png"), &fig.png, &mut out)?;
    }
    let md = format!("# Training report\n\n{}", out.markdown);
    write(&out_dir.join("summary.md"), md.as_bytes(), &mut out)?;
    Ok(out)
}
