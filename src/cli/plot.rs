//! `lpopl plot`: learning-curve figures of the runs under a grid root.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use lpopl::eval::plot::plot_dir;
use lpopl::eval::report::Root;

#[derive(Args)]
pub struct PlotArgs {
    /// Grid roots (holding `<tasks>/<algo>/map<m>/seed<s>/`), each `DIR` or
    /// `LABEL=DIR`; a labelled root's algorithms are drawn as `<algo> (LABEL)`, so
    /// grids of one algorithm with different settings share a figure.
    #[arg(required = true, value_name = "[LABEL=]DIR")]
    dirs: Vec<Root>,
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
    let (written, warnings) = plot_dir(&args.dirs, &args.output, args.tasks.as_deref())?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    for path in written {
        outln!("{}", path.display());
    }
    Ok(())
}
