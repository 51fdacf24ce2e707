//! Layouts of the letter world: the 7×7 torus, where the letters lie, random
//! layouts by seed and the text format.
//!
//! The text format is described on [`Layout`].

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

use crate::ltl::{Label, Prop};

/// The side of the grid.
pub const SIZE: usize = 7;
/// The number of cells, `SIZE * SIZE`.
pub const CELLS: usize = SIZE * SIZE;
/// The letters, in proposition order.
pub const LETTERS: [char; 12] = ['a', 'b', 'c', 'd', 'e', 'f', 'g', 'h', 'i', 'j', 'k', 'l'];
/// How many cells hold each letter in a benchmark layout.
pub const COPIES: usize = 2;
/// The agent's start `(row, col)`; it holds no letter.
pub const START: (usize, usize) = (0, 0);

/// The actions, in index order.
pub const ACTION_NAMES: [&str; 4] = ["up", "down", "left", "right"];
/// Action 0: one row up (row − 1, wrapping from row 0 to row 6).
pub const UP: usize = 0;
/// Action 1: one row down (row + 1, wrapping from row 6 to row 0).
pub const DOWN: usize = 1;
/// Action 2: one column left (column − 1, wrapping from column 0 to column 6).
pub const LEFT: usize = 2;
/// Action 3: one column right (column + 1, wrapping from column 6 to column 0).
pub const RIGHT: usize = 3;

/// The cell `(row, col)` after `action` from `pos`, wrapping at the edges; an
/// action of 4 or more leaves the position as it is.
#[inline]
pub fn moved(pos: (usize, usize), action: usize) -> (usize, usize) {
    let (r, c) = pos;
    match action {
        UP => ((r + SIZE - 1) % SIZE, c),
        DOWN => ((r + 1) % SIZE, c),
        LEFT => (r, (c + SIZE - 1) % SIZE),
        RIGHT => (r, (c + 1) % SIZE),
        _ => pos,
    }
}

/// The cells visited by `actions` from [`START`], the start first (one more
/// cell than actions).
pub fn path_of(actions: &[usize]) -> Vec<(usize, usize)> {
    let mut pos = START;
    let mut path = Vec::with_capacity(actions.len() + 1);
    path.push(pos);
    for &a in actions {
        pos = moved(pos, a);
        path.push(pos);
    }
    path
}

/// The proposition of a letter `a`–`l`.
pub fn letter_prop(letter: char) -> Option<Prop> {
    LETTERS
        .iter()
        .position(|&l| l == letter)
        .map(|i| Prop(i as u8))
}

/// What is wrong with a layout: a text that is not one, or (from
/// [`Layout::validate`]) a layout that breaks the benchmark's rules. Rows and
/// columns are counted from 1.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum LayoutError {
    /// Not seven rows.
    #[error("a letter layout has {SIZE} rows, not {0}")]
    Rows(usize),
    /// A row of another length than seven.
    #[error("row {row} of the letter layout has {found} cells, not {SIZE}")]
    Columns {
        /// The row.
        row: usize,
        /// Its number of characters.
        found: usize,
    },
    /// A character other than `.` and `a`–`l`.
    #[error(
        "row {row}, column {column} of the letter layout: {ch:?} is neither `.` nor a letter a-l"
    )]
    Char {
        /// The row.
        row: usize,
        /// The column.
        column: usize,
        /// The character.
        ch: char,
    },
    /// A letter on the start cell.
    #[error("the start cell (row 1, column 1) of the letter layout holds {0:?}: it must be empty")]
    StartTaken(char),
    /// A letter on another number of cells than two.
    #[error("letter {letter:?} is on {found} cells of the layout, not {COPIES}")]
    Count {
        /// The letter.
        letter: char,
        /// On how many cells it is.
        found: usize,
    },
    /// A letter that cannot be reached from the start without stepping on another
    /// letter.
    #[error("letter {0:?} cannot be reached from the start without stepping on another letter")]
    Unreachable(char),
}

/// Where the letters lie: each cell holds one letter of [`LETTERS`] or none.
///
/// ## Text format
/// [`Layout::parse`] reads it and [`Display`](fmt::Display) writes it: seven lines of seven characters, row 0 first, column 0 on
/// the left: a letter `a`–`l` for a letter cell, `.` for an empty one. Blank lines
/// and spaces around a line are skipped. The start cell (0, 0), the first character,
/// must be `.`. The layout of seed 0 ([`Layout::random`]):
///
/// ```text
/// .f.cjg.
/// ..jd.i.
/// hle..l.
/// ...b..c
/// ..d.afk
/// ab.....
/// igekh..
/// ```
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Layout {
    cells: [Option<u8>; CELLS],
}

