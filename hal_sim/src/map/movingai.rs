//! MovingAI `.map` grids (the benchmark maps of movingai.com): header, then one character per
//! cell.
//!
//! Where it sits: under [`super`], `std` only. Frame (DESIGN.md): cell (x, y), column x and
//! row y counted from the top, has its centre at ((x + 0.5)·r, (H − y − 0.5)·r) for r metres
//! per cell, so the `.scen` pairs convert exactly.

use std::path::Path;

use firmware::geometry::Vec2;

use super::load::{
    LoadedMap, MAX_GRID_FILE_BYTES, MapLoadError, check_cells, corrupt, read_capped,
};

/// Loads a MovingAI `.map` grid with `resolution_m` metres per cell.
///
/// Frame (DESIGN.md): cell (x, y), column x and row y counted from the top, has its centre
/// at ((x + 0.5)·r, (H − y − 0.5)·r); the grid's origin is (0, 0).
///
/// # Errors
/// [`MapLoadError`] for a missing, unreadable, corrupt or oversized file or a bad
/// resolution.
pub fn load_movingai(path: &Path, resolution_m: f32) -> Result<LoadedMap, MapLoadError> {
    if !(resolution_m.is_finite() && resolution_m > 0.0) {
        return Err(MapLoadError::BadResolution);
    }
    let bytes = read_capped(path, MAX_GRID_FILE_BYTES)?;
    parse_movingai(&bytes, resolution_m)
}

/// Parses the bytes of a MovingAI `.map` file (header `type`, `height`, `width`, `map`,
/// then H rows of W characters, LF or CRLF). `.`, `G`, `S` are free; `@`, `O`, `T` and
/// `W` (water, not passable from ground) are obstacles; any other character is an error.
///
/// # Errors
/// [`MapLoadError::Corrupt`] naming the line, [`MapLoadError::TooLarge`] over
/// [`MAX_MAP_CELLS`](super::MAX_MAP_CELLS), [`MapLoadError::BadResolution`].
pub fn parse_movingai(bytes: &[u8], resolution_m: f32) -> Result<LoadedMap, MapLoadError> {
    if !(resolution_m.is_finite() && resolution_m > 0.0) {
        return Err(MapLoadError::BadResolution);
    }
    let mut lines = bytes
        .split(|&b| b == b'\n')
        .map(|l| l.strip_suffix(b"\r").unwrap_or(l))
        .enumerate()
        .map(|(i, l)| (i + 1, l));
    let mut width = None;
    let mut height = None;
    let mut seen_type = false;
    loop {
        let Some((n, line)) = lines.next() else {
            return Err(corrupt("header ends before the `map` line"));
        };
        let text = std::str::from_utf8(line)
            .map_err(|_| corrupt(format!("line {n}: header is not text")))?
            .trim();
        if text.is_empty() {
            continue;
        }
        let mut words = text.split_whitespace();
        let key = words.next().unwrap_or_default();
        let value = words.next();
        if words.next().is_some() {
            return Err(corrupt(format!("line {n}: unexpected header `{text}`")));
        }
        let number = |v: Option<&str>| -> Result<usize, MapLoadError> {
            v.and_then(|v| v.parse::<usize>().ok()).filter(|&x| x > 0).ok_or_else(|| {
                corrupt(format!("line {n}: `{key}` needs a whole number above zero"))
            })
        };
        match (key, value) {
            ("type", Some(_)) if !seen_type => seen_type = true,
            ("height", v) if height.is_none() => height = Some(number(v)?),
            ("width", v) if width.is_none() => width = Some(number(v)?),
            ("map", None) => break,
            _ => return Err(corrupt(format!("line {n}: unexpected header `{text}`"))),
        }
    }
    let (Some(width), Some(height)) = (width, height) else {
        return Err(corrupt("header lacks `height` or `width`"));
    };
    check_cells(width, height)?;
    let mut cells = vec![0_u8; width * height];
    // File row y (from the top) is grid row H − 1 − y (from the bottom).
    for (out_row, chunk) in cells.chunks_exact_mut(width).rev().enumerate() {
        let Some((n, line)) = lines.next().filter(|(_, l)| !l.is_empty()) else {
            return Err(corrupt(format!("expected {height} rows, found {out_row}")));
        };
        if line.len() != width {
            return Err(corrupt(format!(
                "line {n}: row has {} characters, expected {width}",
                line.len()
            )));
        }
        for (cell, &ch) in chunk.iter_mut().zip(line) {
            *cell = match ch {
                b'.' | b'G' | b'S' => 0,
                b'@' | b'O' | b'T' | b'W' => 1,
                other => {
                    return Err(corrupt(format!(
                        "line {n}: unexpected character {:?}",
                        char::from(other)
                    )));
                }
            };
        }
    }
    if let Some((n, _)) = lines.find(|(_, l)| !l.iter().all(u8::is_ascii_whitespace)) {
        return Err(corrupt(format!("line {n}: data after the last row")));
    }
    LoadedMap::new(cells, (width, height), resolution_m, Vec2::zeros(), 0.0)
}
