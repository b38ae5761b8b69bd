//! Partial statistics of a survey, in a file: the map step of spreading a survey over many
//! machines. `estimate LINES --partial OUT.stats` writes the partials of its lines;
//! `merge A.stats B.stats …` combines any number of them into the estimate one run over all
//! the lines would give (the same code combines them: engine sums add exactly).
//!
//! The file is JSON: `{"format": "mrualign-partial", "version": 1, "config": {…},
//! "lines": [LinePartial, …]}`. `config` holds every setting that changes the sums or their
//! combination (candidate range, wavelet and level, lever arm, bootstrap, seed, significance);
//! merging files written with different settings is an error that names the setting.
//! Numbers are written in full precision, so a merge is exact.

use crate::estimate::{EstimateConfig, EstimateError, LinePartial, PartialSource};
use crate::wavelet::Wavelet;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const FORMAT: &str = "mrualign-partial";
pub const VERSION: u32 = 1;

/// The settings a partial was computed with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartialConfig {
    pub alpha_range_deg: [f64; 3],
    pub lever_arm_m: Option<[f64; 3]>,
    pub wavelet: String,
    pub level: Option<usize>,
    pub min_coverage: f64,
    pub max_iterations: usize,
    pub tolerance_deg: f64,
    pub bootstrap_replicates: usize,
    pub seed: u64,
    pub significance_z: f64,
}

impl PartialConfig {
    pub fn of(c: &EstimateConfig) -> Self {
        Self {
            alpha_range_deg: [c.alpha_min_deg, c.alpha_max_deg, c.alpha_step_deg],
            lever_arm_m: c.lever_arm_m,
            wavelet: c.wavelet.name().to_string(),
            level: c.level,
            min_coverage: c.min_coverage,
            max_iterations: c.max_iterations,
            tolerance_deg: c.tolerance_deg,
            bootstrap_replicates: c.bootstrap_replicates,
            seed: c.seed,
            significance_z: c.significance_z,
        }
    }

