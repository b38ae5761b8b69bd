//! What the integration tests share: the real files in ../shared/data (each test that needs
//! them prints a notice and checks nothing where that folder is absent: the data are not part
//! of the repository), the command line, and libgsf through `scripts/check_gsfpy.py`.
#![allow(dead_code)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn data_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("NOTICE: {} does not exist; skipping the tests on real GSF files", d.display());
        None
    }
}

/// A file of the data folder, None (with a notice) when it is absent.
pub fn data_file(name: &str) -> Option<PathBuf> {
    let p = data_dir()?.join(name);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("NOTICE: {} does not exist; skipping", p.display());
        None
    }
}

/// Every .gsf file of the data folder, sorted.
pub fn gsf_files() -> Vec<PathBuf> {
    let Some(dir) = data_dir() else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "gsf"))
        .collect();
    v.sort();
    v
}

pub fn mrualign(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mrualign")).args(args).output().expect("run mrualign")
}

/// Runs the command, which must succeed; its stdout.
pub fn ok(args: &[&str]) -> String {
    let out = mrualign(args);
    assert!(out.status.success(), "mrualign {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// Runs the command, which must fail cleanly (exit status 1, not a panic); its stderr.
pub fn fails(args: &[&str]) -> String {
    let out = mrualign(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "mrualign {args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

pub fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// What libgsf (through gsfpy) read of the files (`scripts/check_gsfpy.py`); None, with a
/// notice, where python3 or gsfpy is missing, unless MRUALIGN_REQUIRE_GSFPY=1 says they
/// must be there. A file libgsf cannot read fails the test.
pub fn gsfpy(paths: &[&Path]) -> Option<Value> {
    python_check("check_gsfpy.py", paths, "MRUALIGN_REQUIRE_GSFPY", "gsfpy")
}

/// The JSON a reader in Python (`scripts/{script}`, which exits with 2 where `package` is
/// not installed) prints for `paths`; None, with a notice, where python3 or the package is
/// missing, unless `require_var`=1 says they must be there. A file it cannot read fails.
pub fn python_check(script: &str, paths: &[&Path], require_var: &str, package: &str) -> Option<Value> {
    let required = std::env::var(require_var).is_ok_and(|v| v == "1");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts").join(script);
    let out = match Command::new("python3").arg(&script).args(paths).output() {
        Ok(o) => o,
        Err(e) => {
            assert!(!required, "{require_var}=1 but python3 cannot be run: {e}");
            eprintln!("NOTICE: python3 cannot be run ({e}); skipping the {package} check");
            return None;
        }
    };
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(2) {
        assert!(!required, "{require_var}=1 but {package} is missing: {err}");
        eprintln!("NOTICE: {package} is not installed (pip install {package}); skipping the check");
        return None;
    }
    assert!(out.status.success(), "{package} could not read {paths:?}: {err}");
    Some(serde_json::from_slice(&out.stdout).expect("the check's JSON"))
}

/// Half a count of a field stored at `multiplier`, plus float rounding: two decodings of the
/// same stored integer, or a value and its re-encoding, agree within this.
pub fn within_resolution(a: f64, b: f64, multiplier: u32) -> bool {
    (a - b).abs() <= 0.5 / f64::from(multiplier) + 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// Every record of `b` other than those with the ids in `may_change` is byte for byte the
/// record of `a`; returns how many of the others are unchanged too.
pub fn assert_records_unchanged_except(
    a: &mrualign::io::gsf::GsfFile,
    b: &mrualign::io::gsf::GsfFile,
    may_change: &[u32],
) -> usize {
    assert_eq!(a.records.len(), b.records.len(), "{}: record count", b.name());
    let mut unchanged = 0;
    for (ra, rb) in a.records.iter().zip(&b.records) {
        if may_change.contains(&ra.record_id()) {
            unchanged += usize::from(ra.bytes == rb.bytes);
        } else {
            assert_eq!(ra.bytes, rb.bytes, "{}: record {} (id {}) changed", b.name(), ra.index, ra.record_id());
        }
    }
    unchanged
}

/// A processing parameters record holding `texts`.
pub fn parameters_record(texts: &[&str], with_checksum: bool) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(0u32.to_be_bytes());
    b.extend(0u32.to_be_bytes());
    b.extend((texts.len() as u16).to_be_bytes());
    for t in texts {
        let s = format!("{t}\0");
        b.extend((s.len() as u16).to_be_bytes());
        b.extend(s.as_bytes());
    }
    mrualign::io::gsf::frame_record(4, &b, with_checksum)
}

/// An estimate's `alpha_stderr_resampling_deg`, checked against the two it was made of
/// (estimate/interval.rs): the jackknife itself where it was kept, at least the bootstrap
/// then; otherwise the two variances pooled, which lies between them.
pub fn resampling_stderr(e: &Value) -> f64 {
    let r = e["alpha_stderr_resampling_deg"].as_f64().unwrap();
    let (b, j) = (e["alpha_stderr_bootstrap_deg"].as_f64().unwrap(), e["alpha_stderr_segments_deg"].as_f64().unwrap());
    let kept_jackknife = r == j && j >= b;
    assert!(kept_jackknife || (r >= b.min(j) && r <= b.max(j)), "{r} from bootstrap {b} and segments {j}");
    r
}
