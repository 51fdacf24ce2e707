//! Random craft maps like the paper's: 21×21, walls around, the agent in the centre,
//! a 5×9 shelter block to its right, and the objects scattered at random.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::craft::{Cell, CraftMap};

/// The side of a generated map, walls included.
pub const SIZE: usize = 21;
/// The agent's start `(row, col)`.
pub const AGENT: (usize, usize) = (10, 10);
/// The shelter block: rows 8–12, columns 11–19.
pub const SHELTER_ROWS: std::ops::RangeInclusive<usize> = 8..=12;
/// The shelter block's columns.
pub const SHELTER_COLS: std::ops::RangeInclusive<usize> = 11..=19;
/// How many of each object are placed: 5 trees, grass and iron; 2 of the others.
pub const OBJECT_COUNTS: [(char, usize); 8] = [
    ('a', 5),
    ('d', 5),
    ('f', 5),
    ('g', 2),
    ('h', 2),
    ('b', 2),
    ('c', 2),
    ('e', 2),
];

/// A random map; the same seed gives the same map (ChaCha8, Fisher–Yates over the
/// free cells in row-major order).
pub fn generate(seed: u64) -> CraftMap {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cells = vec![Cell::Empty; SIZE * SIZE];
    for r in 0..SIZE {
        for c in 0..SIZE {
            if r == 0 || c == 0 || r == SIZE - 1 || c == SIZE - 1 {
                cells[r * SIZE + c] = Cell::Wall;
            } else if SHELTER_ROWS.contains(&r) && SHELTER_COLS.contains(&c) {
                cells[r * SIZE + c] = Cell::Object('s');
            }
        }
    }
    let agent = AGENT.0 * SIZE + AGENT.1;
    let mut free: Vec<usize> = (0..SIZE * SIZE)
        .filter(|&i| cells[i] == Cell::Empty && i != agent)
        .collect();
    let mut k = 0;
    for (letter, n) in OBJECT_COUNTS {
        for _ in 0..n {
            let j = rng.random_range(k..free.len());
            free.swap(k, j);
            cells[free[k]] = Cell::Object(letter);
            k += 1;
        }
    }
    CraftMap::from_parts(SIZE, SIZE, cells, AGENT)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_maps_have_the_paper_layout() {
        let m = generate(7);
        assert_eq!(m, generate(7));
        assert_ne!(m, generate(8));
        // It is a valid map file.
        assert_eq!(CraftMap::parse(&m.to_string(), "gen").unwrap(), m);
        assert_eq!(m.agent(), AGENT);
        let count = |l| m.objects().filter(|o| o.2 == l).count();
        assert_eq!(count('s'), 45);
        for (l, n) in OBJECT_COUNTS {
            assert_eq!(count(l), n, "{l}");
        }
        for r in SHELTER_ROWS {
            for c in SHELTER_COLS {
                assert_eq!(m.cell(r, c), Cell::Object('s'));
            }
        }
    }
}