    pub fn to_config(&self) -> Result<EstimateConfig, String> {
        let [min, max, step] = self.alpha_range_deg;
        Ok(EstimateConfig {
            alpha_min_deg: min,
            alpha_max_deg: max,
            alpha_step_deg: step,
            lever_arm_m: self.lever_arm_m,
            wavelet: Wavelet::from_name(&self.wavelet).ok_or_else(|| format!("unknown wavelet `{}`", self.wavelet))?,
            level: self.level,
            min_coverage: self.min_coverage,
            max_iterations: self.max_iterations,
            tolerance_deg: self.tolerance_deg,
            bootstrap_replicates: self.bootstrap_replicates,
            seed: self.seed,
            significance_z: self.significance_z,
            metric: crate::estimate::Metric::Ls,
            ..EstimateConfig::default()
        })
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PartialFile {
    pub format: String,
    pub version: u32,
    pub config: PartialConfig,
    pub lines: Vec<LinePartial>,
}

pub fn write(path: &Path, cfg: &EstimateConfig, lines: &[LinePartial]) -> anyhow::Result<()> {
    write_from(path, cfg, &|visit: &mut dyn FnMut(&LinePartial)| {
        lines.iter().for_each(&mut *visit);
        Ok(())
    })
}

/// [`write`] of partials from a source, one line's in memory at a time.
pub fn write_from(path: &Path, cfg: &EstimateConfig, source: PartialSource) -> anyhow::Result<()> {
    use std::io::Write;
    let head = serde_json::json!({ "format": FORMAT, "version": VERSION, "config": PartialConfig::of(cfg) });
    let head = serde_json::to_string(&head)?;
    crate::io::write_atomic_with(path, |f| {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        // The head object without its closing brace, then the lines one by one.
        w.write_all(&head.as_bytes()[..head.len() - 1])?;
        w.write_all(b",\"lines\":[")?;
        let mut first = true;
        let mut failed = None;
        source(&mut |p: &LinePartial| {
            if failed.is_some() {
                return;
            }
            let r = (if first { Ok(()) } else { w.write_all(b",") })
                .and_then(|()| serde_json::to_writer(&mut w, p).map_err(std::io::Error::other));
            first = false;
            if let Err(e) = r {
                failed = Some(e);
            }
        })
        .map_err(std::io::Error::other)?;
        if let Some(e) = failed {
            return Err(e);
        }
        w.write_all(b"]}")?;
        w.flush()
    })
    .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", path.display()))
}

/// Line partials kept on disk between the passes of a survey's estimate (an anonymous
/// temporary file, gone when dropped), so that memory holds one line's at a time. Binary
/// (bincode): written and read back at memory speed, and only ever by this process.
pub struct Spill {
    file: std::fs::File,
    /// Partials in the file.
    lines: usize,
    /// The last partial pushed, kept in memory: a survey of one line is never written out
    /// and read back (twice, by the combination: 0.1 s for a 9.5 M-beam line), and memory
    /// holds one partial more at most, as while it was computed.
    last: Option<LinePartial>,
}

impl Spill {
    pub fn new() -> anyhow::Result<Spill> {
        let file = tempfile::tempfile().map_err(|e| anyhow::anyhow!("cannot create a temporary file: {e}"))?;
        Ok(Spill { file, lines: 0, last: None })
    }

    pub fn push(&mut self, p: LinePartial) -> anyhow::Result<()> {
        use std::io::{Seek, SeekFrom, Write};
        let Some(before) = self.last.replace(p) else { return Ok(()) };
        let mut f = &self.file;
        f.seek(SeekFrom::End(0))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        bincode::serialize_into(&mut w, &before).map_err(|e| anyhow::anyhow!("temporary file: {e}"))?;
        w.flush()?;
        self.lines += 1;
        Ok(())
    }

    /// Every partial pushed, in order ([`PartialSource`]).
    pub fn visit(&self, visit: &mut dyn FnMut(&LinePartial)) -> Result<(), EstimateError> {
        use std::io::{Seek, SeekFrom};
        let fail = |e: String| EstimateError::Source(format!("the temporary file of line partials: {e}"));
        let mut f = &self.file;
        f.seek(SeekFrom::Start(0)).map_err(|e| fail(e.to_string()))?;
        let mut r = std::io::BufReader::with_capacity(1 << 20, f);
        for _ in 0..self.lines {
            let p: LinePartial = bincode::deserialize_from(&mut r).map_err(|e| fail(e.to_string()))?;
            visit(&p);
        }
        if let Some(p) = &self.last {
            visit(p);
        }
        Ok(())
    }
}

pub fn read(path: &Path) -> anyhow::Result<PartialFile> {
    let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
    let head: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: not a partial (not JSON: {e})", path.display()))?;
    if head.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
        anyhow::bail!("{}: not a {FORMAT} file", path.display());
    }
    match head.get("version").and_then(|v| v.as_u64()) {
        Some(v) if v == VERSION as u64 => {}
        Some(v) => anyhow::bail!("{}: partial version {v}, this build reads version {VERSION}", path.display()),
        None => anyhow::bail!(
            "{}: `version` is {}, not a whole number (this build reads version {VERSION})",
            path.display(),
            crate::io::shorten(&head.get("version").map_or("missing".to_string(), |v| v.to_string()))
        ),
    }
    let file: PartialFile = serde_json::from_value(head).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    file.check().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(file)
}

impl PartialConfig {
    /// Every setting within what an estimate takes from the command line: a file is input.
    pub fn check(&self) -> Result<(), String> {
        let [min, max, step] = self.alpha_range_deg;
        if !(step > 0.0 && max > min && min >= -45.0 && max <= 45.0 && (max - min) / step <= 1e6) {
            return Err(format!(
                "config: alpha_range_deg {:?} is not MIN < MAX within ±45° with at most 10⁶ candidates",
                self.alpha_range_deg
            ));
        }
        let checks: [(&str, bool); 6] = [
            ("level (1 to 20)", self.level.is_none_or(|l| (1..=20).contains(&l))),
            ("min_coverage (above 0, at most 1)", self.min_coverage > 0.0 && self.min_coverage <= 1.0),
            ("max_iterations (1 to 100)", (1..=100).contains(&self.max_iterations)),
            ("tolerance_deg (above 0)", self.tolerance_deg > 0.0 && self.tolerance_deg.is_finite()),
            ("bootstrap_replicates (10 to 100000)", (10..=100_000).contains(&self.bootstrap_replicates)),
            ("significance_z (above 0)", self.significance_z > 0.0 && self.significance_z.is_finite()),
        ];
        if let Some((name, _)) = checks.iter().find(|(_, ok)| !ok) {
            return Err(format!("config: {name} does not hold"));
        }
        if let Some(l) = self.lever_arm_m.filter(|l| !l.iter().all(|v| v.is_finite())) {
            return Err(format!("config: lever_arm_m {l:?} is not finite"));
        }
        Ok(())
    }

