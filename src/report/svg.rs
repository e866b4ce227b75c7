//! A minimal SVG writer (rects, lines, paths, text with CSS classes) for the circuit drawer.

use std::fmt::Write as _;

/// Escapes the five XML special characters.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

/// An SVG document being written; coordinates in pixels.
pub struct Svg {
    body: String,
    width: f64,
    height: f64,
    style: String,
}

impl Svg {
    pub fn new(width: f64, height: f64, style: &str) -> Self {
        Svg {
            body: String::new(),
            width,
            height,
            style: style.to_string(),
        }
    }

    pub fn open_group(&mut self, class: &str) {
        let _ = writeln!(self.body, "<g class=\"{}\">", escape(class));
    }

    pub fn close_group(&mut self) {
        self.body.push_str("</g>\n");
    }

    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, class: &str) {
        let _ = writeln!(
            self.body,
            "<rect class=\"{}\" x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\"/>",
            escape(class)
        );
    }

    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, class: &str) {
        let _ = writeln!(
            self.body,
            "<line class=\"{}\" x1=\"{x1:.1}\" y1=\"{y1:.1}\" x2=\"{x2:.1}\" y2=\"{y2:.1}\"/>",
            escape(class)
        );
    }

    pub fn path(&mut self, d: &str, class: &str) {
        let _ = writeln!(
            self.body,
            "<path class=\"{}\" d=\"{}\"/>",
            escape(class),
            escape(d)
        );
    }

    pub fn circle(&mut self, cx: f64, cy: f64, r: f64, class: &str) {
        let _ = writeln!(
            self.body,
            "<circle class=\"{}\" cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{r:.1}\"/>",
            escape(class)
        );
    }

    /// Text; `anchor` is `start`, `middle` or `end`; `y` is the baseline.
    pub fn text(&mut self, x: f64, y: f64, text: &str, class: &str, anchor: &str) {
        let _ = writeln!(
            self.body,
            "<text class=\"{}\" x=\"{x:.1}\" y=\"{y:.1}\" text-anchor=\"{anchor}\">{}</text>",
            escape(class),
            escape(text)
        );
    }

    pub fn finish(self) -> String {
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" \
             width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\">\n<style>{}</style>\n\
             <rect x=\"0\" y=\"0\" width=\"{w:.0}\" height=\"{h:.0}\" fill=\"white\"/>\n{}</svg>\n",
            self.style,
            self.body,
            w = self.width,
            h = self.height
        )
    }
}