impl Layout {
    /// The layout of `seed`: the same seed gives the same layout.
    ///
    /// A ChaCha8 stream is seeded with `seed` (`seed_from_u64`). Each attempt
    /// takes the 48 cells other than the start in row-major order and draws 24 of
    /// them by a partial Fisher–Yates shuffle (draw `k` swaps position `k` with a
    /// uniform position in `k..48`); the cells drawn first and second take `a`, the
    /// third and fourth `b`, and so on to `l`. An attempt whose layout breaks
    /// [`Layout::validate`] (a letter unreachable without stepping on another) is
    /// thrown away and the next attempt goes on drawing from the same stream.
    pub fn random(seed: u64) -> Layout {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        loop {
            let layout = Layout::attempt(&mut rng);
            if layout.unreachable().is_none() {
                return layout;
            }
        }
    }

    /// One attempt of [`Layout::random`], valid or not.
    fn attempt(rng: &mut ChaCha8Rng) -> Layout {
        let start = START.0 * SIZE + START.1;
        let mut free: Vec<usize> = (0..CELLS).filter(|&i| i != start).collect();
        let mut cells = [None; CELLS];
        for k in 0..LETTERS.len() * COPIES {
            let j = rng.random_range(k..free.len());
            free.swap(k, j);
            cells[free[k]] = Some((k / COPIES) as u8);
        }
        Layout { cells }
    }

    /// Parses the text format (see the module doc). Any number of cells may hold
    /// a letter, so that small layouts can be written for tests;
    /// [`Layout::validate`] checks the benchmark's rules.
    ///
    /// # Errors
    /// Not seven rows of seven characters, a character other than `.` and `a`–`l`,
    /// or a letter on the start cell.
    pub fn parse(text: &str) -> Result<Layout, LayoutError> {
        let rows: Vec<&str> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        if rows.len() != SIZE {
            return Err(LayoutError::Rows(rows.len()));
        }
        let mut cells = [None; CELLS];
        for (r, row) in rows.iter().enumerate() {
            let found = row.chars().count();
            if found != SIZE {
                return Err(LayoutError::Columns { row: r + 1, found });
            }
            for (c, ch) in row.chars().enumerate() {
                cells[r * SIZE + c] = match ch {
                    '.' => None,
                    ch => match letter_prop(ch) {
                        Some(p) => Some(p.0),
                        None => {
                            return Err(LayoutError::Char {
                                row: r + 1,
                                column: c + 1,
                                ch,
                            })
                        }
                    },
                };
            }
        }
        if let Some(i) = cells[START.0 * SIZE + START.1] {
            return Err(LayoutError::StartTaken(LETTERS[i as usize]));
        }
        Ok(Layout { cells })
    }

    /// Checks the benchmark's rules: every letter on exactly two cells, and every
    /// letter reachable from the start without stepping on another letter (some
    /// cell of it is next to a cell that the start reaches through empty cells).
    /// Every layout of [`Layout::random`] passes.
    ///
    /// # Errors
    /// The first letter (in [`LETTERS`] order) on another number of cells than
    /// two, else the first one that cannot be reached.
    pub fn validate(&self) -> Result<(), LayoutError> {
        for (i, &letter) in LETTERS.iter().enumerate() {
            let found = self.cells.iter().filter(|&&c| c == Some(i as u8)).count();
            if found != COPIES {
                return Err(LayoutError::Count { letter, found });
            }
        }
        match self.unreachable() {
            Some(letter) => Err(LayoutError::Unreachable(letter)),
            None => Ok(()),
        }
    }

    /// The first letter present in the layout that the start cannot reach without
    /// stepping on another letter.
    fn unreachable(&self) -> Option<char> {
        let mut seen = [false; CELLS];
        let mut reached = [false; LETTERS.len()];
        let mut stack = vec![START];
        seen[START.0 * SIZE + START.1] = true;
        while let Some(pos) = stack.pop() {
            for a in 0..ACTION_NAMES.len() {
                let next = moved(pos, a);
                let i = next.0 * SIZE + next.1;
                match self.cells[i] {
                    Some(l) => reached[l as usize] = true,
                    None if !seen[i] => {
                        seen[i] = true;
                        stack.push(next);
                    }
                    None => {}
                }
            }
        }
        (0..LETTERS.len())
            .find(|&l| !reached[l] && self.cells.contains(&Some(l as u8)))
            .map(|l| LETTERS[l])
    }

