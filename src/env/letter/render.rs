//! Drawing a layout: as text, and as SVG.

use super::layout::{Layout, LETTERS, SIZE};
use crate::env::svg::Grid;

/// The SVG fill of each letter's cells, in [`LETTERS`] order.
pub const COLOURS: [&str; 12] = [
    "#e57373", "#64b5f6", "#81c784", "#ffd54f", "#ba68c8", "#4db6ac", "#ff8a65", "#a1887f",
    "#90a4ae", "#f06292", "#aed581", "#7986cb",
];

/// The layout in its text format with the agent `A` at `agent` `(row, col)` (a
/// letter under the agent is hidden by the `A`).
pub fn draw(layout: &Layout, agent: (usize, usize)) -> String {
    draw_path(layout, &[agent])
}

/// Like [`draw`], with the agent at the last cell of `path` and `*` on the empty
/// cells (`.`) of the cells before it (the letter cells keep their letters). An
/// empty path draws the layout alone.
pub fn draw_path(layout: &Layout, path: &[(usize, usize)]) -> String {
    let agent = path.last().copied();
    let mut out = String::with_capacity((SIZE + 1) * SIZE);
    for r in 0..SIZE {
        for c in 0..SIZE {
            out.push(match layout.letter(r, c) {
                _ if agent == Some((r, c)) => 'A',
                Some(l) => l,
                None if path.contains(&(r, c)) => '*',
                None => '.',
            });
        }
        out.push('\n');
    }
    out
}

/// The layout as an SVG drawing: letter cells coloured (see [`COLOURS`]) with
/// their letter, a grey dot on each cell of `path` before its last, and the agent,
/// a red disc marked `A`, on its last cell (no agent for an empty path). The
/// grid's lines are dashed: its edges wrap.
pub fn svg(layout: &Layout, path: &[(usize, usize)]) -> String {
    let mut g = Grid::new(SIZE, SIZE, 32, 16);
    let s = g.cell();
    for r in 0..SIZE {
        for c in 0..SIZE {
            if let Some(l) = layout.letter(r, c) {
                let colour = LETTERS
                    .iter()
                    .position(|&k| k == l)
                    .map_or("#ccc", |i| COLOURS[i]);
                g.fill(r, c, colour, true);
                g.letter(r, c, l, "#000");
            }
        }
    }
    let side = SIZE * s;
    for i in 1..SIZE {
        let p = i * s;
        g.raw(&format!(
            "<path d=\"M{p} 0V{side}M0 {p}H{side}\" stroke=\"#cfd8dc\" stroke-dasharray=\"2 3\"/>"
        ));
    }
    if let Some((&(ar, ac), before)) = path.split_last() {
        for &(r, c) in before {
            g.disc(r, c, s / 8, "#546e7a");
        }
        g.disc(ar, ac, s / 3, "#d32f2f");
        g.letter(ar, ac, 'A', "#fff");
    }
    g.finish()
}

#[cfg(test)]
mod tests {
    use super::super::layout::{path_of, RIGHT, START, UP};
    use super::*;

    #[test]
    fn the_drawing_is_the_layout_with_the_agent_and_its_path() {
        let l = Layout::random(3);
        assert_eq!(draw_path(&l, &[]), l.to_string());
        let start = draw(&l, START);
        assert!(start.starts_with('A'));
        assert_eq!(start[1..], l.to_string()[1..]);
        let walked = draw_path(&l, &path_of(&[UP, RIGHT]));
        let rows: Vec<&str> = walked.lines().collect();
        assert_eq!(rows.len(), SIZE);
        assert_eq!(rows[0].chars().next(), Some('*'));
        assert_eq!(rows[6].chars().nth(1), Some('A'));
        let up = l.letter(6, 0).unwrap_or('*');
        assert_eq!(rows[6].chars().next(), Some(up));
    }

    #[test]
    fn the_svg_has_every_letter_cell_and_the_agent() {
        let l = Layout::random(5);
        let s = svg(&l, &path_of(&[RIGHT, RIGHT]));
        assert!(s.starts_with("<svg") && s.ends_with("</svg>\n"));
        assert_eq!(s.matches("stroke=\"#fff\"").count(), 24);
        assert_eq!(s.matches("fill=\"#d32f2f\"").count(), 1);
        assert_eq!(s.matches("fill=\"#546e7a\"").count(), 2);
        assert_eq!(svg(&l, &[]).matches("<circle").count(), 0);
    }
}
