//! The legend: one swatch and label per layer, in a box as wide as its longest label.
//!
//! Where it sits: under [`super`], drawn last, right of the world; [`Picture`] adds an entry
//! per path and per kind of layer.

use std::fmt::Write as _;

use super::draw::escape;
use super::frame::Frame;
use super::{Picture, Swatch};

/// Narrowest legend column (box and margins), pixels; wider for long labels.
pub(super) const LEGEND_PX: f32 = 210.0;
/// Font size of the picture's text (legend labels included), pixels.
pub(super) const FONT_PX: f32 = 13.0;
/// Legend box: left padding, swatch and gap before a label's text, pixels.
pub(super) const LEGEND_TEXT_X_PX: f32 = 44.0;
/// Legend box: padding after the longest label, pixels.
pub(super) const LEGEND_PAD_PX: f32 = 12.0;
/// Canvas beside the legend box: the gap before it and the margin after it, pixels.
pub(super) const LEGEND_GAPS_PX: f32 = 30.0;

impl Picture<'_> {
    /// Width of the legend's box: room for the swatch and the longest label.
    pub(super) fn legend_box_px(&self) -> f32 {
        let longest =
            self.legend.iter().map(|(l, _)| text_width_px(l, FONT_PX)).fold(0.0, f32::max);
        (LEGEND_TEXT_X_PX + longest + LEGEND_PAD_PX).max(LEGEND_PX - LEGEND_GAPS_PX)
    }

    /// Width of the canvas column the legend takes (0 without one).
    pub(super) fn legend_column_px(&self) -> f32 {
        if self.legend.is_empty() { 0.0 } else { self.legend_box_px() + LEGEND_GAPS_PX }
    }

    pub(super) fn render_legend(&self, s: &mut String, f: &Frame) {
        if self.legend.is_empty() {
            return;
        }
        let x = f.left + f.world_w + 24.0;
        let mut y = f.top + 8.0;
        let height = 22.0 * self.legend.len() as f32 + 12.0;
        let _ = writeln!(
            s,
            "<g><rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{height:.1}\" fill=\"#ffffff\" \
             stroke=\"#999999\"/>",
            x - 8.0,
            y - 8.0,
            self.legend_box_px()
        );
        s.push_str(
            "<defs><linearGradient id=\"ramp\">\
             <stop offset=\"0\" stop-color=\"#440154\"/><stop offset=\"0.25\" stop-color=\"#3b528b\"/>\
             <stop offset=\"0.5\" stop-color=\"#21918c\"/><stop offset=\"0.75\" stop-color=\"#5ec962\"/>\
             <stop offset=\"1\" stop-color=\"#fde725\"/></linearGradient></defs>\n",
        );
        for (label, swatch) in &self.legend {
            let cy = y + 7.0;
            match swatch {
                Swatch::Line { colour, dashed } => {
                    let dash = if *dashed { r#" stroke-dasharray="5 3""# } else { "" };
                    // A white line needs a dark edge to be seen on white.
                    if *colour == "#ffffff" {
                        let _ = writeln!(
                            s,
                            r##"<line x1="{x:.1}" y1="{cy:.1}" x2="{:.1}" y2="{cy:.1}" stroke="#000000" stroke-width="4"/>"##,
                            x + 28.0
                        );
                    }
                    let _ = writeln!(
                        s,
                        r#"<line x1="{x:.1}" y1="{cy:.1}" x2="{:.1}" y2="{cy:.1}" stroke="{colour}" stroke-width="2.5"{dash}/>"#,
                        x + 28.0
                    );
                }
                Swatch::Fill { colour, opacity } => {
                    let _ = writeln!(
                        s,
                        r#"<rect x="{x:.1}" y="{:.1}" width="28" height="12" fill="{colour}" fill-opacity="{opacity}"/>"#,
                        cy - 6.0
                    );
                }
                Swatch::Ramp => {
                    let _ = writeln!(
                        s,
                        r#"<rect x="{x:.1}" y="{:.1}" width="28" height="12" fill="url(#ramp)"/>"#,
                        cy - 6.0
                    );
                }
            }
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}">{}</text>"#,
                x + 36.0,
                cy + 4.5,
                escape(label)
            );
            y += 22.0;
        }
        s.push_str("</g>\n");
    }
}

/// Approximate width of `text` in a sans-serif font of `font_px`, from rough per-character
/// advances (DejaVu Sans-like, on the generous side so that labels fit).
fn text_width_px(text: &str, font_px: f32) -> f32 {
    let em: f32 = text
        .chars()
        .map(|c| match c {
            'i' | 'j' | 'l' | '.' | ',' | ':' | ';' | '\'' | '|' | '!' => 0.32,
            ' ' | 'f' | 't' | 'r' | '(' | ')' | '[' | ']' | '-' | 'I' => 0.42,
            'm' | 'w' | 'M' | 'W' | '@' | '%' => 0.95,
            'A'..='Z' | '→' | '+' | '=' | '<' | '>' | '~' => 0.75,
            _ => 0.64,
        })
        .sum();
    em * font_px
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;
    use firmware::geometry::Vec2;

    #[test]
    fn the_legend_box_grows_to_its_longest_label() {
        let world = World::new(Vec2::new(12.0, 12.0)).unwrap();
        let short = Picture::new(&world).path("a", &[]);
        assert_eq!(short.legend_box_px(), LEGEND_PX - LEGEND_GAPS_PX, "never narrower");
        let label = "attempt 1: reached, 15.6 m";
        let long = Picture::new(&world).path("a", &[]).path(label, &[]);
        let text_right = LEGEND_TEXT_X_PX + text_width_px(label, FONT_PX);
        assert!(long.legend_box_px() >= text_right + LEGEND_PAD_PX - 1e-3);
        // DejaVu Sans at 13 px sets this label 188 px wide.
        assert!(text_width_px(label, FONT_PX) >= 188.0, "{}", text_width_px(label, FONT_PX));
        // The canvas holds the box with its margins.
        let (a, b) = (short.render(), long.render());
        let width = |svg: &str| -> f32 {
            let w = svg.split("width=\"").nth(1).unwrap().split('"').next().unwrap();
            w.parse().unwrap()
        };
        let grown = long.legend_box_px() - short.legend_box_px();
        assert!((width(&b) - width(&a) - grown).abs() <= 1.0, "{} {}", width(&a), width(&b));
    }
}
