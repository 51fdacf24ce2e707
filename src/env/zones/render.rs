//! A text picture of a layout.

use super::{label_at, Layout, COLOURS, HALF};

/// Columns of the picture (rows are half as many: a character is about twice as
/// tall as it is wide).
const COLS: usize = 41;
const ROWS: usize = 21;

/// The layout as text, `y` up: each character is the colour letter (`r`, `g`, `b`,
/// `y`; `+` where zones of several colours overlap) of the point at its centre,
/// `.` outside every zone, `A` the robot at `robot`, inside a frame of walls.
pub fn draw(layout: &Layout, robot: (f64, f64)) -> String {
    let cell = |i: usize, n: usize| -HALF + (i as f64 + 0.5) * 2.0 * HALF / n as f64;
    let index =
        |v: f64, n: usize| (((v + HALF) / (2.0 * HALF) * n as f64).floor() as usize).min(n - 1);
    let (ac, ar) = (index(robot.0, COLS), ROWS - 1 - index(robot.1, ROWS));
    let mut out = String::with_capacity((COLS + 3) * (ROWS + 2));
    let wall = format!("+{}+\n", "-".repeat(COLS));
    out.push_str(&wall);
    for r in 0..ROWS {
        out.push('|');
        let y = cell(ROWS - 1 - r, ROWS);
        for c in 0..COLS {
            let l = label_at(layout, cell(c, COLS), y);
            let ch = if (r, c) == (ar, ac) {
                'A'
            } else {
                match l.props().count() {
                    0 => '.',
                    1 => COLOURS[l.props().next().map_or(0, |p| p.0 as usize)]
                        .chars()
                        .next()
                        .unwrap_or('?'),
                    _ => '+',
                }
            };
            out.push(ch);
        }
        out.push_str("|\n");
    }
    out.push_str(&wall);
    out
}
