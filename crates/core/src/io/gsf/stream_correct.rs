//! [`super::correct`] for files of any size: the same output, byte for byte, with memory
//! bounded by a few blocks of records whatever the file's size.
//!
//! What the correction writes depends on the processing parameters (the applied α, the
//! lever arm, which record gets a parameter the file lacks), which a file may hold anywhere.
//! Files hold them before their pings, so the correction reads what precedes the first ping
//! (`scan.rs`), and makes one pass over the file on that basis (`correct_pass.rs`), checking
//! as it goes what a full first pass would have checked. Should a processing parameters
//! record follow a ping, or a latency be asked for (it reads the attitude between pings,
//! before and after each one), the correction makes a full first pass first, then the
//! correcting pass: the file is read twice.
//!
//! Where a corrected value does not fit its field, `encode` moves the offset of the scale
//! factor its group of pings shares; the stream knows which offsets move only at the end
//! (`crates/gsf/src/widen.rs`), and then writes the file again in a second pass with them. Files that need
//! no widening (the usual case: real files carry far more headroom than a correction uses)
//! take one pass.
//!
//! The output is written through a temporary file and a rename (`io::write_atomic_with`): a
//! failure leaves no output, and an existing output as it was. A file with several faults
//! may report another one first than [`super::read`] does (see `stream.rs`).

use super::convert::LineParams;
use super::correct_pass::{Halt, Job, Pass};
use super::line::{plan_correction, CorrectionPlan};
use super::scan::{scan, Extent, Scan};
use super::{fill_corrector_warning, GsfError};
use crate::correct::Correction;
use crate::mounting::AttitudeSeries;
use std::fs::File;
use std::io::Seek;
use std::path::Path;

/// What [`correct_file`] did.
#[derive(Debug, Clone)]
pub struct StreamedCorrection {
    pub pings: usize,
    /// Beams re-georeferenced (the valid ones).
    pub valid_beams: usize,
    /// The α applied now (rounded to the 0.01° of `APPLIED_MRU_HEADING`).
    pub alpha_applied_deg: f64,
    /// What `APPLIED_MRU_HEADING` says now.
    pub alpha_total_deg: f64,
    /// The findings of `line_from_gsf` about the file.
    pub warnings: Vec<String>,
    /// The reader's findings ([`super::GsfFile::warnings`]).
    pub reader_warnings: Vec<String>,
    /// Times the file was read: 1, 2 with a full first pass, one more where scale factor
    /// offsets had to move.
    pub reads: usize,
}

/// What a correction rests on: a first pass and what follows from it.
struct Basis {
    scan: Scan,
    speculative: bool,
    params: LineParams,
    plan: CorrectionPlan,
    series: Option<AttitudeSeries>,
}

impl Basis {
    /// From a first pass over the whole file.
    fn full(input: &Path, name: &str, c: &Correction, force_reapply: bool) -> Result<Basis, GsfError> {
        let scan = scan(input, name, c.latency_s != 0.0, Extent::WholeFile)?;
        Basis::of(scan, false, c, force_reapply)
    }

    /// From what precedes the first ping, where that can be the basis: no latency, and no
    /// fault or refusal (a full first pass decides those, as it may find another fault first
    /// or a later parameter that changes the answer).
    fn speculative(input: &Path, name: &str, c: &Correction, force_reapply: bool) -> Option<Basis> {
        if c.latency_s != 0.0 {
            return None;
        }
        let scan = scan(input, name, false, Extent::UntilFirstPing).ok()?;
        Basis::of(scan, true, c, force_reapply).ok()
    }

