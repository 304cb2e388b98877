//! Output files that lose nothing: checked before any work, written atomically.
//!
//! Where it sits: at the host's edge, `std` only, used by `ehpf-sim` for every file it
//! writes (`--json`, `--svg`, `--svg-dir` pictures). [`check`] runs before a simulation
//! starts, so a path that cannot be written fails at once with nothing run and nothing
//! written; [`distinct`] refuses two outputs that name one file (`--json X --svg X`);
//! [`write_atomic`] writes a temporary file in the same folder, flushes it to disk and renames
//! it over the target, so a write cut off midway (a full disk, a kill) leaves the previous
//! file as it was.
//!
//! ```
//! use hal_sim::outfile;
//! let dir = std::env::temp_dir().join(format!("outfile-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let report = dir.join("run.json");
//! assert!(outfile::check(&report).is_ok());
//! outfile::write_atomic(&report, b"{}").unwrap();
//! assert_eq!(std::fs::read(&report).unwrap(), b"{}");
//! // A folder is not a file, and two outputs may not share one:
//! assert!(outfile::check(&dir).unwrap_err().contains("is a folder"));
//! let same = outfile::distinct(&[("--json", &report), ("--svg", &dir.join("./run.json"))]);
//! assert!(same.unwrap_err().contains("--json and --svg"));
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The folder `path` is in (`.` for a bare file name).
fn folder(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Where `path` will land: its folder made absolute and canonical, and its file name.
fn target(path: &Path) -> Option<PathBuf> {
    let dir = std::fs::canonicalize(folder(path)).ok()?;
    Some(dir.join(path.file_name()?))
}

/// A temporary name beside `path`, unique to this process.
fn temporary(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    folder(path).join(format!(".{name}.{}.tmp", std::process::id()))
}

/// Checks that `path` can be written: it names a file (not a folder, nor an existing pipe,
/// socket or device, which a write would block on or never finish), its folder exists, and a
/// file can be created in that folder (a trial temporary file, removed at once).
///
/// # Errors
/// One line, `PATH: cannot write: why`.
pub fn check(path: &Path) -> Result<(), String> {
    let bad = |why: &dyn core::fmt::Display| format!("{}: cannot write: {why}", path.display());
    if path.as_os_str().is_empty() {
        return Err("<command line>: an output path is empty".to_owned());
    }
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => return Err(bad(&"is a folder")),
        Ok(m) if !m.is_file() => return Err(bad(&"not a regular file (a pipe, socket or device)")),
        Ok(_) | Err(_) => {}
    }
    if path.file_name().is_none() {
        return Err(bad(&"names no file"));
    }
    let dir = folder(path);
    if !dir.is_dir() {
        return Err(bad(&format_args!("no folder {}", dir.display())));
    }
    let trial = temporary(path);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&trial)
        .map_err(|e| bad(&format_args!("cannot create a file in {}: {e}", dir.display())))?;
    std::fs::remove_file(&trial).map_err(|e| bad(&e))
}

/// Checks that no two of `outputs` (each a flag and its path) name the same file.
///
/// # Errors
/// One line naming both flags and the file.
pub fn distinct(outputs: &[(&str, &Path)]) -> Result<(), String> {
    for (i, (flag_a, a)) in outputs.iter().enumerate() {
        for (flag_b, b) in outputs.iter().skip(i + 1) {
            let same = match (target(a), target(b)) {
                (Some(x), Some(y)) => x == y,
                _ => a == b,
            };
            if same {
                return Err(format!(
                    "<command line>: {flag_a} and {flag_b} both write {}: give each its own file",
                    a.display()
                ));
            }
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed to disk,
/// then renamed over `path`. On any failure the temporary file is removed and `path` is as it
/// was.
///
/// # Errors
/// One line, `PATH: cannot write: why`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let bad = |why: &dyn core::fmt::Display| format!("{}: cannot write: {why}", path.display());
    let tmp = temporary(path);
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_all()
        })
        .and_then(|()| std::fs::rename(&tmp, path));
    written.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        bad(&e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ehpf-outfile-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{e}"));
        d
    }

    #[test]
    fn a_missing_folder_or_a_folder_is_refused_by_name() {
        let d = dir("refuse");
        let e = check(&d.join("no/such/x.json")).unwrap_err();
        assert!(e.contains("no folder") && e.contains("x.json"), "{e}");
        assert!(check(&d).unwrap_err().contains("is a folder"));
        assert!(check(Path::new("")).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn check_leaves_nothing_behind_and_an_existing_file_untouched() {
        let d = dir("clean");
        let f = d.join("r.json");
        std::fs::write(&f, b"old").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(check(&f), Ok(()));
        assert_eq!(std::fs::read(&f).unwrap_or_default(), b"old");
        assert_eq!(std::fs::read_dir(&d).map(|r| r.count()).unwrap_or(0), 1, "no trial file left");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_atomic_write_replaces_the_whole_file_or_leaves_it() {
        let d = dir("atomic");
        let f = d.join("r.json");
        std::fs::write(&f, b"the previous report").unwrap_or_else(|e| panic!("{e}"));
        write_atomic(&f, b"new").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(std::fs::read(&f).unwrap_or_default(), b"new");
        // A write that cannot happen (into a folder that is gone) leaves no temporary file.
        let gone = d.join("gone");
        std::fs::create_dir_all(&gone).unwrap_or_else(|e| panic!("{e}"));
        std::fs::remove_dir_all(&gone).unwrap_or_else(|e| panic!("{e}"));
        assert!(write_atomic(&gone.join("x.svg"), b"x").is_err());
        assert_eq!(std::fs::read_dir(&d).map(|r| r.count()).unwrap_or(0), 1);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn two_spellings_of_one_file_are_the_same_output() {
        let d = dir("same");
        let a = d.join("x.out");
        let b = d.join(".").join("x.out");
        assert!(distinct(&[("--json", &a), ("--svg", &b)]).is_err());
        assert!(distinct(&[("--json", &a), ("--svg", &d.join("y.out"))]).is_ok());
        let _ = std::fs::remove_dir_all(&d);
    }
}
