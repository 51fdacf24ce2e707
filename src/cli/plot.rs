//! `lpopl plot`: learning-curve figures of the runs under a grid root.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use lpopl::eval::plot::plot_dir;

#[derive(Args)]
pub struct PlotArgs {
    /// The grid root (holding `<tasks>/<algo>/map<m>/seed<s>/`).
    dir: PathBuf,
    /// The figure file, `.png` or `.svg`. If the runs hold several task sets and
    /// no `--tasks` is given, one file per set is written, named
    /// `FIGURE-<tasks>.<ext>`.
    #[arg(short, long, value_name = "FIGURE")]
    output: PathBuf,
    /// Plot this task set only (e.g. `sequence`), into FIGURE itself.
    #[arg(long)]
    tasks: Option<String>,
}

pub fn run(args: PlotArgs) -> Result<()> {
    let (written, warnings) = plot_dir(&args.dir, &args.output, args.tasks.as_deref())
        .with_context(|| format!("plotting the runs under {}", args.dir.display()))?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    for path in written {
        outln!("{}", path.display());
    }
    Ok(())
}
