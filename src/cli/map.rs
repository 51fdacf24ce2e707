//! `lpopl map`: generate, search adversarial maps, show.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use indicatif::{ProgressBar, ProgressStyle};

use lpopl::env::craft::{draw, Cell, CraftMap, LEGEND};
use lpopl::env::generate::generate;
use lpopl::env::svg::Grid;
use lpopl::eval::adversarial::search;

#[derive(Subcommand)]
pub enum MapCommand {
    /// Print (or write) a random map like the paper's.
    Generate {
        /// The seed.
        #[arg(long)]
        seed: u64,
        /// Write the map to this file instead of stdout.
        #[arg(short, long, value_name = "FILE")]
        output: Option<PathBuf>,
    },
    /// Rank random maps by how much a myopic solution of the sequence tasks loses
    /// (in steps, summed over the ten tasks) and keep the worst.
    Adversarial {
        /// How many random maps to score.
        #[arg(long)]
        candidates: usize,
        /// How many to keep.
        #[arg(long)]
        keep: usize,
        /// The seed of the candidates' seeds.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The folder to write the kept maps into.
        #[arg(long, default_value = "adversarial")]
        out: PathBuf,
    },
    /// Print a map with a legend, or draw it as SVG.
    Show {
        /// A map file, or `0`..`9` for the paper's maps.
        map: String,
        /// Write an SVG drawing to this file.
        #[arg(long, value_name = "FILE")]
        svg: Option<PathBuf>,
    },
}

pub fn run(cmd: MapCommand) -> Result<()> {
    match cmd {
        MapCommand::Generate { seed, output } => {
            let text = generate(seed).to_string();
            match output {
                Some(path) => std::fs::write(&path, text)
                    .with_context(|| format!("cannot write {}", path.display()))?,
                None => out!("{text}"),
            }
        }
        MapCommand::Adversarial {
            candidates,
            keep,
            seed,
            out,
        } => {
            let bar = ProgressBar::new(candidates as u64);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} maps, eta {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            let kept = search(candidates, keep, seed, || bar.inc(1))?;
            bar.finish_and_clear();
            std::fs::create_dir_all(&out)
                .with_context(|| format!("cannot create {}", out.display()))?;
            outln!("rank  seed                  loss  file");
            for (i, c) in kept.iter().enumerate() {
                let path = out.join(format!("adversarial_{i}.txt"));
                std::fs::write(&path, c.map.to_string())
                    .with_context(|| format!("cannot write {}", path.display()))?;
                outln!("{i:>4}  {:<20}  {:>4}  {}", c.seed, c.loss, path.display());
            }
        }
        MapCommand::Show { map, svg } => {
            let m = CraftMap::load(&map).with_context(|| format!("cannot load map `{map}`"))?;
            out!("{}", draw(&m, m.agent()));
            if let Some(path) = svg {
                std::fs::write(&path, to_svg(&m))
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
        }
    }
    Ok(())
}

/// The map as an SVG drawing: walls dark, objects coloured with their letter.
fn to_svg(m: &CraftMap) -> String {
    let mut g = Grid::new(m.width(), m.height(), 24, 14);
    for r in 0..m.height() {
        for c in 0..m.width() {
            match m.cell(r, c) {
                Cell::Wall => g.fill(r, c, "#37474f", false),
                Cell::Object(l) => {
                    let colour = LEGEND.iter().find(|e| e.0 == l).map_or("#ccc", |e| e.2);
                    g.fill(r, c, colour, true);
                    g.letter(r, c, l, "#000");
                }
                Cell::Empty => {}
            }
            if (r, c) == m.agent() {
                g.disc(r, c, g.cell() / 3, "#d32f2f");
                g.letter(r, c, 'A', "#fff");
            }
        }
    }
    g.finish()
}
