//! ROS map_server maps: a flat YAML naming a PGM or PNG image, its resolution, origin and
//! thresholds.
//!
//! Where it sits: under [`super`], `std` only. Cell (0, 0) is the image's bottom-left pixel
//! and sits at the YAML `origin`; a pixel is free only by the YAML's rule, so unknown cells
//! (trinary −1) are obstacles.

use std::path::{Path, PathBuf};

use firmware::geometry::Vec2;

use super::load::{
    LoadedMap, MAX_GRID_FILE_BYTES, MAX_MAP_CELLS, MAX_YAML_BYTES, MapLoadError, check_cells,
    corrupt, read_capped,
};

/// How a ROS map image's pixels become occupancy (`mode` in the YAML).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RosMapMode {
    /// Occupied above `occupied_thresh`, free below `free_thresh`, else unknown.
    Trinary,
    /// Like trinary with intermediate costs in between; a translucent pixel is unknown.
    Scale,
    /// The gray value is the cost itself (0 = free).
    Raw,
}

/// The keys of a ROS map_server YAML file.
#[derive(Clone, Debug, PartialEq)]
pub struct RosMapYaml {
    /// `image`: the image file, relative to the YAML's folder unless absolute.
    pub image: PathBuf,
    /// `resolution`: metres per pixel.
    pub resolution_m: f32,
    /// `origin`: world x, y of the lower-left pixel's lower-left corner, and yaw.
    pub origin: [f32; 3],
    /// `negate`: whether white is occupied.
    pub negate: bool,
    /// `occupied_thresh` (default 0.65).
    pub occupied_thresh: f64,
    /// `free_thresh` (default 0.196).
    pub free_thresh: f64,
    /// `mode` (default trinary).
    pub mode: RosMapMode,
}

/// Loads a ROS map_server map: its YAML and the PGM or PNG image it names.
///
/// Cells are obstacles unless free by the YAML's rule: in trinary and scale modes a
/// pixel is free when its occupancy p ≤ `free_thresh` (p = (255 − v)/255, or v/255 with
/// `negate`), so unknown cells are obstacles; in raw mode when its value is 0. Colour
/// pixels use the mean of their channels. Row 0 of the grid is the image's bottom row.
/// The origin's yaw is kept ([`LoadedMap::origin_yaw_rad`]) but not applied.
///
/// # Errors
/// [`MapLoadError`] for a missing, unreadable, corrupt or oversized YAML or image.
pub fn load_ros_yaml(path: &Path) -> Result<LoadedMap, MapLoadError> {
    let yaml = read_capped(path, MAX_YAML_BYTES)?;
    let meta = parse_ros_yaml(&yaml)?;
    let image_path = match path.parent() {
        Some(dir) if meta.image.is_relative() => dir.join(&meta.image),
        _ => meta.image.clone(),
    };
    let bytes = read_capped(&image_path, MAX_GRID_FILE_BYTES)?;
    ros_map_from_image_bytes(&meta, &bytes).map_err(|e| match e {
        MapLoadError::Corrupt(why) => {
            MapLoadError::Corrupt(format!("image {}: {why}", image_path.display()))
        }
        other => other,
    })
}

/// Strips a `#` comment (outside quotes) and surrounding blanks from a YAML line.
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let mut prev_blank = true;
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '"' | '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '#') if prev_blank => return line.get(..i).unwrap_or(line).trim_end(),
            _ => {}
        }
        prev_blank = c.is_whitespace();
    }
    line.trim_end()
}

fn unquote(v: &str) -> &str {
    let v = v.trim();
    for q in ['"', '\''] {
        if let Some(inner) = v.strip_prefix(q).and_then(|s| s.strip_suffix(q)) {
            return inner;
        }
    }
    v
}