    /// The letter at `(row, col)`, if any (none outside the grid).
    pub fn letter(&self, row: usize, col: usize) -> Option<char> {
        self.index(row, col).map(|l| LETTERS[l as usize])
    }

    /// The label at `(row, col)`: the proposition of its letter, or empty.
    pub fn label(&self, row: usize, col: usize) -> Label {
        self.index(row, col)
            .map_or(Label::EMPTY, |l| Label::single(Prop(l)))
    }

    /// The label of cell index `row * 7 + col` (empty out of range).
    #[inline]
    pub(crate) fn label_of(&self, cell: usize) -> Label {
        match self.cells.get(cell) {
            Some(Some(l)) => Label::single(Prop(*l)),
            _ => Label::EMPTY,
        }
    }

    fn index(&self, row: usize, col: usize) -> Option<u8> {
        if row < SIZE && col < SIZE {
            self.cells[row * SIZE + col]
        } else {
            None
        }
    }

    /// The cells `(row, col)` that hold `letter`, in row-major order.
    pub fn cells_of(&self, letter: char) -> Vec<(usize, usize)> {
        let Some(p) = letter_prop(letter) else {
            return Vec::new();
        };
        (0..CELLS)
            .filter(|&i| self.cells[i] == Some(p.0))
            .map(|i| (i / SIZE, i % SIZE))
            .collect()
    }
}

/// The layout in the text format (parsing it gives the same layout back).
impl fmt::Display for Layout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for row in self.cells.chunks(SIZE) {
            let line: String = row
                .iter()
                .map(|c| c.map_or('.', |l| LETTERS[l as usize]))
                .collect();
            writeln!(f, "{line}")?;
        }
        Ok(())
    }
}

