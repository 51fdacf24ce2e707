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
    draw_path(layout, &[robot])
}

/// Like [`draw`], with the robot at the last point of `path` and `*` on the
/// empty ground (`.`) of the points before it (the zones keep their letters).
pub fn draw_path(layout: &Layout, path: &[(f64, f64)]) -> String {
    let cell = |i: usize, n: usize| -HALF + (i as f64 + 0.5) * 2.0 * HALF / n as f64;
    let index =
        |v: f64, n: usize| (((v + HALF) / (2.0 * HALF) * n as f64).floor() as usize).min(n - 1);
    let at = |p: &(f64, f64)| (ROWS - 1 - index(p.1, ROWS), index(p.0, COLS));
    let robot = path.last().map(at);
    let visited: Vec<(usize, usize)> = path.iter().map(at).collect();
    let mut out = String::with_capacity((COLS + 3) * (ROWS + 2));
    let wall = format!("+{}+\n", "-".repeat(COLS));
    out.push_str(&wall);
    for r in 0..ROWS {
        out.push('|');
        let y = cell(ROWS - 1 - r, ROWS);
        for c in 0..COLS {
            let l = label_at(layout, cell(c, COLS), y);
            let ch = if robot == Some((r, c)) {
                'A'
            } else {
                match l.props().count() {
                    0 if visited.contains(&(r, c)) => '*',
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
