//! `cvc fmt`: rewrites circuit files in the canonical layout (in place, atomically), or with
//! `--check` / `--diff` reports what would change; `-` formats standard input to standard output.

use super::DialectArg;
use cvc::diag::render;
use std::io::IsTerminal;
use std::path::PathBuf;

/// Arguments of `cvc fmt`.
#[derive(clap::Args)]
pub struct FmtArgs {
    /// Files to format; `-` reads standard input and writes standard output.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Write nothing; list the files that would change and exit 1 if any would.
    #[arg(long)]
    pub check: bool,
    /// Write nothing; print a unified diff of each change and exit 1 if any.
    #[arg(long)]
    pub diff: bool,
    /// Override the dialect the file extension picks (standard input is `.cv` by default).
    #[arg(long, value_enum)]
    pub dialect: Option<DialectArg>,
}

/// `cvc fmt`: 0 when every file was formatted (or, with `--check`/`--diff`, already was),
/// 1 when a file would change under `--check`/`--diff` or could not be formatted.
pub fn fmt_command(a: &FmtArgs) -> i32 {
    use cvc::syntax::format::{format_source, unified_diff, FormatError};
    use std::io::{Read, Write};
    let color = render::use_color(std::io::stderr().is_terminal());
    let mut status = 0;
    for path in &a.files {
        let stdin = path.as_os_str() == "-";
        let name = if stdin {
            "<stdin>".to_string()
        } else {
            path.display().to_string()
        };
        let mut text = String::new();
        let read = if stdin {
            std::io::stdin().read_to_string(&mut text).map(|_| ())
        } else {
            std::fs::read_to_string(path).map(|t| text = t)
        };
        if let Err(e) = read {
            eprintln!("error: cannot read `{name}`: {e}");
            status = 1;
            continue;
        }
        let dialect = match a.dialect {
            Some(DialectArg::Xbb) => cvc::Dialect::Xbb,
            Some(DialectArg::Cv) => cvc::Dialect::Cv,
            None if stdin => cvc::Dialect::Cv,
            None => cvc::dialect_of(path),
        };
        let formatted = match format_source(cvc::source::FileId(0), &text, dialect) {
            Ok(f) => f,
            Err(FormatError::Syntax(diags)) => {
                let mut sources = cvc::source::SourceMap::new();
                sources.add(cvc::source::SourceFile::new(name.clone(), text.clone()));
                for d in &diags {
                    eprint!("{}", render::render(d, &sources, color));
                }
                eprintln!("error: `{name}` has syntax errors; not formatted");
                status = 1;
                continue;
            }
            Err(e) => {
                eprintln!("error: `{name}`: {e}");
                status = 1;
                continue;
            }
        };
        let changed = formatted != text;
        if a.check || a.diff {
            if changed {
                status = 1;
                if a.check {
                    println!("{name}");
                }
                if a.diff {
                    print!("{}", unified_diff(&text, &formatted, &name));
                }
            }
            continue;
        }
        if stdin {
            print!("{formatted}");
            let _ = std::io::stdout().flush();
        } else if changed {
            if let Err(e) = write_atomically(path, &formatted) {
                eprintln!("error: cannot write `{name}`: {e}");
                status = 1;
            }
        }
    }
    status
}

/// Writes a file by renaming a finished temporary file over it, so a reader (or a crash)
/// never sees half a file; the temporary sits beside the target (same file system).
fn write_atomically(path: &std::path::Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let file_name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = dir.join(format!(".{file_name}.cvc-fmt.{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        if let Ok(meta) = std::fs::metadata(path) {
            std::fs::set_permissions(&tmp, meta.permissions())?;
        }
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
