//! The command line as scripts use it: names, JSON fields, exit codes and error messages.

use crate::common::{json, mrualign, ok, s};

#[test]
fn simulate_estimate_correct_diff() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    ok(&[
        "simulate",
        "--out",
        &p("line.csv"),
        "--truth",
        &p("truth.csv"),
        "--pings",
        "800",
        "--alpha-deg",
        "-1.5",
        "--seed",
        "3",
    ]);
    let text = ok(&["estimate", &p("line.csv"), "--json", &p("e.json"), "--bootstrap", "100"]);
    assert!(text.contains("α ="), "{text}");
    let e = json(&dir.path().join("e.json"));
    for key in [
        "alpha_deg",
        "alpha_stderr_deg",
        "misalignment_significant",
        "diagnosis",
        "slope_pitch_before",
        "slope_pitch_after",
        "slope_roll_before",
        "slope_roll_after",
        "residual_period_s",
        "roll_period_s",
        "pitch_period_s",
        "wavelet_levels",
        "iterations",
        "candidates",
        "beams_used",
        "backend",
        "elapsed_s",
    ] {
        assert!(e.get(key).is_some(), "estimate JSON lacks `{key}`");
    }
    let alpha = e["alpha_deg"].as_f64().unwrap();
    assert!((alpha + 1.5).abs() < 0.05, "α̂ = {alpha}");
    assert_eq!(e["diagnosis"], "misalignment");
    assert_eq!(e["candidates"], 1001);
    assert!(e["backend"].as_str().unwrap().starts_with("cpu"));

    ok(&["correct", &p("line.csv"), "--alpha-deg", &alpha.to_string(), "--out", &p("fixed.csv")]);
    ok(&["diff", &p("line.csv"), &p("truth.csv"), "--json", &p("before.json")]);
    ok(&["diff", &p("fixed.csv"), &p("truth.csv"), "--json", &p("after.json")]);
    let (before, after) = (json(&dir.path().join("before.json")), json(&dir.path().join("after.json")));
    for key in ["beams_compared", "rms_m", "max_abs_m", "rms_pct_depth"] {
        assert!(after.get(key).is_some(), "diff JSON lacks `{key}`");
    }
    assert!(after["rms_m"].as_f64().unwrap() < 0.1 * before["rms_m"].as_f64().unwrap(), "{before} → {after}");
    assert_eq!(before["beams_compared"], after["beams_compared"]);
}

#[test]
fn a_narrower_candidate_range_and_a_level_override() {
    let dir = tempfile::tempdir().unwrap();
    let line = dir.path().join("l.csv");
    let l = line.to_str().unwrap();
    ok(&["simulate", "--out", l, "--pings", "600", "--alpha-deg", "0.8", "--terrain", "flat"]);
    let j = dir.path().join("e.json");
    ok(&[
        "estimate",
        l,
        "--alpha-range",
        "-2:2:0.05",
        "--level",
        "4",
        "--json",
        j.to_str().unwrap(),
        "--bootstrap",
        "50",
    ]);
    let e = json(&j);
    assert_eq!(e["candidates"], 81);
    assert_eq!(e["wavelet_levels"], 4);
    assert!((e["alpha_deg"].as_f64().unwrap() - 0.8).abs() < 0.05);
    // No crossing in a range that excludes α.
    let out = mrualign(&["estimate", l, "--alpha-range", "2:4:0.1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("widen --alpha-range"));
}

#[test]
fn bench_writes_a_list_of_rows() {
    let dir = tempfile::tempdir().unwrap();
    let j = dir.path().join("b.json");
    ok(&[
        "bench",
        "--backend",
        "cpu",
        "--pings",
        "50",
        "--beams",
        "16",
        "--candidates",
        "11",
        "--repeat",
        "1",
        "--json",
        j.to_str().unwrap(),
    ]);
    let rows = json(&j);
    let row = &rows.as_array().unwrap()[0];
    assert!(row["beam_candidate_evals_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(row["pings"], 50);
    assert_eq!(row["beams"], 16);
    assert_eq!(row["candidates"], 11);
    assert!(row["backend"].as_str().unwrap().starts_with("cpu"));
}

#[test]
fn bad_input_is_a_clear_error_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.csv");
    let out = mrualign(&["estimate", missing.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.csv"));

    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "ping,time_s,roll_deg,pitch_deg,heave_m,across_m,depth_m\n0,0,1,2,0,-5,oops\n").unwrap();
    let fixed = dir.path().join("fixed.csv");
    let out = mrualign(&["correct", bad.to_str().unwrap(), "--alpha-deg", "1", "--out", fixed.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("bad.csv") && err.contains("line 2") && err.contains("depth_m"), "{err}");
    assert!(!fixed.exists(), "a failed correction left an output file");

    let out = mrualign(&["simulate", "--out", dir.path().join("x.csv").to_str().unwrap(), "--lever", "1,2"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("three numbers"));
}

#[test]
fn demo_runs_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let text = ok(&["demo", "--out", dir.path().to_str().unwrap()]);
    assert!(text.contains("estimated"), "{text}");
    for f in ["recorded.csv", "truth.csv", "corrected.csv", "estimate.json"] {
        assert!(dir.path().join(f).exists(), "demo did not write {f}");
    }
    let e = json(&dir.path().join("estimate.json"));
    assert!((e["alpha_deg"].as_f64().unwrap() - 2.0).abs() <= 0.02);
}

#[test]
fn the_joint_models_engine_grid_runs_only_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let line = dir.path().join("l.csv");
    ok(&["simulate", "--out", s(&line), "--alpha-deg", "1.5", "--roll-scale", "0.02", "--pings", "600"]);
    let j = dir.path().join("j.json");
    let said = ok(&["estimate", s(&line), "--joint", "--json", s(&j), "--bootstrap", "50"]);
    let grid = &json(&j)["grid"];
    assert!(grid["minimum"].is_array() && grid["engine"].is_null(), "{grid}");
    assert!(said.contains("refinement grid") && !said.contains("least variance"), "{said}");
    let said = ok(&[
        "estimate",
        s(&line),
        "--joint",
        "--engine-grid",
        "--backend",
        "cpu",
        "--json",
        s(&j),
        "--bootstrap",
        "50",
    ]);
    let grid = &json(&j)["grid"];
    assert!(grid["engine"].as_str().is_some_and(|e| e.starts_with("cpu")), "{grid}");
    assert!(grid["engine_minimum"][0].is_number(), "{grid}");
    assert!(said.contains("least variance at α"), "{said}");
}