/// The layout in the text format, on one line (rows separated by `/`).
impl fmt::Debug for Layout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = self.to_string();
        write!(f, "Layout({})", text.trim_end().replace('\n', "/"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_moves_wrap_in_all_four_directions() {
        assert_eq!(moved((0, 0), UP), (6, 0));
        assert_eq!(moved((0, 0), LEFT), (0, 6));
        assert_eq!(moved((6, 6), DOWN), (0, 6));
        assert_eq!(moved((6, 6), RIGHT), (6, 0));
        assert_eq!(moved((3, 4), UP), (2, 4));
        assert_eq!(moved((3, 4), DOWN), (4, 4));
        assert_eq!(moved((3, 4), LEFT), (3, 3));
        assert_eq!(moved((3, 4), RIGHT), (3, 5));
        assert_eq!(moved((3, 4), 4), (3, 4));
        // Seven steps one way come back.
        for a in 0..4 {
            let mut p = (2, 5);
            for _ in 0..SIZE {
                p = moved(p, a);
            }
            assert_eq!(p, (2, 5));
        }
        assert_eq!(
            path_of(&[UP, LEFT, DOWN]),
            vec![(0, 0), (6, 0), (6, 6), (0, 6)]
        );
    }

    /// The cells from which `letter` is reachable through empty cells, by a fixed
    /// point of relaxation (not the stack search of the layout).
    fn reachable_by_relaxation(l: &Layout, letter: char) -> bool {
        let mut reach = [false; CELLS];
        reach[0] = true;
        loop {
            let mut changed = false;
            for i in 0..CELLS {
                if reach[i] || l.cells[i].is_some() {
                    continue;
                }
                let (r, c) = (i / SIZE, i % SIZE);
                if (0..4).any(|a| {
                    let (nr, nc) = moved((r, c), a);
                    reach[nr * SIZE + nc]
                }) {
                    reach[i] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        l.cells_of(letter).iter().any(|&p| {
            (0..4).any(|a| {
                let (nr, nc) = moved(p, a);
                reach[nr * SIZE + nc]
            })
        })
    }

    #[test]
    fn every_random_layout_over_ten_thousand_seeds_is_valid() {
        for seed in 0..10_000 {
            let l = Layout::random(seed);
            assert_eq!(l.validate(), Ok(()), "seed {seed}: {l:?}");
            assert_eq!(l.letter(0, 0), None, "seed {seed}");
            let mut cells: Vec<(usize, usize)> = Vec::new();
            for letter in LETTERS {
                let of = l.cells_of(letter);
                assert_eq!(of.len(), COPIES, "seed {seed}, {letter}");
                cells.extend(of);
                assert!(
                    reachable_by_relaxation(&l, letter),
                    "seed {seed}, {letter}: {l:?}"
                );
            }
            cells.sort_unstable();
            cells.dedup();
            assert_eq!(cells.len(), 24, "seed {seed}");
            assert!(!cells.contains(&START));
        }
    }

    #[test]
    fn a_random_layout_is_the_first_valid_attempt_of_its_stream() {
        let layout_0 = "
            .f.cjg.
            ..jd.i.
            hle..l.
            ...b..c
            ..d.afk
            ab.....
            igekh..";
        assert_eq!(Layout::random(0), Layout::parse(layout_0).unwrap());
        let mut rejected = 0;
        for seed in 0..1000 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut attempts = 0;
            let first_valid = loop {
                let l = Layout::attempt(&mut rng);
                attempts += 1;
                if l.validate().is_ok() {
                    break l;
                }
                assert!(matches!(l.validate(), Err(LayoutError::Unreachable(_))));
            };
            assert_eq!(Layout::random(seed), first_valid, "seed {seed}");
            rejected += usize::from(attempts > 1);
        }
        // About 45% of the seeds need more than one attempt.
        assert!((300..600).contains(&rejected), "{rejected}");
    }

    #[test]
    fn a_seed_gives_one_layout_and_seeds_mostly_differ() {
        assert_eq!(Layout::random(42), Layout::random(42));
        let mut all: Vec<Layout> = (0..1000).map(Layout::random).collect();
        all.sort_unstable_by_key(|l| l.to_string());
        all.dedup();
        assert!(all.len() >= 999, "{} distinct layouts", all.len());
    }

    #[test]
    fn validate_counts_letters_and_finds_the_enclosed_ones() {
        let grid = |rows: [&str; 7]| Layout::parse(&rows.join("\n")).unwrap();
        let few = grid([
            ".a...bb", "c......", ".......", ".......", ".......", ".......", "a......",
        ]);
        assert_eq!(
            few.validate(),
            Err(LayoutError::Count {
                letter: 'c',
                found: 1
            })
        );
        // The start's four neighbours are letters: up (row 7) d, right a, down c,
        // left (column 7) b. Those four are reached, `e` is not.
        let walled = grid([
            ".a....b", "c......", ".......", "...e...", ".......", ".......", "d......",
        ]);
        assert_eq!(walled.unreachable(), Some('e'));
        // One copy of `e` is enclosed by `f`s, the other is in the open.
        let half = grid([
            "......e", "...f...", "..fef..", "...f...", ".......", ".......", ".......",
        ]);
        assert_eq!(half.unreachable(), None);
        let enclosed = grid([
            ".......", "...f...", "..fef..", "...f...", ".......", ".......", ".......",
        ]);
        assert_eq!(enclosed.unreachable(), Some('e'));
        let e = LayoutError::Unreachable('e');
        assert_eq!(
            e.to_string(),
            "letter 'e' cannot be reached from the start without stepping on another letter"
        );
    }

    #[test]
    fn parse_and_display_round_trip_and_errors_say_where() {
        for seed in [0, 1, 99] {
            let l = Layout::random(seed);
            assert_eq!(Layout::parse(&l.to_string()).unwrap(), l);
        }
        let e = Layout::parse(".......\n").unwrap_err();
        assert_eq!(e, LayoutError::Rows(1));
        let bad_row = ".......\n.......\n......\n.......\n.......\n.......\n.......\n";
        assert_eq!(
            Layout::parse(bad_row).unwrap_err(),
            LayoutError::Columns { row: 3, found: 6 }
        );
        let bad_char = ".......\n.......\n...m...\n.......\n.......\n.......\n.......\n";
        let e = Layout::parse(bad_char).unwrap_err();
        assert_eq!(
            e,
            LayoutError::Char {
                row: 3,
                column: 4,
                ch: 'm'
            }
        );
        assert!(e.to_string().contains("row 3, column 4"), "{e}");
        let start = "a......\n.......\n.......\n.......\n.......\n.......\n.......\n";
        assert_eq!(
            Layout::parse(start).unwrap_err(),
            LayoutError::StartTaken('a')
        );
    }
}
