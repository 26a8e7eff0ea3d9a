//! Reading design files for the commands, and printing values as JSON.

use std::fs;
use std::path::Path;

use anyhow::anyhow;
use flyknot::{Design, Plan, plan};

/// Reads and validates a design; every problem becomes one line naming the file.
pub(crate) fn load_design(path: &Path) -> anyhow::Result<Design> {
    let text = fs::read_to_string(path)
        .map_err(|e| anyhow!("{}: cannot read the design: {e}", path.display()))?;
    Design::from_json(&text).map_err(|errs| {
        anyhow!(
            errs.0
                .iter()
                .map(|e| {
                    if e.path.is_empty() {
                        format!("{}: {}", path.display(), e.reason)
                    } else {
                        format!("{}: {}: {}", path.display(), e.path, e.reason)
                    }
                })
                .collect::<Vec<_>>()
                .join("\n")
        )
    })
}

/// Reads, validates and plans a design, keeping the design.
pub(crate) fn load_planned(path: &Path) -> anyhow::Result<(Design, Plan)> {
    let design = load_design(path)?;
    let plan = plan(&design).map_err(|errs| anyhow!("{}: {errs}", path.display()))?;
    Ok((design, plan))
}

/// Writes one line to standard output, like `println!`, without panicking when the reader
/// has gone (`flyknot knots | head`): the rest of the output is then dropped quietly, which is
/// what a pipe's reader asked for. Any other write error is returned.
pub(crate) fn emit_line(line: std::fmt::Arguments<'_>) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{line}") {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

/// `println!` for the commands, through [`emit_line`]: `emit!("{x}")?`.
macro_rules! emit {
    ($($arg:tt)*) => {
        $crate::files::emit_line(format_args!($($arg)*))
    };
}
pub(crate) use emit;

/// `value` as pretty JSON (the plan and every listing the commands print).
pub(crate) fn to_json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string_pretty(value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}
