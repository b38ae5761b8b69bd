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
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const FORMAT: &str = "mrualign-partial";
pub const VERSION: u32 = 1;

/// Why partials cannot be written, read or merged. Every error of a file names it.
#[derive(Debug, thiserror::Error)]
pub enum PartialError {
    #[error("{path}: cannot write: {source}")]
    Write {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot create a temporary file: {0}")]
    TempFile(#[source] std::io::Error),
    /// Writing to the temporary file of a [`Spill`] failed.
    #[error("the temporary file of line partials: {0}")]
    Spill(#[source] bincode::Error),
    #[error("{path}: cannot read: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a partial (not JSON: {source})")]
    NotJson {
        path: String,
        #[source]
        source: serde_json::Error,
    },
    /// JSON whose `format` is not [`FORMAT`].
    #[error("{path}: not a {} file", FORMAT)]
    NotPartial { path: String },
    #[error("{path}: partial version {version}, this build reads version {}", VERSION)]
    Version { path: String, version: u64 },
    /// `version` (as written in the file, shortened) is missing or not a whole number.
    #[error("{path}: `version` is {version}, not a whole number (this build reads version {})", VERSION)]
    VersionNotWhole { path: String, version: String },
    /// The JSON does not have the fields of a partial, or of their types.
    #[error("{path}: {source}")]
    Malformed {
        path: String,
        #[source]
        source: serde_json::Error,
    },
    /// The fields are there, but what they hold cannot be used.
    #[error("{path}: {source}")]
    Content {
        path: String,
        #[source]
        source: ContentError,
    },
    #[error("no partial files")]
    NoFiles,
    /// `file` was computed with other settings than `first`: `difference` names the first
    /// setting that differs, with both values.
    #[error("{file}: computed with other settings than {first} ({difference})")]
    OtherSettings { file: String, first: String, difference: String },
}

/// What a partial holds that cannot be used: a setting out of what an estimate takes, a
/// line's arrays.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContentError {
    #[error(transparent)]
    Setting(#[from] crate::estimate::SettingError),
    /// Line `index` (0-based in the file; `name` shortened) fails its check.
    #[error("line {index} ({name}): {source}")]
    Line {
        index: usize,
        name: String,
        #[source]
        source: crate::estimate::PartialShapeError,
    },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PartialFile {
    pub format: String,
    pub version: u32,
    /// The settings the lines were reduced with.
    pub config: EstimateConfig,
    pub lines: Vec<LinePartial>,
}

pub fn write(path: &Path, cfg: &EstimateConfig, lines: &[LinePartial]) -> Result<(), PartialError> {
    write_from(path, cfg, &|visit: &mut dyn FnMut(&LinePartial)| {
        lines.iter().for_each(&mut *visit);
        Ok(())
    })
}

/// [`write`] of partials from a source, one line's in memory at a time.
pub fn write_from(path: &Path, cfg: &EstimateConfig, source: PartialSource) -> Result<(), PartialError> {
    use std::io::Write;
    let failed = |source| PartialError::Write { path: path.display().to_string(), source };
    let head = serde_json::json!({ "format": FORMAT, "version": VERSION, "config": cfg });
    let head = serde_json::to_string(&head).map_err(|e| failed(e.into()))?;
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
    .map_err(failed)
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
    pub fn new() -> Result<Spill, PartialError> {
        let file = tempfile::tempfile().map_err(PartialError::TempFile)?;
        Ok(Spill { file, lines: 0, last: None })
    }

    pub fn push(&mut self, p: LinePartial) -> Result<(), PartialError> {
        use std::io::{Seek, SeekFrom, Write};
        let Some(before) = self.last.replace(p) else { return Ok(()) };
        let io = |e: std::io::Error| PartialError::Spill(e.into());
        let mut f = &self.file;
        f.seek(SeekFrom::End(0)).map_err(io)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        bincode::serialize_into(&mut w, &before).map_err(PartialError::Spill)?;
        w.flush().map_err(io)?;
        self.lines += 1;
        Ok(())
    }

    /// Whether no partial was pushed.
    pub fn is_empty(&self) -> bool {
        self.lines == 0 && self.last.is_none()
    }

    /// Every partial pushed, in order ([`PartialSource`]).
    pub fn visit(&self, visit: &mut dyn FnMut(&LinePartial)) -> Result<(), EstimateError> {
        use std::io::{Seek, SeekFrom};
        let fail = EstimateError::Spill;
        let mut f = &self.file;
        f.seek(SeekFrom::Start(0)).map_err(|e| fail(e.into()))?;
        let mut r = std::io::BufReader::with_capacity(1 << 20, f);
        for _ in 0..self.lines {
            let p: LinePartial = bincode::deserialize_from(&mut r).map_err(fail)?;
            visit(&p);
        }
        if let Some(p) = &self.last {
            visit(p);
        }
        Ok(())
    }
}

pub fn read(path: &Path) -> Result<PartialFile, PartialError> {
    let path_text = || path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| PartialError::Read { path: path_text(), source })?;
    let head: serde_json::Value =
        serde_json::from_str(&text).map_err(|source| PartialError::NotJson { path: path_text(), source })?;
    if head.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
        return Err(PartialError::NotPartial { path: path_text() });
    }
    match head.get("version").and_then(|v| v.as_u64()) {
        Some(v) if v == VERSION as u64 => {}
        Some(version) => return Err(PartialError::Version { path: path_text(), version }),
        None => {
            let version = head.get("version").map_or("missing".to_string(), |v| v.to_string());
            return Err(PartialError::VersionNotWhole { path: path_text(), version: crate::io::shorten(&version) });
        }
    }
    let file: PartialFile =
        serde_json::from_value(head).map_err(|source| PartialError::Malformed { path: path_text(), source })?;
    file.check().map_err(|source| PartialError::Content { path: path_text(), source })?;
    Ok(file)
}

impl PartialFile {
    /// The settings, and every line's arrays of the length its ping count says, before any of
    /// it is used: a partial file is input, and a short array would be read past its end.
    pub fn check(&self) -> Result<(), ContentError> {
        self.config.check()?;
        for (index, l) in self.lines.iter().enumerate() {
            l.check_shape().map_err(|source| ContentError::Line {
                index,
                name: crate::io::shorten(&l.name),
                source,
            })?;
        }
        Ok(())
    }
}

/// The lines of several partial files (`names`: their names, in the same order), checked to
/// share one configuration.
pub fn gather(files: &[PartialFile], names: &[String]) -> Result<(EstimateConfig, Vec<LinePartial>), PartialError> {
    let first = files.first().ok_or(PartialError::NoFiles)?;
    let first_name = || names.first().cloned().unwrap_or_default();
    for (f, name) in files.iter().zip(names).skip(1) {
        if f.config != first.config {
            let difference = f.config.difference(&first.config).unwrap_or_default();
            return Err(PartialError::OtherSettings { file: name.clone(), first: first_name(), difference });
        }
    }
    let cfg = EstimateConfig { metric: crate::estimate::Metric::Ls, ..first.config.clone() };
    let lines = files.iter().flat_map(|f| f.lines.iter().cloned()).collect();
    Ok((cfg, lines))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{line_partial, EstimateConfig};
    use crate::sim::{simulate, SimConfig};

    /// A setting out of range is named with its rule, in the words the messages always used.
    #[test]
    fn a_bad_setting_is_named_with_its_rule() {
        let good = EstimateConfig::default();
        assert_eq!(good.check(), Ok(()));
        let bad = EstimateConfig { max_iterations: 0, ..good.clone() };
        let e = bad.check().unwrap_err();
        assert_eq!(e, crate::estimate::SettingError::Setting { setting: "max_iterations", rule: "1 to 100" });
        assert_eq!(e.to_string(), "config: max_iterations (1 to 100) does not hold");
        // The config as a partial writes it, and back; an unknown wavelet is named.
        let mut v = serde_json::to_value(&good).unwrap();
        assert_eq!(v["alpha_range_deg"], serde_json::json!([-5.0, 5.0, 0.01]));
        assert_eq!(v["wavelet"], "db4");
        assert!(v.get("metric").is_none() && v.get("window_beams").is_none(), "{v}");
        assert_eq!(serde_json::from_value::<EstimateConfig>(v.clone()).unwrap(), good);
        v["wavelet"] = "haar2".into();
        let e = serde_json::from_value::<EstimateConfig>(v).unwrap_err();
        assert!(e.to_string().contains("unknown wavelet `haar2`"), "{e}");
    }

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
