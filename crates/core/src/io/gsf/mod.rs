//! GSF files as mrualign's lines: the codec is the crate `gsf` (crates/gsf), re-exported here
//! whole; this module converts between its records and [`crate::survey::Line`] (`line.rs`,
//! `convert.rs`, `build.rs`), streams a file of any size as a line (`stream.rs`, `batch.rs`,
//! `scan.rs`) and corrects files record by record (`correct_pass.rs`, `stream_correct.rs`).
//!
//! * [`GsfLineStream`]: a file of any size read as a line in chunks of pings ([`LineChunk`]),
//!   in the conventions of [`line_from_gsf`], with memory bounded by a chunk (`stream.rs`).
//! * [`correct_file`]: [`correct`] from file to file, streamed: the same bytes, memory
//!   bounded by a few blocks of records (`stream_correct.rs`).
//! * [`write_with_edits`]: the codec's [`encode_with_edits`] written through
//!   [`write_atomic`] (a temporary file in the target directory and a rename).
//! * [`line_from_gsf`] / [`line_edits`]: a file as a [`crate::survey::Line`] (conventions
//!   converted at this boundary: heave, depth correctors, lever arm, flags; see `line.rs`) and
//!   back; [`correct`] and [`inject`] on whole files; [`attitude_series`] for the simulator;
//!   [`file_from_line`]: a new minimal file from a line.

use std::path::Path;

pub use gsf::*;

mod batch;
mod build;
mod convert;
mod correct_pass;
mod line;
mod scan;
mod stream;
mod stream_correct;

#[cfg(test)]
mod tests;

/// The crate's atomic writer (`crate::io::write_atomic`), re-exported: `bytes` go to a new
/// temporary file in the target's directory, which is synced and renamed over the target, so
/// no half-written output exists on error.
pub use super::write_atomic;
pub use build::{file_from_line, file_from_line_with};
pub use line::{
    attitude_series, correct, inject, line_edits, line_from_gsf, parse_offset_triplet, CorrectedFile, GsfLine,
};
pub use stream::{read_whole, GsfLineStream, LineChunk};
pub use stream_correct::{correct_file, StreamedCorrection};

/// [`encode_with_edits`] then [`write_atomic`] (the crate's `io::write_atomic`: a temporary
/// file in the same directory, synced, renamed over `out`; removed on error) to `out`.
pub fn write_with_edits(
    file: &GsfFile,
    edits: &[PingEdit],
    params: &[(String, String)],
    out: &Path,
) -> Result<(), GsfError> {
    let bytes = encode_with_edits(file, edits, params)?;
    write_atomic(out, &bytes).map_err(|source| GsfError::Io { file: out.display().to_string(), source })
}
