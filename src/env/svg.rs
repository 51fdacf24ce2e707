//! SVG drawings of a grid world: a square cell a grid position, filled cells,
//! centred letters and discs, as the craft map and the letter world draw them.

use std::fmt::Write as _;

/// An SVG drawing of a grid of `cell`-pixel squares, written as it is drawn.
pub struct Grid {
    cell: usize,
    out: String,
}

impl Grid {
    /// A drawing of `cols × rows` cells on a light background, its text in a
    /// monospace font of `font` pixels.
    pub fn new(cols: usize, rows: usize, cell: usize, font: usize) -> Grid {
        let (w, h) = (cols * cell, rows * cell);
        let out = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
             viewBox=\"0 0 {w} {h}\" font-family=\"monospace\" font-size=\"{font}\">\n\
             <rect width=\"{w}\" height=\"{h}\" fill=\"#fafafa\"/>\n"
        );
        Grid { cell, out }
    }

    /// The side of a cell, in pixels.
    pub fn cell(&self) -> usize {
        self.cell
    }

    /// Cell (`r`, `c`) filled with `fill`, outlined in white if `outlined`.
    pub fn fill(&mut self, r: usize, c: usize, fill: &str, outlined: bool) {
        let (s, x, y) = (self.cell, c * self.cell, r * self.cell);
        let stroke = if outlined { " stroke=\"#fff\"" } else { "" };
        let _ = writeln!(
            self.out,
            "<rect x=\"{x}\" y=\"{y}\" width=\"{s}\" height=\"{s}\" fill=\"{fill}\"{stroke}/>"
        );
    }

    /// `t` in `colour`, centred on cell (`r`, `c`).
    pub fn letter(&mut self, r: usize, c: usize, t: char, colour: &str) {
        let s = self.cell;
        let _ = writeln!(
            self.out,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" fill=\"{colour}\">{t}</text>",
            c * s + s / 2,
            r * s + s / 2 + 5
        );
    }

    /// A disc of `radius` pixels in `fill`, centred on cell (`r`, `c`).
    pub fn disc(&mut self, r: usize, c: usize, radius: usize, fill: &str) {
        let s = self.cell;
        let _ = writeln!(
            self.out,
            "<circle cx=\"{}\" cy=\"{}\" r=\"{radius}\" fill=\"{fill}\"/>",
            c * s + s / 2,
            r * s + s / 2
        );
    }

    /// A line of SVG of the caller's, added as it is.
    pub fn raw(&mut self, line: &str) {
        self.out.push_str(line);
        self.out.push('\n');
    }

    /// The finished drawing.
    pub fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}