    /// The first setting in which `other` differs, named, with both values.
    pub fn difference(&self, other: &PartialConfig) -> Option<String> {
        let (a, b) = (serde_json::to_value(self).ok()?, serde_json::to_value(other).ok()?);
        let (a, b) = (a.as_object()?, b.as_object()?);
        a.iter().find(|(k, v)| b.get(*k) != Some(v)).map(|(k, v)| {
            let theirs = b.get(k).unwrap_or(&serde_json::Value::Null).to_string();
            let (k, v, theirs) =
                (crate::io::shorten(k), crate::io::shorten(&v.to_string()), crate::io::shorten(&theirs));
            format!("{k}: {v} against {theirs}")
        })
    }
}

impl PartialFile {
    /// The settings, and every line's arrays of the length its ping count says, before any of
    /// it is used: a partial file is input, and a short array would be read past its end.
    pub fn check(&self) -> Result<(), String> {
        self.config.check()?;
        for (i, l) in self.lines.iter().enumerate() {
            l.check_shape().map_err(|e| format!("line {i} ({}): {e}", crate::io::shorten(&l.name)))?;
        }
        Ok(())
    }
}

/// The lines of several partial files, checked to share one configuration.
pub fn gather(files: &[PartialFile], names: &[String]) -> Result<(EstimateConfig, Vec<LinePartial>), String> {
    let first = files.first().ok_or("no partial files")?;
    for (f, name) in files.iter().zip(names).skip(1) {
        if f.config != first.config {
            let which = f.config.difference(&first.config).unwrap_or_default();
            return Err(format!("{name}: computed with other settings than {} ({which})", names[0]));
        }
    }
    let lines = files.iter().flat_map(|f| f.lines.iter().cloned()).collect();
    Ok((first.config.to_config()?, lines))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{line_partial, EstimateConfig};
    use crate::sim::{simulate, SimConfig};

    #[test]
    fn a_spill_gives_back_every_partial_in_order_as_often_as_asked() {
        let cfg = EstimateConfig::default();
        let partial = |seed: u64| {
            let mut line = simulate(&SimConfig { pings: 600, seed, ..Default::default() }).recorded;
            line.name = format!("line {seed}");
            line_partial(&line, &cfg, &crate::engine::moments::MomentsEngine, &|_, _, _| {}).unwrap()
        };
        for count in [1u64, 3] {
            let mut spill = Spill::new().unwrap();
            let pushed: Vec<LinePartial> = (1..=count).map(partial).collect();
            for p in &pushed {
                spill.push(p.clone()).unwrap();
            }
            for _ in 0..2 {
                let mut seen = Vec::new();
                spill.visit(&mut |p| seen.push(p.clone())).unwrap();
                assert_eq!(seen.len(), pushed.len());
                for (a, b) in seen.iter().zip(&pushed) {
                    assert_eq!(a.name, b.name);
                    assert_eq!(serde_json::to_string(a).unwrap(), serde_json::to_string(b).unwrap());
                }
            }
        }
    }
}
