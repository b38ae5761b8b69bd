//! Surveys of several GSF lines: one pooled α from a folder, each line's own α beside it,
//! every line corrected into another folder; and the simulator replaying real ship motion.

use crate::common::*;
use mrualign::io::gsf;

#[test]
fn several_simulated_gsf_lines_give_one_pooled_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let lines = dir.path().join("lines");
    std::fs::create_dir(&lines).unwrap();
    let alpha = 1.5;
    for seed in 1..=3 {
        let out = lines.join(format!("line{seed}.gsf"));
        ok(&["simulate", "--out", s(&out), "--alpha-deg", "1.5", "--pings", "1200", "--seed", &seed.to_string()]);
    }
    let e_path = dir.path().join("e.json");
    let text = ok(&["estimate", s(&lines), "--json", s(&e_path), "--bootstrap", "200"]);
    println!("{text}");
    let e = json(&e_path);
    let pooled = e["alpha_deg"].as_f64().unwrap();
    let pooled_se = e["alpha_stderr_deg"].as_f64().unwrap();
    println!("pooled α̂ = {pooled:.4}° ± {pooled_se:.4}° (true {alpha}°)");
    assert!((pooled - alpha).abs() <= 0.02, "{pooled}");
    assert_eq!(e["pings"], 3600);
    // Before the lines' disagreement is counted, the survey's error is its bootstrap's and its
    // segments' made one, times its coherence factor (at least 1); the Birge ratio then
    // scales it where above 1.
    let factor = e["alpha_stderr_coherence_factor"].as_f64().unwrap();
    assert!(factor >= 1.0, "{factor}");
    let own_se = factor * resampling_stderr(&e);
    let between = &e["between_lines"];
    let (chi2, birge) = (between["chi2"].as_f64().unwrap(), between["birge_ratio"].as_f64().unwrap());
    assert_eq!(between["dof"], 2);
    assert!((birge - (chi2 / 2.0).sqrt()).abs() < 1e-12, "{between}");
    assert!((pooled_se - own_se * birge.max(1.0)).abs() < 1e-15, "{pooled_se} {own_se} {birge}");
    let per_line = e["lines"].as_array().unwrap();
    assert_eq!(per_line.len(), 3);
    for (k, l) in per_line.iter().enumerate() {
        let (a, se) = (l["alpha_deg"].as_f64().unwrap(), l["alpha_stderr_deg"].as_f64().unwrap());
        assert!(l["file"].as_str().unwrap().ends_with(&format!("line{}.gsf", k + 1)), "{l}");
        assert_eq!(l["pings"], 1200);
        println!("  {}: α̂ = {a:.4}° ± {se:.4}°", l["file"]);
        assert!((a - pooled).abs() <= 3.0 * se && (a - alpha).abs() <= 0.05, "{l}");
        assert!(se >= own_se, "a line alone cannot know α better than the survey");
        assert_eq!(l["identifiable"], true, "{l}");
    }
    let files: Vec<std::path::PathBuf> = (1..=3).map(|k| lines.join(format!("line{k}.gsf"))).collect();
    let refs: Vec<&std::path::Path> = files.iter().map(|p| p.as_path()).collect();
    if let Some(r) = gsfpy(&refs) {
        for f in r["files"].as_array().unwrap() {
            assert_eq!(f["records"]["2"], 1200);
            assert_eq!(f["parameters"]["APPLIED_TRANSDUCER_OFFSET"], "+06.00,-03.00,+04.00");
        }
    }

    // Every line corrected into another folder; the survey then shows no misalignment.
    let fixed = dir.path().join("fixed");
    let text = ok(&["correct", s(&lines), "--alpha-deg", &pooled.to_string(), "--out", s(&fixed)]);
    assert_eq!(text.lines().filter(|l| l.starts_with("corrected")).count(), 3, "{text}");
    for k in 1..=3 {
        let f = gsf::read(&fixed.join(format!("line{k}.gsf"))).unwrap();
        assert_eq!(
            f.parameter("APPLIED_MRU_HEADING"),
            Some(gsf::format_angle_param((pooled * 100.0).round() / 100.0).as_str())
        );
    }
    let e2 = dir.path().join("e2.json");
    ok(&["estimate", s(&fixed), "--json", s(&e2), "--bootstrap", "100"]);
    let after = json(&e2)["alpha_deg"].as_f64().unwrap();
    println!("after correcting the survey: α̂ = {after:.4}°");
    assert!(after.abs() <= 0.03, "{after}");
}

#[test]
fn the_simulator_replays_a_recorded_attitude() {
    let Some(em302) = data_file("EM302_0059.gsf") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    ok(&[
        "simulate",
        "--attitude-from",
        s(&em302),
        "--out",
        s(&p("replay.gsf")),
        "--truth",
        s(&p("truth.csv")),
        "--pings",
        "1400",
        "--alpha-deg",
        "-2",
    ]);
    // The truth line's attitude is the record's, from its first sample on.
    let f = gsf::read(&em302).unwrap();
    let series = gsf::attitude_series(&f).unwrap();
    let truth = mrualign::io::text::read_line(&p("truth.csv")).unwrap();
    for i in [0usize, 1, 700, 1399] {
        let (r, pt, h) = series.at(0.5 * i as f64);
        assert!((truth.pings.roll[i] - r).abs() < 1e-7 && (truth.pings.pitch[i] - pt).abs() < 1e-7);
        assert!((truth.pings.heave_m[i] - h).abs() < 1e-4);
    }
    let first = f.attitude_samples().next().unwrap();
    assert!((truth.pings.roll[0].to_degrees() - first.roll).abs() < 1e-5);
    assert!((truth.pings.heave_m[0] + first.heave).abs() < 1e-4);
    ok(&["estimate", s(&p("replay.gsf")), "--json", s(&p("e.json")), "--bootstrap", "100"]);
    let e = json(&p("e.json"));
    let a = e["alpha_deg"].as_f64().unwrap();
    println!("replayed EM302 motion, α = -2°: α̂ = {a:.4}° ± {:.4}°", e["alpha_stderr_deg"]);
    assert!((a + 2.0).abs() < 0.03, "{a}");
    // A line longer than the record is refused, saying why.
    let err = fails(&["simulate", "--attitude-from", s(&em302), "--out", s(&p("long.gsf"))]);
    assert!(err.contains("lasts 736.9 s") && err.contains("2400 pings"), "{err}");
    assert!(!p("long.gsf").exists());
}
