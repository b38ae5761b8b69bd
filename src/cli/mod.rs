//! The command line: argument types (clap) and what each subcommand does. `main.rs` only
//! parses and calls [`run`].

use crate::correct::{self, Correction};
use crate::engine::choice::{self, Backend, ChosenEngine};
use crate::engine::{cpu::CpuEngine, moments::MomentsEngine, Engine};
use crate::estimate::{self, Estimate, EstimateConfig, Metric, StandardError};
use crate::io::source::{self, Format};
use crate::io::{self, gsf};
use crate::pipeline;
use crate::report;
use crate::sim::{self, AttitudeSource, SimConfig, Terrain};
use crate::survey::Line;
use crate::wavelet::Wavelet;
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Prints a line to stdout, returning the error (a closed pipe among them) instead of
/// panicking as `println!` does.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if !QUIET.load(std::sync::atomic::Ordering::Relaxed) {
            writeln!(std::io::stdout(), $($arg)*)?
        }
    }};
}

static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Keeps [`run`] from writing its results to standard output (they still go to the files
/// asked for; warnings still go to standard error): for callers that run commands in
/// process, as the test suite's fuzz harness runs thousands.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, std::sync::atomic::Ordering::Relaxed);
}

mod args;
mod bench;
mod correct_cmd;
mod estimate_cmd;
mod report_cmd;
mod simulate_cmd;

pub use args::*;
use bench::*;
use correct_cmd::*;
use estimate_cmd::*;
use report_cmd::*;
use simulate_cmd::*;

#[derive(Parser, Debug)]
#[command(
    name = "mrualign",
    version,
    about = "Find and remove the yaw misalignment of a multibeam's motion sensor (Yang et al. 2010)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Simulate a line recorded with a misaligned MRU (paper Fig. 3 defaults).
    Simulate(SimulateArgs),
    /// Estimate the misalignment α from one or more lines.
    Estimate(EstimateArgs),
    /// Re-georeference every beam of a line with α (and the lever arm).
    Correct(CorrectArgs),
    /// Turn a line's MRU by a known α: what the sonar would have recorded (a known answer).
    Inject(InjectArgs),
    /// The structure of a GSF file as JSON (as libgsf decodes it).
    Dump(DumpArgs),
    /// Depth differences of two versions of a line.
    Diff(DiffArgs),
    /// Beam-candidate evaluations per second of the engines.
    Bench(BenchArgs),
    /// Simulate, estimate, correct, and compare with the truth.
    Demo(DemoArgs),
    /// Write a report a hydrographer can look at: terrain, scatter plots, spectra, S-44.
    Report(ReportArgs),
    /// Combine partials written by `estimate --partial` into one estimate.
    Merge(MergeArgs),
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(a) => simulate(&a),
        Command::Estimate(a) => estimate_cmd(&a),
        Command::Correct(a) => correct_cmd(&a),
        Command::Inject(a) => inject_cmd(&a),
        Command::Dump(a) => dump_cmd(&a),
        Command::Diff(a) => diff_cmd(&a),
        Command::Bench(a) => bench_cmd(&a),
        Command::Demo(a) => demo(&a),
        Command::Report(a) => report_cmd(&a),
        Command::Merge(a) => merge_cmd(&a),
    }
}

pub(super) fn format_or_bail(path: &Path) -> Result<Format> {
    Ok(source::format(path)?)
}

/// Prints a reader's findings on stderr.
pub(super) fn warn_all(warnings: &[String]) {
    for w in warnings {
        eprintln!("mrualign: warning: {w}");
    }
}

/// A GSF file read as a line, its findings on stderr.
pub(super) fn read_gsf_line(path: &Path) -> Result<(gsf::GsfFile, gsf::GsfLine)> {
    let (file, line, warnings) = source::read_gsf(path)?;
    warn_all(&warnings);
    Ok((file, line))
}

pub(super) fn read_line(path: &Path) -> Result<Line> {
    let read = source::read_line(path)?;
    warn_all(&read.warnings);
    Ok(read.line)
}

/// Writes a line; as GSF, a new file holding it (`gsf::file_from_line`).
pub(super) fn write_line(path: &Path, line: &Line) -> Result<()> {
    write_line_with(path, line, None)
}

/// [`write_line`], a GSF with each ping's depth corrector where `depth_corrector_m` gives
/// them (a Kongsberg line's: its depths then below the water line).
pub(super) fn write_line_with(path: &Path, line: &Line, depth_corrector_m: Option<&[f64]>) -> Result<()> {
    match format_or_bail(path)? {
        Format::Text => Ok(io::text::write_line(path, line)?),
        Format::Gsf => {
            let bytes = gsf::file_from_line_with(line, &path.display().to_string(), depth_corrector_m)?;
            io::write_atomic(path, &bytes).with_context(|| format!("{}: cannot write", path.display()))
        }
        Format::Kmall | Format::All => bail!(not_written(path)),
    }
}

/// Why a Kongsberg path is no output.
pub(super) fn not_written(path: &Path) -> String {
    format!(
        "{}: .kmall and .all are what a system records and are only read: write the line as .gsf or .csv",
        path.display()
    )
}

pub(super) fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    io::write_atomic(path, bytes).with_context(|| format!("{}: cannot write", path.display()))
}

pub(super) fn expand_inputs(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    Ok(source::expand(paths)?)
}

pub(super) fn regular_file(path: &Path) -> Result<()> {
    Ok(source::regular_file(path)?)
}

pub(super) fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    io::write_atomic(path, text.as_bytes()).with_context(|| format!("{}: cannot write", path.display()))
}

/// A progress bar on stderr, hidden when stderr is not a terminal.
pub(super) fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {pos}/{len} {elapsed}").unwrap().progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// [`progress_bar`] over bytes, with the throughput.
pub(super) fn byte_progress_bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} [{bar:30}] {bytes}/{total_bytes} {binary_bytes_per_sec} {elapsed}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// A path as the file system will resolve it: canonical where it exists, else its folder's
/// canonical path joined with its name (an output not written yet).
pub(super) fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match (std::fs::canonicalize(parent), path.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => path.to_path_buf(),
    }
}

/// The one guard of every writer, before anything is read: no output may be an input (the
/// same file through links and relative paths), and no two outputs may be one file.
pub(super) fn guard_outputs(inputs: &[&Path], outputs: &[(&str, &Path)]) -> Result<()> {
    let ins: Vec<PathBuf> = inputs.iter().map(|p| resolved(p)).collect();
    for (k, (what, out)) in outputs.iter().enumerate() {
        let o = resolved(out);
        if let Some(i) = ins.iter().position(|i| *i == o) {
            bail!("{}: {what} would replace the input {}; choose another path", out.display(), inputs[i].display());
        }
        if let Some((other, _)) = outputs[..k].iter().find(|(_, p)| resolved(p) == o) {
            bail!("{}: given as both {other} and {what}; one would be lost", out.display());
        }
    }
    Ok(())
}
