//! Grids of cells as embedded PNG images: occupancy maps, sensed regions, heat maps.
//!
//! Where it sits: under [`super`]; a grid of any size becomes one `<image>` (so a
//! 1.6-million-cell map stays a few hundred kilobytes), its cells repeated over about a screen
//! pixel's worth of image pixels so that renderers that smooth images keep them sharp.

use std::fmt::Write as _;

use firmware::geometry::Vec2;

use super::frame::Frame;

/// A grid of cells placed in the world: lower-left corner of cell (0, 0), square cells,
/// row-major with row 0 at the bottom.
#[derive(Clone, Debug)]
pub(super) struct Raster {
    pub(super) origin: Vec2,
    pub(super) cell_m: f32,
    pub(super) width: usize,
    pub(super) height: usize,
    /// RGBA, row 0 at the top (image order).
    pub(super) rgba: Vec<u8>,
    pub(super) opacity: f32,
}

pub(super) fn render_raster(s: &mut String, f: &Frame, r: &Raster) {
    // Renderers that smooth images (librsvg ignores `pixelated`) blur big cells: repeat each
    // cell over about a screen pixel's worth of image pixels, within a budget.
    let cell_px = r.cell_m * f.scale;
    let cells = (r.width * r.height).max(1) as f32;
    let budget = libm::sqrtf(4.0e6 / cells);
    let factor = libm::floorf(cell_px.min(budget).min(16.0));
    let factor = if factor.is_finite() && factor >= 2.0 { factor as usize } else { 1 };
    let Some(png) = encode_png(r, factor) else { return };
    let top_left = r.origin + Vec2::new(0.0, r.height as f32 * r.cell_m);
    let (x, y) = f.px(top_left);
    let (w, h) = (r.width as f32 * r.cell_m * f.scale, r.height as f32 * r.cell_m * f.scale);
    if ![x, y, w, h].iter().all(|v| v.is_finite()) {
        return;
    }
    let _ = writeln!(
        s,
        "<image x=\"{x:.2}\" y=\"{y:.2}\" width=\"{w:.2}\" height=\"{h:.2}\" opacity=\"{}\" \
         preserveAspectRatio=\"none\" image-rendering=\"optimizeSpeed\" \
         style=\"image-rendering:pixelated\" \
         href=\"data:image/png;base64,{}\"/>",
        r.opacity,
        base64(&png)
    );
}

/// RGBA pixels of a `width × height` grid in image order (row 0 at the top) from a colour per
/// cell (`row` 0 at the bottom); `None` for an empty or absurdly large grid.
pub(super) fn raster_rgba(
    width: usize,
    height: usize,
    colour: impl Fn(usize, usize) -> [u8; 4],
) -> Option<Vec<u8>> {
    let cells = width.checked_mul(height)?;
    if cells == 0 || cells > crate::map::MAX_MAP_CELLS || u32::try_from(width.max(height)).is_err()
    {
        return None;
    }
    let mut rgba = Vec::with_capacity(cells * 4);
    for image_row in 0..height {
        let row = height - 1 - image_row;
        for col in 0..width {
            rgba.extend_from_slice(&colour(col, row));
        }
    }
    Some(rgba)
}

/// The raster as PNG bytes, each cell repeated `factor` × `factor` times.
fn encode_png(r: &Raster, factor: usize) -> Option<Vec<u8>> {
    let (w, h) = (r.width.checked_mul(factor)?, r.height.checked_mul(factor)?);
    let (w32, h32) = (u32::try_from(w).ok()?, u32::try_from(h).ok()?);
    let pixels = if factor == 1 {
        r.rgba.clone()
    } else {
        let mut out = Vec::with_capacity(w.checked_mul(h)?.checked_mul(4)?);
        for row in r.rgba.chunks_exact(r.width * 4) {
            let mut line = Vec::with_capacity(w * 4);
            for px in row.chunks_exact(4) {
                for _ in 0..factor {
                    line.extend_from_slice(px);
                }
            }
            for _ in 0..factor {
                out.extend_from_slice(&line);
            }
        }
        out
    };
    let image = image::RgbaImage::from_raw(w32, h32, pixels)?;
    let mut out = std::io::Cursor::new(Vec::new());
    image.write_to(&mut out, image::ImageFormat::Png).ok()?;
    Some(out.into_inner())
}

/// Standard base64 with padding.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let sym = |i: u32| char::from(ALPHABET.get((i & 63) as usize).copied().unwrap_or(b'A'));
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = |i: usize| u32::from(chunk.get(i).copied().unwrap_or(0));
        let n = (b(0) << 16) | (b(1) << 8) | b(2);
        out.push(sym(n >> 18));
        out.push(sym(n >> 12));
        out.push(if chunk.len() > 1 { sym(n >> 6) } else { '=' });
        out.push(if chunk.len() > 2 { sym(n) } else { '=' });
    }
    out
}

/// The viridis colour map at `t` in [0, 1], piecewise linear through five stops.
pub(super) fn viridis(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * 4.0;
    let i = (x as usize).min(3);
    let u = x - i as f32;
    let (a, b) =
        (STOPS.get(i).copied().unwrap_or([0.0; 3]), STOPS.get(i + 1).copied().unwrap_or([0.0; 3]));
    let mix = |k: usize| {
        let (p, q) = (a.get(k).copied().unwrap_or(0.0), b.get(k).copied().unwrap_or(0.0));
        (p + (q - p) * u).round().clamp(0.0, 255.0) as u8
    };
    [mix(0), mix(1), mix(2)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (plain, encoded) in cases {
            assert_eq!(base64(plain.as_bytes()), encoded);
        }
    }

    #[test]
    fn viridis_runs_from_purple_to_yellow() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(f32::NAN), [68, 1, 84]);
    }

    #[test]
    fn raster_rows_are_flipped_to_image_order() {
        let rgba = raster_rgba(1, 2, |_, row| [row as u8, 0, 0, 255]);
        assert_eq!(rgba, Some(vec![1, 0, 0, 255, 0, 0, 0, 255]));
        assert_eq!(raster_rgba(0, 3, |_, _| [0; 4]), None);
    }
}
