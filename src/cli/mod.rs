//! The command line: one file per subcommand.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// `println!` to stdout that ends the program quietly when stdout is closed (a
/// pipe into `head`), instead of panicking.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($t)*) {
            $crate::cli::stdout_failed(e);
        }
    }};
}

/// `print!` with the same handling as [`outln!`].
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = write!(std::io::stdout(), $($t)*) {
            $crate::cli::stdout_failed(e);
        }
    }};
}

/// Exits when stdout cannot be written: 0 when its reader went away, else 1.
pub fn stdout_failed(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("error: cannot write to stdout: {e}");
    std::process::exit(1);
}

mod eval;
mod ltl;
mod map;
mod optimal;
mod play;
mod plot;
mod report;
mod reproduce;
mod slurm;
mod train;
mod zones;

/// Teach many co-safe LTL tasks at once to an RL agent (LPOPL, AAMAS 2018).
#[derive(Parser)]
#[command(name = "lpopl", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse, progress and check formulas; extract sub-tasks.
    #[command(subcommand)]
    Ltl(ltl::LtlCommand),
    /// The fewest steps and optimal value of every task of a set on a craft map.
    Optimal(optimal::OptimalArgs),
    /// Generate, search and show craft maps.
    #[command(subcommand)]
    Map(map::MapCommand),
    /// Walk a craft map from the terminal (w/a/s/d, q to quit).
    Play(play::PlayArgs),
    /// Print a markdown table of final scores of the runs under a grid root.
    Report(report::ReportArgs),
    /// Draw learning curves of the runs under a grid root (PNG or SVG).
    Plot(plot::PlotArgs),
    /// Run a saved agent's greedy policy on each task and show the trajectories.
    Eval(eval::EvalArgs),
    /// Train one agent and write its run folder (config, learning curve, summary).
    Train(train::TrainArgs),
    /// Run or list the experiment grid (task set × algorithm × map × seed).
    Reproduce(reproduce::ReproduceArgs),
    /// Show the continuous zones world's layouts and its tasks' references.
    #[command(subcommand)]
    Zones(zones::ZonesCommand),
}

/// Parses the arguments, runs the command and maps errors to exit codes:
/// 0 ok, 1 failure, 2 usage.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match cli.command {
        Command::Ltl(c) => ltl::run(c),
        Command::Optimal(a) => optimal::run(a),
        Command::Map(c) => map::run(c),
        Command::Play(a) => play::run(a),
        Command::Report(a) => report::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Reproduce(a) => reproduce::run(a),
        Command::Zones(c) => zones::run(c),
        Command::Train(a) => train::run_cmd(a),
        Command::Eval(a) => eval::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
