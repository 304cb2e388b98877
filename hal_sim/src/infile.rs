//! Input files read whole, safely: a regular file (a named pipe, socket or device is refused
//! before it is opened, so it cannot block), at most a given size (checked before and while
//! reading, so a file that grows meanwhile is refused too). What the scenario loader and
//! `ehpf-sim run --load-learned` read.

use std::io::Read as _;
use std::path::Path;
use std::vec::Vec;

/// Why a file was not read.
#[derive(Debug)]
pub enum Refusal {
    /// It could not be opened or read.
    Io(std::io::Error),
    /// It is a folder (`true`) or a pipe, socket or device (`false`).
    NotRegular {
        /// Whether it is a folder.
        folder: bool,
    },
    /// It holds more than the bound allows.
    TooLarge,
}

/// The bytes of the regular file at `path`, at most `max_bytes` of them.
///
/// # Errors
/// A [`Refusal`] saying why not.
pub fn read_bounded(path: &Path, max_bytes: u64) -> Result<Vec<u8>, Refusal> {
    let meta = std::fs::metadata(path).map_err(Refusal::Io)?;
    if !meta.is_file() {
        return Err(Refusal::NotRegular { folder: meta.is_dir() });
    }
    if meta.len() > max_bytes {
        return Err(Refusal::TooLarge);
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(max_bytes.saturating_add(1)).read_to_end(&mut bytes))
        .map_err(Refusal::Io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(Refusal::TooLarge);
    }
    Ok(bytes)
}
