//! `lpopl report`: a markdown table of the runs under a grid root.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use lpopl::eval::report::{load_runs, markdown, summarise};

#[derive(Args)]
pub struct ReportArgs {
    /// The grid root (holding `<tasks>/<algo>/map<m>/seed<s>/`).
    dir: PathBuf,
}

pub fn run(args: ReportArgs) -> Result<()> {
    let loaded = load_runs(&args.dir)
        .with_context(|| format!("reading runs under {}", args.dir.display()))?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    if loaded.runs.is_empty() {
        anyhow::bail!("no runs under {}", args.dir.display());
    }
    out!("{}", markdown(&summarise(&loaded.runs)));
    Ok(())
}
