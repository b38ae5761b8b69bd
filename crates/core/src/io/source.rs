//! Line sources: the paths a user gives, as lines. A folder stands for the lines it holds
//! (sorted by name); the format comes from the extension (`.csv`/`.txt` text, `.gsf`,
//! Kongsberg `.kmall` and `.all`; a folder may mix them); an
//! input must be a regular file (a FIFO reads as empty or blocks, `/dev/zero` has no end).
//! A reader's findings (values set aside, records it could not use) come back beside the
//! line, for the caller to say: the library prints nothing.

use crate::io::{gsf, kongsberg, text};
use crate::survey::Line;
use std::path::{Path, PathBuf};

/// GSF files up to this size are read once into memory for an estimate; larger ones are read
/// from the file for every pass (an estimate of a 204 MB line in memory peaks at 320 MiB).
pub const IN_MEMORY_GSF_BYTES: u64 = 256 << 20;

/// The formats lines are read from and written to, by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Text,
    Gsf,
    /// Kongsberg `.kmall` (read only).
    Kmall,
    /// Kongsberg `.all` (read only).
    All,
}

impl Format {
    /// Whether lines can be written in this format (the Kongsberg formats are what a system
    /// recorded: they are read, never written).
    pub fn writable(self) -> bool {
        matches!(self, Format::Text | Format::Gsf)
    }
}

/// Why a path gives no line.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("{}: unknown format (expected .csv, .gsf, .kmall or .all)", .0.display())]
    UnknownFormat(PathBuf),
    #[error("{}: not a regular file (a FIFO, socket or device): give a file", .0.display())]
    NotRegular(PathBuf),
    #[error("{}: cannot list the folder", path.display())]
    CannotList {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: the folder holds no line (.csv, .gsf, .kmall or .all)", .0.display())]
    EmptyFolder(PathBuf),
    #[error("{}: no pings", .0.display())]
    NoPings(PathBuf),
    #[error(transparent)]
    Text(#[from] text::TextError),
    #[error(transparent)]
    Gsf(#[from] gsf::GsfError),
    #[error(transparent)]
    Kongsberg(#[from] kongsberg::KongsbergError),
}

/// A line and what its reader found on the way.
pub struct ReadLine {
    pub line: Line,
    pub warnings: Vec<String>,
    /// Per ping, metres from the line's depth to the file's depth below the water line, where
    /// the line's depth is from the transducer (Kongsberg files): what a GSF written from the
    /// line holds as its depth corrector.
    pub depth_corrector_m: Option<Vec<f64>>,
}

/// The format of `path`, by its extension.
pub fn format_of(path: &Path) -> Option<Format> {
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("csv") | Some("txt") => Some(Format::Text),
        Some("gsf") => Some(Format::Gsf),
        Some("kmall") => Some(Format::Kmall),
        Some("all") => Some(Format::All),
        _ => None,
    }
}

/// [`format_of`], or the error that names the file.
pub fn format(path: &Path) -> Result<Format, SourceError> {
    format_of(path).ok_or_else(|| SourceError::UnknownFormat(path.to_path_buf()))
}

/// Inputs are regular files (or paths that do not exist: their reader says so).
pub fn regular_file(path: &Path) -> Result<(), SourceError> {
    match std::fs::metadata(path) {
        Ok(m) if !m.is_file() && !m.is_dir() => Err(SourceError::NotRegular(path.to_path_buf())),
        _ => Ok(()),
    }
}

/// Files, with folders expanded to the lines they hold (sorted by name).
pub fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, SourceError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let listing = std::fs::read_dir(p).map_err(|source| SourceError::CannotList { path: p.clone(), source })?;
            let mut found: Vec<PathBuf> = listing
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.is_file() && format_of(f).is_some())
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(SourceError::EmptyFolder(p.clone()));
            }
            out.extend(found);
        } else {
            regular_file(p)?;
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// A GSF file and the line it holds, with what the readers found.
pub fn read_gsf(path: &Path) -> Result<(gsf::GsfFile, gsf::GsfLine, Vec<String>), SourceError> {
    regular_file(path)?;
    let file = gsf::read(path)?;
    let read = gsf::line_from_gsf(&file)?;
    let warnings = file.warnings.iter().chain(&read.warnings).cloned().collect();
    Ok((file, read, warnings))
}

/// The line of a file of either format.
pub fn read_line(path: &Path) -> Result<ReadLine, SourceError> {
    regular_file(path)?;
    match format(path)? {
        Format::Text => Ok(ReadLine { line: text::read_line(path)?, warnings: Vec::new(), depth_corrector_m: None }),
        Format::Gsf => {
            let (_, read, warnings) = read_gsf(path)?;
            Ok(ReadLine { line: read.line, warnings, depth_corrector_m: None })
        }
        Format::Kmall => {
            let (_, read) = kongsberg::kmall::read_line(path)?;
            Ok(ReadLine { line: read.line, warnings: read.warnings, depth_corrector_m: Some(read.depth_corrector_m) })
        }
        Format::All => {
            let (_, read) = kongsberg::all::read_line(path)?;
            Ok(ReadLine { line: read.line, warnings: read.warnings, depth_corrector_m: Some(read.depth_corrector_m) })
        }
    }
}

/// A line for estimation: a GSF file through the streaming reader, in one pass (the line,
/// not the file's records, in memory; beam angles are not read); text as [`read_line`].
pub fn read_line_for_estimate(path: &Path) -> Result<ReadLine, SourceError> {
    if format(path)? != Format::Gsf {
        return read_line(path);
    }
    let (line, warnings) = gsf::read_whole(path, true)?;
    Ok(ReadLine {
        line: line.ok_or_else(|| SourceError::NoPings(path.to_path_buf()))?,
        warnings,
        depth_corrector_m: None,
    })
}

/// Whether a line is estimated from its file pass by pass rather than read into memory once:
/// GSF files over [`IN_MEMORY_GSF_BYTES`], or every GSF file where `stream` asks for it.
pub fn streamed(path: &Path, stream: bool) -> Result<bool, SourceError> {
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    Ok(format(path)? == Format::Gsf && (stream || size > IN_MEMORY_GSF_BYTES))
}
