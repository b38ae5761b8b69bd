//! Readers and writers, one module per format. Conventions are converted at this boundary.
//! Every writer goes through [`write_atomic_with`]: the output appears whole or not at all.

pub mod gsf;
pub mod kongsberg;
pub mod source;
pub mod text;

use std::fs::{File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};

/// A piece of input quoted in a message: control characters escaped (a file's ESC bytes must
/// not colour the terminal), at most [`QUOTE_CHARS`] characters (a 10 MB cell is not a
/// message).
pub fn shorten(s: &str) -> String {
    shorten_to(s, QUOTE_CHARS)
}

/// `s` with control characters escaped, cut to `max_chars` characters (an ellipsis where cut).
pub fn shorten_to(s: &str, max_chars: usize) -> String {
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i == max_chars {
            out.push('…');
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// The most characters of input a message quotes.
pub const QUOTE_CHARS: usize = 80;

/// The temporary files this process is writing: what [`remove_temporaries`] removes when
/// the process is told to stop (SIGINT, SIGTERM, SIGHUP: main.rs).
static TEMPORARIES: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Temporary files of killed runs removed by this one (for a warning).
static STALE_REMOVED: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Removes every temporary file this process is writing; for a signal handler, just before
/// the process exits.
///
/// The registry stays locked afterwards: a writer that would make a temporary file (or rename
/// one) waits for the lock, so none is left behind by a thread still running while the
/// process exits.
pub fn remove_temporaries() {
    if let Ok(t) = TEMPORARIES.lock() {
        for p in t.iter() {
            let _ = std::fs::remove_file(p);
        }
        std::mem::forget(t);
    }
}

/// The temporary files of killed runs found and removed so far (and forgets them).
pub fn take_stale_removed() -> Vec<PathBuf> {
    STALE_REMOVED.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
}

/// `settle` (a rename over the output, or a removal) done to the temporary file `p`, which is
/// then forgotten, under the registry's lock: a stop either removes the file first or finds
/// it settled, never a file renamed or removed but still listed, or one left behind.
fn settle_temporary(p: &Path, settle: impl FnOnce(&Path) -> io::Result<()>) -> io::Result<()> {
    let registry = TEMPORARIES.lock();
    let settled = settle(p);
    if let Ok(mut t) = registry {
        t.retain(|x| x != p);
    }
    settled
}

/// Writes `path` atomically: `write` fills a temporary file in the same folder, which is
/// synced and renamed over `path`. On any error the temporary file is removed and an
/// existing file at `path` is unchanged; so it is when the process is stopped by a signal.
/// A temporary file of the same output left by a killed run (its process gone) is removed.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&mut File) -> io::Result<()>) -> io::Result<()> {
    let (tmp_path, mut tmp) = create_temp(path)?;
    let result = write(&mut tmp).and_then(|()| tmp.sync_all()).and_then(|()| {
        drop(tmp);
        settle_temporary(&tmp_path, |p| std::fs::rename(p, path))
    });
    if let Err(e) = result {
        let _ = settle_temporary(&tmp_path, |p| std::fs::remove_file(p));
        return Err(e);
    }
    sync_dir(path);
    Ok(())
}

/// Removes `.{base}.{pid}.*.tmp` files in `dir` whose process no longer runs (Linux: no
/// /proc/{pid}): what a killed writer of the same output left.
fn remove_stale_temporaries(dir: &Path, base: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let prefix = format!(".{base}.");
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix(&prefix).filter(|_| name.ends_with(".tmp")) else { continue };
        let Some(pid) = rest.split('.').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
        if pid != std::process::id()
            && !Path::new(&format!("/proc/{pid}")).exists()
            && std::fs::remove_file(e.path()).is_ok()
        {
            if let Ok(mut v) = STALE_REMOVED.lock() {
                v.push(e.path());
            }
        }
    }
}

/// [`write_atomic_with`] for bytes already in memory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    use std::io::Write;
    write_atomic_with(path, |f| f.write_all(bytes))
}

/// Creates a new temporary file next to `target`.
fn create_temp(target: &Path) -> io::Result<(PathBuf, File)> {
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let base = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name"))?;
    remove_stale_temporaries(dir, &base);
    let nanos =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.subsec_nanos()).unwrap_or(0);
    let mut attempt = 0u32;
    loop {
        let tmp = dir.join(format!(".{base}.{}.{nanos:x}.{attempt}.tmp", std::process::id()));
        // Created and registered under one lock: a stop between the two would leave the file.
        let mut registry = TEMPORARIES.lock();
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => {
                if let Ok(t) = registry.as_mut() {
                    t.push(tmp.clone());
                }
                return Ok((tmp, f));
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists && attempt < 100 => attempt += 1,
            Err(e) => return Err(e),
        }
    }
}

/// Makes the rename durable where the platform allows (best effort).
fn sync_dir(target: &Path) {
    #[cfg(unix)]
    {
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = target;
}

#[cfg(test)]
mod quote_tests {
    use super::*;

    #[test]
    fn quoted_input_is_short_and_escaped() {
        assert_eq!(shorten("a\x1b[31mb\u{0}"), "a\\u{1b}[31mb\\u{0}");
        let long = "x".repeat(10_000);
        assert_eq!(shorten(&long).chars().count(), QUOTE_CHARS + 1);
    }
}