    /// A pass on this basis.
    fn job<'a>(
        &'a self,
        input: &'a Path,
        output: &'a Path,
        name: &'a str,
        progress: &'a (dyn Fn(u64, u64) + Sync),
    ) -> Job<'a> {
        Job {
            input,
            output,
            name,
            scan: &self.scan,
            speculative: self.speculative,
            params: &self.params,
            plan: &self.plan,
            series: self.series.as_ref(),
            progress,
        }
    }

    fn of(scan: Scan, speculative: bool, c: &Correction, force_reapply: bool) -> Result<Basis, GsfError> {
        let params = LineParams::read(&scan)?;
        let plan = plan_correction(&scan, params.applied_alpha_deg, params.mru_offset_m, c, force_reapply)?;
        let alpha = params.applied_alpha_deg.to_radians();
        let series = scan.attitudes.as_ref().map(|a| a.series(alpha, params.lever_arm_m));
        Ok(Basis { scan, speculative, params, plan, series })
    }
}

/// Corrects `input` into `output` as [`super::correct`] does (see there and the module
/// comment). `progress` is told the bytes of the input done and their total after each block.
pub fn correct_file(
    input: &Path,
    output: &Path,
    c: &Correction,
    force_reapply: bool,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<StreamedCorrection, GsfError> {
    let name = input.display().to_string();
    let mut failure = None;
    let mut done = None;
    let written = crate::io::write_atomic_with(output, |out| {
        let run = |out: &mut File| -> Result<(Basis, Pass, usize), GsfError> {
            if let Some(basis) = Basis::speculative(input, &name, c, force_reapply) {
                match run_passes(&basis.job(input, output, &name, progress), out) {
                    Ok((pass, reads)) => return Ok((basis, pass, reads)),
                    Err(Halt::Failed(e)) => return Err(e),
                    Err(Halt::Restart) => rewind(out).map_err(|e| write_error(output, e))?,
                }
            }
            let basis = Basis::full(input, &name, c, force_reapply)?;
            match run_passes(&basis.job(input, output, &name, progress), out) {
                Ok((pass, reads)) => Ok((basis, pass, reads + 1)),
                Err(Halt::Failed(e)) => Err(e),
                Err(Halt::Restart) => Err(GsfError::Edit {
                    file: name.clone(),
                    detail: "a pass after a full first pass asked to start again".into(),
                }),
            }
        };
        match run(out) {
            Ok(r) => {
                done = Some(r);
                Ok(())
            }
            Err(e) => {
                failure = Some(e);
                Err(std::io::Error::other("the correction failed"))
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    written.map_err(|e| write_error(output, e))?;
    let Some((basis, pass, reads)) = done else {
        return Err(GsfError::Edit { file: name, detail: "the correction wrote nothing".into() });
    };
    let mut warnings = basis.params.warnings.clone();
    warnings.extend(pass.warnings);
    pass.tally.warnings(&name, &mut warnings);
    let mut reader_warnings = basis.scan.warnings;
    reader_warnings.extend(pass.reader_warnings);
    reader_warnings.extend(fill_corrector_warning(&name, pass.fill_depth_correctors, pass.tally.pings));
    Ok(StreamedCorrection {
        pings: pass.tally.pings,
        valid_beams: pass.valid_beams,
        alpha_applied_deg: basis.plan.correction.alpha_deg,
        alpha_total_deg: basis.plan.alpha_total_deg,
        warnings,
        reader_warnings,
        reads,
    })
}

/// The correcting pass, and a second one where scale factor offsets must move; with the
/// times the file was read.
fn run_passes(job: &Job, out: &mut File) -> Result<(Pass, usize), Halt> {
    let mut first = job.pass(out, &Default::default())?;
    let Some(widened) = first.widened.take() else { return Ok((first, 1)) };
    rewind(out).map_err(|e| job.write_error(e))?;
    job.pass(out, &widened)?;
    Ok((first, 2))
}

fn write_error(output: &Path, source: std::io::Error) -> GsfError {
    GsfError::Io { file: output.display().to_string(), source }
}

/// Empties the output to write it again.
fn rewind(out: &mut File) -> std::io::Result<()> {
    out.set_len(0)?;
    out.rewind()
}
