//! The periodogram against NumPy's (fixture from scripts/fixtures_numpy.py).

use mrualign::spectrum::periodogram;

#[test]
fn periodogram_matches_numpy() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/numpy_periodogram.json");
    let fixture: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = fixture["cases"].as_array().unwrap();
    assert!(cases.len() >= 5);
    let nums =
        |v: &serde_json::Value| -> Vec<f64> { v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };
    for case in cases {
        let (x, fs) = (nums(&case["x"]), case["fs"].as_f64().unwrap());
        let (freq, power) = (nums(&case["freq_hz"]), nums(&case["power"]));
        let s = periodogram(&x, fs);
        assert_eq!(s.power.len(), power.len(), "n = {}", x.len());
        let scale = power.iter().cloned().fold(0.0, f64::max);
        for k in 0..power.len() {
            assert!((s.freq_hz[k] - freq[k]).abs() < 1e-12, "n = {} bin {k}: frequency", x.len());
            assert!(
                (s.power[k] - power[k]).abs() <= 1e-9 * scale,
                "n = {} bin {k}: {} vs {}",
                x.len(),
                s.power[k],
                power[k]
            );
        }
    }
}
