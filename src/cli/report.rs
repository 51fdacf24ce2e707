//! `lpopl report`: a markdown table of the runs under one or more grid roots.

use anyhow::Result;
use clap::Args;

use lpopl::eval::report::{load_roots, markdown, summarise, Root};

#[derive(Args)]
pub struct ReportArgs {
    /// Grid roots (holding `<tasks>/<algo>/map<m>/seed<s>/`), each `DIR` or
    /// `LABEL=DIR`; a labelled root's algorithms are reported as `<algo> (LABEL)`.
    #[arg(required = true, value_name = "[LABEL=]DIR")]
    dirs: Vec<Root>,
}

pub fn run(args: ReportArgs) -> Result<()> {
    let names: Vec<String> = args
        .dirs
        .iter()
        .map(|r| r.dir.display().to_string())
        .collect();
    let loaded = load_roots(&args.dirs)?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    if loaded.runs.is_empty() {
        anyhow::bail!("no runs under {}", names.join(", "));
    }
    out!("{}", markdown(&summarise(&loaded.runs)));
    Ok(())
}