/// Parses the flat YAML of a ROS map (scalars, quoted strings, a flow or block list for
/// `origin`; other keys ignored).
///
/// # Errors
/// [`MapLoadError::Corrupt`] naming the line or key.
pub fn parse_ros_yaml(bytes: &[u8]) -> Result<RosMapYaml, MapLoadError> {
    let text = std::str::from_utf8(bytes).map_err(|_| corrupt("YAML is not UTF-8 text"))?;
    let yaml = Entries::parse(text)?;
    let image = yaml.image()?;
    let resolution = yaml.resolution()?;
    let origin = yaml.origin()?;
    let negate = yaml.negate()?;
    let occupied_thresh = yaml.thresh("occupied_thresh", 0.65)?;
    let free_thresh = yaml.thresh("free_thresh", 0.196)?;
    let mode = yaml.mode()?;
    Ok(RosMapYaml {
        image,
        resolution_m: resolution as f32,
        origin,
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// One `key: value` of the YAML and the line it is on.
struct Entry {
    key: String,
    value: String,
    line: usize,
}

/// The YAML's entries in file order, each block list folded into a flow list `[a,b,…]`.
struct Entries(Vec<Entry>);

impl Entries {
    /// Splits `text` into entries: a top-level `key: value` per line; indented `- item` lines
    /// continue the previous key's list.
    fn parse(text: &str) -> Result<Self, MapLoadError> {
        let mut entries: Vec<Entry> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let n = i + 1;
            let line = strip_comment(raw);
            if line.trim().is_empty() || line.trim() == "---" || line.trim() == "..." {
                continue;
            }
            let indented = line.starts_with([' ', '\t']);
            let item = line.trim_start().strip_prefix('-').map(str::trim);
            match (indented || line.starts_with('-'), item, entries.last_mut()) {
                // A block-list item continues the previous key's value.
                (true, Some(v), Some(Entry { value, .. }))
                    if value.is_empty() || (value.starts_with('[') && !value.ends_with(']')) =>
                {
                    value.push_str(if value.is_empty() { "[" } else { "," });
                    value.push_str(v);
                }
                (false, _, _) => {
                    let Some((key, value)) = line.split_once(':') else {
                        return Err(corrupt(format!("YAML line {n}: expected `key: value`")));
                    };
                    let key = unquote(key).to_string();
                    if entries.iter().any(|e| e.key == key) {
                        return Err(corrupt(format!("YAML line {n}: duplicate key `{key}`")));
                    }
                    entries.push(Entry { key, value: value.trim().to_string(), line: n });
                }
                _ => return Err(corrupt(format!("YAML line {n}: unexpected indentation"))),
            }
        }
        // Close block lists opened above.
        for Entry { value, .. } in &mut entries {
            if value.starts_with('[') && !value.ends_with(']') {
                value.push(']');
            }
        }
        Ok(Self(entries))
    }

    fn get(&self, key: &str) -> Option<&Entry> {
        self.0.iter().find(|e| e.key == key)
    }

    /// `key` of this entry is wrong: `what`, naming its line.
    fn bad(key: &str, line: usize, what: &str) -> MapLoadError {
        corrupt(format!("YAML line {line}: `{key}` {what}"))
    }

    /// `key` as a finite number, if present.
    fn number(&self, key: &str) -> Result<Option<f64>, MapLoadError> {
        match self.get(key) {
            None => Ok(None),
            Some(e) => unquote(&e.value)
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .map(Some)
                .ok_or_else(|| Self::bad(key, e.line, "must be a finite number")),
        }
    }

    /// `image`: required, not empty.
    fn image(&self) -> Result<PathBuf, MapLoadError> {
        let Some(e) = self.get("image") else {
            return Err(corrupt("YAML lacks `image`"));
        };
        let v = unquote(&e.value);
        if v.is_empty() {
            return Err(Self::bad("image", e.line, "is empty"));
        }
        Ok(PathBuf::from(v))
    }

    /// `resolution`: required, above zero also as an `f32`.
    fn resolution(&self) -> Result<f64, MapLoadError> {
        let resolution =
            self.number("resolution")?.ok_or_else(|| corrupt("YAML lacks `resolution`"))?;
        if !(resolution > 0.0 && (resolution as f32).is_finite() && resolution as f32 > 0.0) {
            let line = self.get("resolution").map_or(0, |e| e.line);
            return Err(Self::bad("resolution", line, "must be above zero"));
        }
        Ok(resolution)
    }

    /// `origin`: required, `[x, y]` or `[x, y, yaw]` of finite numbers.
    fn origin(&self) -> Result<[f32; 3], MapLoadError> {
        let Some(e) = self.get("origin") else {
            return Err(corrupt("YAML lacks `origin`"));
        };
        let inner = e
            .value
            .trim()
            .strip_prefix('[')
            .and_then(|s| s.strip_suffix(']'))
            .ok_or_else(|| Self::bad("origin", e.line, "must be a list [x, y, yaw]"))?;
        let parts: Vec<f32> = inner
            .split(',')
            .map(|p| unquote(p).parse::<f32>().ok().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| Self::bad("origin", e.line, "must hold finite numbers"))?;
        match parts.as_slice() {
            [x, y] => Ok([*x, *y, 0.0]),
            [x, y, yaw] => Ok([*x, *y, *yaw]),
            _ => Err(Self::bad("origin", e.line, "must be a list [x, y, yaw]")),
        }
    }

    /// `negate`: 0, 1, true or false (default false).
    fn negate(&self) -> Result<bool, MapLoadError> {
        let Some(e) = self.get("negate") else { return Ok(false) };
        match unquote(&e.value) {
            "0" | "false" | "False" | "FALSE" => Ok(false),
            "1" | "true" | "True" | "TRUE" => Ok(true),
            _ => Err(Self::bad("negate", e.line, "must be 0, 1, true or false")),
        }
    }

    /// A threshold `key` in [0, 1], `default` when absent.
    fn thresh(&self, key: &str, default: f64) -> Result<f64, MapLoadError> {
        let v = self.number(key)?.unwrap_or(default);
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(Self::bad(key, self.get(key).map_or(0, |e| e.line), "must be in [0, 1]"))
        }
    }

    /// `mode`: trinary (default), scale or raw.
    fn mode(&self) -> Result<RosMapMode, MapLoadError> {
        let Some(e) = self.get("mode") else { return Ok(RosMapMode::Trinary) };
        match unquote(&e.value) {
            "trinary" => Ok(RosMapMode::Trinary),
            "scale" => Ok(RosMapMode::Scale),
            "raw" => Ok(RosMapMode::Raw),
            _ => Err(Self::bad("mode", e.line, "must be trinary, scale or raw")),
        }
    }
}

/// Builds the grid of a ROS map from its image file's bytes (PGM or PNG, by content).
///
/// # Errors
/// [`MapLoadError::Corrupt`] for an undecodable image, [`MapLoadError::TooLarge`] over
/// [`MAX_MAP_CELLS`].
pub fn ros_map_from_image_bytes(
    meta: &RosMapYaml,
    bytes: &[u8],
) -> Result<LoadedMap, MapLoadError> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| corrupt(e.to_string()))?;
    if reader.format().is_none() {
        if let Ok(f) = image::ImageFormat::from_path(&meta.image) {
            reader.set_format(f);
        }
    }
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(8 * MAX_MAP_CELLS as u64);
    reader.limits(limits);
    let decoder = reader.into_decoder().map_err(|e| corrupt(e.to_string()))?;
    let (w, h) = image::ImageDecoder::dimensions(&decoder);
    let (width, height) = (w as usize, h as usize);
    check_cells(width, height)?;
    if width == 0 || height == 0 {
        return Err(corrupt("image has no pixels"));
    }
    let img = image::DynamicImage::from_decoder(decoder).map_err(|e| corrupt(e.to_string()))?;
    let colour = img.color().has_color();
    let rgba = img.into_rgba8();
    let mut cells = vec![1_u8; width * height];
    // Image row 0 is the top; grid row 0 is the bottom.
    for (out, px_row) in cells.chunks_exact_mut(width).rev().zip(rgba.rows()) {
        for (cell, px) in out.iter_mut().zip(px_row) {
            let [r, g, b, a] = px.0;
            let v = if colour {
                (u32::from(r) + u32::from(g) + u32::from(b)) as f64 / 3.0
            } else {
                f64::from(r)
            };
            let p = if meta.negate { v / 255.0 } else { (255.0 - v) / 255.0 };
            // map_server's order: occupied first, then free, else unknown.
            let trinary_free = p < meta.occupied_thresh && p <= meta.free_thresh;
            let free = match meta.mode {
                RosMapMode::Trinary => trinary_free,
                RosMapMode::Scale => a == 255 && trinary_free,
                RosMapMode::Raw => v == 0.0,
            };
            *cell = u8::from(!free);
        }
    }
    let [x, y, yaw] = meta.origin;
    LoadedMap::new(cells, (width, height), meta.resolution_m, Vec2::new(x, y), yaw)
}
