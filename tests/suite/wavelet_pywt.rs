//! Checks `mrualign::wavelet` against PyWavelets: `tests/fixtures/pywt.json`, written
//! by `scripts/fixtures_pywt.py` (pywt.wavedec / pywt.waverec, mode='symmetric').
//! Tolerance: 1e-10 absolute, scaled by max |x| of the case's input.

use mrualign::wavelet::{approximation, max_level, wavedec, waverec, Wavelet};
use serde_json::Value;

const TOLERANCE: f64 = 1e-10;

fn load() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/pywt.json");
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {path}: {e} (run scripts/fixtures_pywt.py)"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("cannot parse {path}: {e}"))
}

fn floats(v: &Value, what: &str) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: not an array"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("{what}: not a number: {x}")))
        .collect()
}

/// Compares two series; on failure says which case, which array and the first index
/// that differs.
fn check(case: &str, what: &str, got: &[f64], expected: &[f64], tol: f64) -> Result<(), String> {
    if got.len() != expected.len() {
        return Err(format!("{case}: {what}: length {} but pywt has {}", got.len(), expected.len()));
    }
    match got.iter().zip(expected).position(|(g, e)| {
        let diff = (g - e).abs();
        diff.is_nan() || diff > tol
    }) {
        Some(i) => Err(format!(
            "{case}: {what}: first difference at index {i}: got {}, pywt {} (|diff| {:e} > {:e})",
            got[i],
            expected[i],
            (got[i] - expected[i]).abs(),
            tol
        )),
        None => Ok(()),
    }
}

#[test]
fn matches_pywt_fixtures() {
    let doc = load();
    assert_eq!(doc["mode"], "symmetric");
    let version = doc["pywt_version"].as_str().expect("pywt_version");
    let inputs = doc["inputs"].as_object().expect("inputs");
    let cases = doc["cases"].as_array().expect("cases");
    assert!(cases.len() > 100, "only {} cases", cases.len());

    let mut failures = Vec::new();
    let mut over_max_level = 0;
    for case in cases {
        let name = case["name"].as_str().expect("name");
        let wname = case["wavelet"].as_str().expect("wavelet");
        let wavelet = Wavelet::from_name(wname).unwrap_or_else(|| panic!("{name}: unknown wavelet {wname}"));
        let level = case["level"].as_u64().expect("level") as usize;
        let input = case["input"].as_str().expect("input");
        let x = floats(&inputs[input], input);
        assert_eq!(x.len() as u64, case["n"].as_u64().expect("n"), "{name}: n");
        assert_eq!(
            max_level(x.len(), wavelet) as u64,
            case["max_level"].as_u64().expect("max_level"),
            "{name}: max_level"
        );
        if level > max_level(x.len(), wavelet) {
            over_max_level += 1;
        }
        let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1.0);
        let tol = TOLERANCE * scale;

        let expected_coeffs: Vec<Vec<f64>> =
            case["wavedec"].as_array().expect("wavedec").iter().map(|c| floats(c, "wavedec")).collect();
        let coeffs = wavedec(&x, wavelet, level);
        if coeffs.len() != expected_coeffs.len() {
            failures.push(format!("{name}: wavedec gave {} arrays, pywt {}", coeffs.len(), expected_coeffs.len()));
            continue;
        }
        for (k, (got, expected)) in coeffs.iter().zip(&expected_coeffs).enumerate() {
            let what = if k == 0 { format!("wavedec cA{level}") } else { format!("wavedec cD{}", level + 1 - k) };
            if let Err(e) = check(name, &what, got, expected, tol) {
                failures.push(e);
            }
        }

        // waverec of pywt's own coefficients, so a wavedec failure does not hide it.
        let rec = waverec(&expected_coeffs, wavelet);
        let expected_rec = floats(&case["waverec"], "waverec");
        if let Err(e) = check(name, "waverec", &rec, &expected_rec, tol) {
            failures.push(e);
        }

        let approx = approximation(&x, wavelet, level);
        let expected_approx = floats(&case["approximation"], "approximation");
        if let Err(e) = check(name, "approximation", &approx, &expected_approx, tol) {
            failures.push(e);
        }
    }
    assert!(over_max_level > 0, "the fixtures should include levels above max_level");
    assert!(
        failures.is_empty(),
        "{} mismatches against pywt {version} ({} cases):\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}
