//! Numbers a hydrographer can sign: one impossible value does not move α by its error bar,
//! a line that cannot tell says so (and `correct --from` will not apply it), a joint fit stays
//! inside its bounds, the same line given twice counts once, and a corrected line's
//! diagnosis is `none`.

use crate::common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A simulated text line of `pings` pings (α = 1.5°, sand waves), in `dir`.
fn simulated(dir: &Path, name: &str, pings: usize) -> PathBuf {
    let out = dir.join(name);
    ok(&["simulate", "--out", s(&out), "--alpha-deg", "1.5", "--pings", &pings.to_string(), "--seed", "3"]);
    out
}

/// The text line at `from` written to `to` with `edit` applied to the cells of every row
/// (the header's column names given), rows filtered by `keep`.
fn edited(
    from: &Path,
    to: &Path,
    mut edit: impl FnMut(&[&str], &mut Vec<String>),
    keep: impl Fn(&[String], &[&str]) -> bool,
) {
    let text = std::fs::read_to_string(from).unwrap();
    let mut out = String::new();
    let mut header: Option<Vec<String>> = None;
    for row in text.lines() {
        if row.starts_with('#') {
            out += row;
            out += "\n";
            continue;
        }
        match &header {
            None => {
                header = Some(row.split(',').map(String::from).collect());
                out += row;
            }
            Some(h) => {
                let names: Vec<&str> = h.iter().map(String::as_str).collect();
                let mut cells: Vec<String> = row.split(',').map(String::from).collect();
                if !keep(&cells, &names) {
                    continue;
                }
                edit(&names, &mut cells);
                out += &cells.join(",");
            }
        }
        out += "\n";
    }
    std::fs::write(to, out).unwrap();
}

fn col(names: &[&str], name: &str) -> usize {
    names.iter().position(|n| *n == name).unwrap()
}

fn estimate(line: &Path, json_path: &Path, extra: &[&str]) -> (Value, String) {
    let mut args = vec!["estimate", s(line), "--json", s(json_path), "--bootstrap", "200"];
    args.extend_from_slice(extra);
    let out = mrualign(&args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {err}");
    (json(json_path), err)
}

#[test]
fn one_impossible_value_moves_alpha_by_less_than_its_error_and_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let line = simulated(dir.path(), "line.csv", 1200);
    let (clean, _) = estimate(&line, &dir.path().join("clean.json"), &[]);
    let (alpha0, se0) = (clean["alpha_deg"].as_f64().unwrap(), clean["alpha_stderr_deg"].as_f64().unwrap());
    assert_eq!(clean["beams_set_aside"], 0);
    // One beam of ping 600 (its first valid one), one field at a time.
    let beam_cases = [
        ("depth_m", "0", "depth 0 m"),
        ("depth_m", "-5", "depth -5 m"),
        ("depth_m", "10000", "depth 10000 m"),
        ("across_m", "1e308", "across-track 1.000e308 m"),
    ];
    for (field, value, named) in beam_cases {
        let bad = dir.path().join(format!("bad_{field}_{value}.csv"));
        let mut done = false;
        edited(
            &line,
            &bad,
            |names, cells| {
                if !done && cells[col(names, "ping")] == "600" && cells[col(names, "valid")] == "1" {
                    cells[col(names, field)] = value.to_string();
                    done = true;
                }
            },
            |_, _| true,
        );
        let (e, err) = estimate(&bad, &dir.path().join("bad.json"), &[]);
        let alpha = e["alpha_deg"].as_f64().unwrap();
        assert!((alpha - alpha0).abs() < se0, "{field} = {value}: α {alpha} against {alpha0} ± {se0}");
        assert_eq!(e["beams_set_aside"], 1, "{field} = {value}");
        assert!(err.contains("ping 600 beam") && err.contains(named), "{field} = {value}: {err}");
        assert!(e["warnings"][0].as_str().unwrap().contains(named));
    }
    // One ping whose pitch holds the largest value of GSF's 2-byte field, in text and in GSF.
    let bad = dir.path().join("bad_pitch.csv");
    edited(
        &line,
        &bad,
        |names, cells| {
            if cells[col(names, "ping")] == "600" {
                cells[col(names, "pitch_deg")] = "327.67".into();
            }
        },
        |_, _| true,
    );
    let mut gsf_line = mrualign::io::text::read_line(&bad).unwrap();
    gsf_line.name = "bad_pitch".into();
    let gsf_path = dir.path().join("bad_pitch.gsf");
    std::fs::write(&gsf_path, mrualign::io::gsf::file_from_line(&gsf_line, "bad_pitch").unwrap()).unwrap();
    for file in [&bad, &gsf_path] {
        let (e, err) = estimate(file, &dir.path().join("pitch.json"), &[]);
        let alpha = e["alpha_deg"].as_f64().unwrap();
        assert!(err.contains("ping 600: pitch 327.67°"), "{err}");
        assert!((alpha - alpha0).abs() < se0, "{}: α {alpha} against {alpha0} ± {se0}: {err}", file.display());
        assert_eq!(e["identifiable"], true);
    }
}

#[test]
fn lines_that_cannot_tell_say_why_exit_0_and_are_not_applied() {
    let dir = tempfile::tempdir().unwrap();
    let line = simulated(dir.path(), "line.csv", 600);
    let three = dir.path().join("three.csv");
    edited(&line, &three, |_, _| {}, |cells, names| cells[col(names, "ping")].parse::<usize>().unwrap() < 3);
    let no_pitch = dir.path().join("no_pitch.csv");
    edited(&line, &no_pitch, |names, cells| cells[col(names, "pitch_deg")] = "0".into(), |_, _| true);
    let tiny_pitch = dir.path().join("tiny_pitch.csv");
    edited(
        &line,
        &tiny_pitch,
        |names, cells| {
            let k = col(names, "pitch_deg");
            cells[k] = (cells[k].parse::<f64>().unwrap() * 1e-6).to_string();
        },
        |_, _| true,
    );
    let mut cases = vec![three, no_pitch, tiny_pitch.clone()];
    // A real deep-water line: 50 pings 6 s apart, α injected.
    if let Some(em) = data_file("EM302_0059.gsf") {
        let injected = dir.path().join("em.gsf");
        ok(&["inject", s(&em), "--alpha-deg", "1.5", "--out", s(&injected)]);
        cases.push(injected);
    }
    for file in &cases {
        let j = dir.path().join("e.json");
        let out = mrualign(&["estimate", s(file), "--json", s(&j), "--bootstrap", "100"]);
        let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "{}: {stderr}", file.display());
        assert!(!stdout.contains("widen") && !stderr.contains("widen"), "{stdout}{stderr}");
        let e = json(&j);
        assert_eq!(e["identifiable"], false, "{}: {e}", file.display());
        assert!(!e["why"].as_array().unwrap().is_empty());
        assert_eq!(e["misalignment_significant"], false);
        assert!(stdout.contains("α cannot be told from these lines: "), "{stdout}");
        let refused = fails(&["correct", s(file), "--from", s(&j), "--out", s(&dir.path().join("fixed.csv"))]);
        assert!(refused.contains("cannot tell α"), "{refused}");
    }
    // The joint model on the lines that have beams enough: nothing beyond its bounds is present,
    // and what did not converge is not applied.
    for file in cases.iter().skip(1) {
        let j = dir.path().join("joint.json");
        ok(&["estimate", s(file), "--joint", "--json", s(&j), "--bootstrap", "100"]);
        let e = json(&j);
        if e["parameters"].is_null() {
            // A regression singular from the start: the answer is that the lines cannot tell.
            assert_eq!(
                (e["identifiable"].clone(), e["converged"].clone()),
                (Value::Bool(false), Value::Bool(false)),
                "{e}"
            );
            assert!(!e["why"].as_array().unwrap().is_empty());
            let refused = fails(&["correct", s(file), "--from", s(&j), "--out", s(&dir.path().join("fixed.csv"))]);
            assert!(refused.contains("cannot tell α"), "{refused}");
            continue;
        }
        let bounds = &e["bounds"];
        let limit = |name: &str| match name {
            "alpha_deg" => bounds["alpha_deg"].as_f64().unwrap(),
            "roll_scale" => bounds["roll_scale"].as_f64().unwrap(),
            "latency_s" => bounds["latency_s"].as_f64().unwrap(),
            _ => bounds["lever_m"].as_f64().unwrap(),
        };
        for p in e["parameters"].as_array().unwrap() {
            let name = p["name"].as_str().unwrap();
            let value = p["value"].as_f64().unwrap();
            assert!(value.abs() <= limit(name), "{}: {p}", file.display());
            if p["present"] == true {
                assert!(p["identifiable"] == true && e["converged"] == true, "{p}");
            }
        }
        assert!(e["present"].as_array().unwrap().is_empty(), "{}: {}", file.display(), e["present"]);
        let refused = fails(&["correct", s(file), "--from", s(&j), "--out", s(&dir.path().join("fixed.csv"))]);
        assert!(refused.contains("did not converge") || refused.contains("cannot tell α"), "{refused}");
    }
}

#[test]
fn a_crossing_beyond_a_plausible_mounting_is_an_answer_that_says_how_to_search_it() {
    let dir = tempfile::tempdir().unwrap();
    let line = dir.path().join("turned.csv");
    ok(&["simulate", "--out", s(&line), "--alpha-deg", "15", "--pings", "600", "--seed", "3"]);
    let j = dir.path().join("e.json");
    let said = ok(&["estimate", s(&line), "--json", s(&j)]);
    let e = json(&j);
    assert_eq!(e["identifiable"], false, "{said}");
    let why = e["why"].to_string();
    assert!(
        why.contains("beyond a plausible mounting error (±10°)") && why.contains("--alpha-range -20:20:0.01"),
        "{why}"
    );
    assert!(!said.contains("widen"), "{said}");
    // The search it names finds the 15°.
    ok(&["estimate", s(&line), "--alpha-range=-20:20:0.01", "--json", s(&j)]);
    let e = json(&j);
    assert_eq!(e["identifiable"], true);
    let (a, se) = (e["alpha_deg"].as_f64().unwrap(), e["alpha_stderr_deg"].as_f64().unwrap());
    assert!((a - 15.0).abs() < 3.0 * se + 0.05, "{a} ± {se}");
}

/// A line too small to detrend is an answer, not a failure: alone, "cannot tell" with the
/// reason, exit 0, and a JSON that `correct --from` refuses; beside a good line, left out
/// with a warning that names it, the good line's estimate unchanged.
#[test]
fn a_line_too_small_to_detrend_cannot_tell_and_is_left_out_of_a_survey() {
    let dir = tempfile::tempdir().unwrap();
    // Four pings of two beams: no trend can be made through them.
    let short = dir.path().join("short.csv");
    ok(&["simulate", "--out", s(&short), "--alpha-deg", "1.5", "--pings", "4", "--beams", "2", "--seed", "3"]);
    let j = dir.path().join("e.json");
    let out = mrualign(&["estimate", s(&short), "--json", s(&j)]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{said} {}", String::from_utf8_lossy(&out.stderr));
    assert!(said.contains("cannot tell"), "{said}");
    let e = json(&j);
    assert_eq!(e["identifiable"], false);
    let why = e["why"].to_string();
    assert!(why.contains("short.csv") && why.contains("beams have a depth trend"), "{why}");
    let err = fails(&["correct", s(&short), "--from", s(&j), "--out", s(&dir.path().join("c.csv"))]);
    assert!(err.contains("cannot tell"), "{err}");

    let good = simulated(dir.path(), "good.csv", 600);
    let alone = dir.path().join("alone.json");
    ok(&["estimate", s(&good), "--json", s(&alone)]);
    let both = mrualign(&["estimate", s(&good), s(&short), "--json", s(&j)]);
    assert!(both.status.success());
    let warned = String::from_utf8_lossy(&both.stderr);
    assert!(warned.contains("left out of the estimate") && warned.contains("short.csv"), "{warned}");
    let (e, a) = (json(&j), json(&alone));
    assert_eq!(e["alpha_deg"], a["alpha_deg"]);
    assert_eq!(e["lines"].as_array().map(|l| l.len()), Some(1));
    // Two pings: a crossing, but no error bar to print; never "± NaN".
    let two = dir.path().join("two.csv");
    ok(&["simulate", "--out", s(&two), "--alpha-deg", "1.5", "--pings", "2", "--seed", "3"]);
    let said = ok(&["estimate", s(&two)]);
    assert!(said.contains("cannot be told") && !said.contains("NaN"), "{said}");
}

#[test]
fn a_crossing_beyond_the_range_asks_for_a_wider_one() {
    let dir = tempfile::tempdir().unwrap();
    let line = simulated(dir.path(), "line.csv", 600);
    let err = fails(&["estimate", s(&line), "--alpha-range=-5:1:0.01"]);
    assert!(err.contains("its trend crosses at about 1.5°: widen --alpha-range"), "{err}");
}

#[test]
fn the_same_line_given_twice_counts_once() {
    let dir = tempfile::tempdir().unwrap();
    let line = simulated(dir.path(), "line.csv", 600);
    let copy = dir.path().join("copy.csv");
    std::fs::copy(&line, &copy).unwrap();
    let (once, _) = estimate(&line, &dir.path().join("once.json"), &[]);
    let j = dir.path().join("twice.json");
    let out = mrualign(&["estimate", s(&line), s(&copy), "--json", s(&j), "--bootstrap", "200"]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("copy.csv: the same pings as") && err.contains("used once"), "{err}");
    let twice = json(&j);
    assert_eq!(twice["pings"], once["pings"]);
    assert_eq!(twice["alpha_stderr_deg"], once["alpha_stderr_deg"]);
    assert_eq!(twice["alpha_deg"], once["alpha_deg"]);
    // The same through partials merged twice.
    let stats = dir.path().join("line.stats");
    ok(&["estimate", s(&line), "--partial", s(&stats), "--bootstrap", "200"]);
    let m = dir.path().join("merged.json");
    let out = mrualign(&["merge", s(&stats), s(&stats), "--json", s(&m)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("used once"));
    let merged = json(&m);
    assert_eq!(merged["pings"], once["pings"]);
    assert_eq!(merged["lines"].as_array().unwrap().len(), 1);
}

#[test]
fn a_corrected_line_is_diagnosed_none() {
    // The demo's line: α = 2°, estimated within 0.005°; after the correction the pitch peak
    // is thousands of times lower, still above ten times the floor, and a thousandth of a
    // percent of depth.
    let dir = tempfile::tempdir().unwrap();
    let line = dir.path().join("line.csv");
    ok(&["simulate", "--out", s(&line)]);
    let out = dir.path().join("report");
    ok(&["report", s(&line), "--out", s(&out), "--bootstrap", "100"]);
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["diagnosis_before"], "misalignment");
    assert_eq!(summary["diagnosis_after"], "none");
}

#[test]
fn lines_that_disagree_widen_the_pooled_error() {
    // Two lines of the same survey whose own α differ by far more than their error bars: the
    // pooled error grows by the Birge ratio, and the χ² says how unlikely the agreement is.
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.csv");
    let b = dir.path().join("b.csv");
    ok(&["simulate", "--out", s(&a), "--alpha-deg", "1.5", "--pings", "600", "--seed", "1"]);
    ok(&["simulate", "--out", s(&b), "--alpha-deg", "1.6", "--pings", "600", "--seed", "2"]);
    let (e, _) = estimate(&a, &dir.path().join("a.json"), &[]);
    let (pooled, _) = {
        let j = dir.path().join("ab.json");
        ok(&["estimate", s(&a), s(&b), "--json", s(&j), "--bootstrap", "200"]);
        (json(&j), ())
    };
    let between = &pooled["between_lines"];
    let birge = between["birge_ratio"].as_f64().unwrap();
    assert!(birge > 3.0, "{between}");
    assert!(between["p_value"].as_f64().unwrap() < 1e-3, "{between}");
    let unscaled = pooled["alpha_stderr_coherence_factor"].as_f64().unwrap() * resampling_stderr(&pooled);
    // (serde_json reads its own floats back to within an ulp.)
    let scaled = pooled["alpha_stderr_deg"].as_f64().unwrap();
    assert!((scaled / (unscaled * birge) - 1.0).abs() < 1e-12, "{scaled} against {unscaled} × {birge}");
    // So scaled, the error rests on the two lines' χ² (1 degree of freedom), and the 95%
    // interval is ±t₀.₉₇₅(1)·σ = ±12.71σ (Student's t, tables).
    let half = |e: &Value| {
        let iv = &e["alpha_interval_95_deg"];
        (iv[1].as_f64().unwrap() - iv[0].as_f64().unwrap()) / 2.0
    };
    assert_eq!(pooled["alpha_stderr_dof"], 1.0, "{pooled}");
    assert!((half(&pooled) / scaled - 12.706).abs() < 1e-3, "{}", half(&pooled) / scaled);
    // One line: the jackknife over its eight segments (7 degrees of freedom, ±2.365σ) where it
    // is kept, the two pooled over the bootstrap's blocks otherwise (more degrees, a narrower t).
    let (one_se, one_dof) = (e["alpha_stderr_deg"].as_f64().unwrap(), e["alpha_stderr_dof"].as_f64().unwrap());
    assert!(e["alpha_stderr_coherence_factor"].as_f64().unwrap() >= 1.0);
    let r = resampling_stderr(&e);
    let (b, j) = (e["alpha_stderr_bootstrap_deg"].as_f64().unwrap(), e["alpha_stderr_segments_deg"].as_f64().unwrap());
    let t = half(&e) / one_se;
    if one_dof == 7.0 {
        assert!(r == j && (t - 2.365).abs() < 1e-3, "{one_dof} {t}");
    } else {
        // Pooled: the two variances weighted by their degrees, the blocks' (b − 1) and the
        // segments' (eight segments, or half the blocks under sixteen: estimate::segments_of).
        let blocks = one_dof as usize + 1;
        let segment_dof = mrualign::estimate::segments_of(0..blocks).len() as f64 - 1.0;
        let pooled = ((one_dof * b * b + segment_dof * j * j) / (one_dof + segment_dof)).sqrt();
        assert!((r / pooled - 1.0).abs() < 1e-12, "{r} against pooled {pooled}");
        assert!(one_dof > 7.0 && t > 1.96 && t < 2.365, "{one_dof} {t}");
    }
    // The pooled interval now holds both lines' truths within 3σ, where the unscaled one did not.
    let (alpha, se) = (pooled["alpha_deg"].as_f64().unwrap(), pooled["alpha_stderr_deg"].as_f64().unwrap());
    assert!((alpha - 1.5).abs() < 3.0 * se && (alpha - 1.6).abs() < 3.0 * se, "{alpha} ± {se}");
    assert!(e["alpha_stderr_deg"].as_f64().unwrap() < 0.05 / 3.0);
}

#[test]
fn the_quick_coverage_benchmark_holds_the_truth() {
    // Twenty lines drawn over depths, ping rates, swaths, terrains with bedforms in the
    // motion band, seas, spikes and errors of roll scale and latency (coverage.rs); the
    // draws are seeded, so this is the same benchmark on every run.
    let cfg = mrualign::coverage::CoverageConfig { lines: 20, quick: true, ..Default::default() };
    let report = mrualign::coverage::run(&cfg, &mrualign::engine::moments::MomentsEngine, &|_| {});
    let alpha = &report.summary[0];
    println!("{alpha:?}");
    for l in &report.lines {
        println!("{} {} | {} | truth {:?} → {:?} {:?}", l.index, l.terrain, l.motion, l.truth, l.alpha, l.error);
    }
    assert_eq!(alpha.lines, 20);
    assert!(alpha.identifiable >= 10, "{alpha:?}");
    assert!(alpha.coverage_95 >= 0.8, "{alpha:?}");
    assert!(alpha.rms_error_over_stderr < 1.5, "{alpha:?}");
}

#[test]
fn a_partial_file_that_does_not_fit_together_is_refused_with_the_field_named() {
    let dir = tempfile::tempdir().unwrap();
    let line = simulated(dir.path(), "line.csv", 600);
    let stats = dir.path().join("line.stats");
    ok(&["estimate", s(&line), "--partial", s(&stats), "--bootstrap", "50"]);
    let text = std::fs::read_to_string(&stats).unwrap();
    let good: Value = serde_json::from_str(&text).unwrap();
    type Edit = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "short side",
            Box::new(|v| {
                v["lines"][0]["side"].as_array_mut().unwrap().pop();
            }),
            "`side` holds 599 entries where `pings` says 600",
        ),
        (
            "short moments",
            Box::new(|v| {
                v["lines"][0]["moments"].as_array_mut().unwrap().pop();
            }),
            "`moments` holds",
        ),
        ("huge pings", Box::new(|v| v["lines"][0]["pings"] = serde_json::json!(1e18 as u64)), "where `pings` says"),
        (
            "huge bootstrap",
            Box::new(|v| v["config"]["bootstrap_replicates"] = serde_json::json!(1_000_000_000_000u64)),
            "bootstrap_replicates",
        ),
        ("no blocks", Box::new(|v| v["lines"][0]["block_pings"] = serde_json::json!(0)), "`block_pings` 0"),
        ("negative z", Box::new(|v| v["config"]["significance_z"] = serde_json::json!(-3.0)), "significance_z"),
        ("coverage 2", Box::new(|v| v["config"]["min_coverage"] = serde_json::json!(2.0)), "min_coverage"),
        ("no iterations", Box::new(|v| v["config"]["max_iterations"] = serde_json::json!(0)), "max_iterations"),
        ("rate 0", Box::new(|v| v["lines"][0]["ping_rate_hz"] = serde_json::json!(0.0)), "`ping_rate_hz` 0"),
        ("version text", Box::new(|v| v["version"] = serde_json::json!("1")), "`version` is \"1\""),
    ];
    for (what, edit, said) in cases {
        let mut v = good.clone();
        edit(&mut v);
        let bad = dir.path().join("bad.stats");
        std::fs::write(&bad, serde_json::to_string(&v).unwrap()).unwrap();
        let err = fails(&["merge", s(&bad)]);
        assert!(err.contains("bad.stats") && err.contains(said), "{what}: {err}");
        assert!(err.lines().count() == 1 && err.len() < 400, "{what}: {err}");
    }
    // Two files of other settings name the setting.
    let other = dir.path().join("other.stats");
    ok(&["estimate", s(&line), "--partial", s(&other), "--bootstrap", "60"]);
    let err = fails(&["merge", s(&stats), s(&other)]);
    assert!(err.contains("bootstrap_replicates: 60 against 50"), "{err}");
}

#[test]
fn the_double_apply_guard_holds_through_the_text_format() {
    // GSF → correct → text → correct: refused; with --force-reapply, the text records the sum;
    // text → GSF keeps it in APPLIED_MRU_HEADING, and the estimate of either file agrees.
    let dir = tempfile::tempdir().unwrap();
    let gsf_in = dir.path().join("line.gsf");
    ok(&["simulate", "--out", s(&gsf_in), "--alpha-deg", "1.5", "--pings", "600", "--seed", "3"]);
    let csv = dir.path().join("fixed.csv");
    ok(&["correct", s(&gsf_in), "--alpha-deg", "1.0", "--out", s(&csv)]);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.contains("\n# applied_mru_heading_deg: 1\n"), "{}", &text[..300]);
    let again = dir.path().join("again.csv");
    let err = fails(&["correct", s(&csv), "--alpha-deg", "0.5", "--out", s(&again)]);
    assert!(err.contains("already been applied") && err.contains("--force-reapply"), "{err}");
    let err = fails(&["correct", s(&csv), "--alpha-deg", "0.5", "--out", s(&dir.path().join("again.gsf"))]);
    assert!(err.contains("already been applied"), "{err}");
    ok(&["correct", s(&csv), "--alpha-deg", "0.5", "--force-reapply", "--out", s(&again)]);
    assert!(std::fs::read_to_string(&again).unwrap().contains("\n# applied_mru_heading_deg: 1.5\n"));
    let gsf_out = dir.path().join("again.gsf");
    ok(&["correct", s(&again), "--alpha-deg", "0", "--force-reapply", "--out", s(&gsf_out)]);
    let f = mrualign::io::gsf::read(&gsf_out).unwrap();
    assert_eq!(f.parameter("APPLIED_MRU_HEADING"), Some("+01.50"));
    let err = fails(&["correct", s(&gsf_out), "--alpha-deg", "0.2", "--out", s(&dir.path().join("third.gsf"))]);
    assert!(err.contains("APPLIED_MRU_HEADING=+01.50"), "{err}");
    // The GSF written from the text line reads back as that line: the same estimate.
    let (a, _) = estimate(&again, &dir.path().join("a.json"), &[]);
    let (b, _) = estimate(&gsf_out, &dir.path().join("b.json"), &[]);
    let (a, b) = (a["alpha_deg"].as_f64().unwrap(), b["alpha_deg"].as_f64().unwrap());
    assert!(a.abs() < 0.05 && (a - b).abs() < 0.01, "{a} against {b}");
}

#[test]
fn no_writer_replaces_its_input_or_writes_one_file_twice() {
    let dir = tempfile::tempdir().unwrap();
    let line = simulated(dir.path(), "line.csv", 300);
    let gsf_line = dir.path().join("line.gsf");
    ok(&["simulate", "--out", s(&gsf_line), "--pings", "300"]);
    let stats = dir.path().join("line.stats");
    ok(&["estimate", s(&line), "--partial", s(&stats), "--bootstrap", "20"]);
    let before = std::fs::read(&line).unwrap();
    // The same file through another spelling of its path.
    let dotted = dir.path().join(".").join("line.csv");
    let cases: Vec<Vec<&str>> = vec![
        vec!["inject", s(&gsf_line), "--alpha-deg", "1", "--out", s(&gsf_line)],
        vec!["dump", s(&gsf_line), "--json", s(&gsf_line)],
        vec!["estimate", s(&line), "--json", s(&dotted)],
        vec!["estimate", s(&line), "--partial", s(&line)],
        vec!["diff", s(&line), s(&gsf_line), "--json", s(&line)],
        vec!["merge", s(&stats), "--json", s(&stats)],
        vec!["correct", s(&line), "--alpha-deg", "1", "--out", s(&dotted)],
    ];
    for args in &cases {
        let err = fails(args);
        assert!(err.contains("would replace the input"), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read(&line).unwrap(), before);
    let j = dir.path().join("e.json");
    let err = fails(&["estimate", s(&line), "--json", s(&j), "--partial", s(&j)]);
    assert!(err.contains("given as both --json and --partial"), "{err}");
    let err = fails(&["simulate", "--out", s(&j), "--truth", s(&j)]);
    assert!(err.contains("given as both --out and --truth"), "{err}");
    // Two inputs of one name in different folders would land on one output.
    let (d1, d2) = (dir.path().join("d1"), dir.path().join("d2"));
    std::fs::create_dir_all(&d1).unwrap();
    std::fs::create_dir_all(&d2).unwrap();
    std::fs::copy(&line, d1.join("x.csv")).unwrap();
    std::fs::copy(&line, d2.join("x.csv")).unwrap();
    let out = dir.path().join("out");
    let err = fails(&["correct", s(&d1.join("x.csv")), s(&d2.join("x.csv")), "--alpha-deg", "1", "--out", s(&out)]);
    assert!(err.contains("one would be lost"), "{err}");
    assert!(!out.exists(), "nothing is written when the outputs collide");
}

#[test]
fn special_files_are_refused_and_errors_are_said_once_on_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.gsf");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
    let zero = dir.path().join("zero.csv");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let mut special = vec![zero];
    if made {
        special.push(fifo);
    }
    for f in &special {
        for args in
            [vec!["estimate", s(f)], vec!["dump", s(f)], vec!["correct", s(f), "--alpha-deg", "1", "--out", "x.csv"]]
        {
            let err = fails(&args);
            assert!(err.contains("not a regular file"), "{args:?}: {err}");
        }
    }
    let err = fails(&["estimate", s(&dir.path().join("absent.gsf"))]);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

#[test]
fn a_stopped_or_killed_correction_leaves_no_temporary_file_behind() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("big.gsf");
    ok(&["simulate", "--out", s(&input), "--pings", "100000", "--beams", "64"]);
    let out = dir.path().join("fixed.gsf");
    let temporaries = || {
        std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with(".fixed.gsf."))
            .count()
    };
    for signal in [libc::SIGTERM, libc::SIGINT, libc::SIGHUP] {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_mrualign"))
            .args(["correct", s(&input), "--alpha-deg", "1", "--out", s(&out)])
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Signal it once it writes (or not at all where it is done first).
        let start = std::time::Instant::now();
        while temporaries() == 0 && child.try_wait().unwrap().is_none() && start.elapsed().as_secs() < 30 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        unsafe { libc::kill(child.id() as i32, signal) };
        let status = child.wait().unwrap();
        // Stopped: no temporary file, and no output or a whole one (stopped just after the
        // rename); done first: a whole output.
        assert_eq!(temporaries(), 0, "signal {signal}: {status:?}");
        match status.code() {
            Some(130) if !out.exists() => {}
            Some(130) | Some(0) => {
                assert!(mrualign::io::gsf::read(&out).is_ok());
                std::fs::remove_file(&out).unwrap();
            }
            other => panic!("signal {signal}: exit {other:?}"),
        }
    }
    // What a killed run leaves (its process gone) is removed by the next run into the folder.
    let mut gone = std::process::Command::new("true").spawn().unwrap();
    let pid = gone.id();
    gone.wait().unwrap();
    let stale = dir.path().join(format!(".fixed.gsf.{pid}.1234.0.tmp"));
    std::fs::write(&stale, b"half a file").unwrap();
    let done = mrualign(&["correct", s(&input), "--alpha-deg", "1", "--out", s(&out)]);
    assert!(done.status.success());
    assert!(!stale.exists());
    assert!(String::from_utf8_lossy(&done.stderr).contains("a temporary file left by a run that was killed"));
}

#[test]
fn probing_for_a_gpu_prints_nothing_of_the_desktop_it_lacks() {
    // Without a desktop session (no XDG_RUNTIME_DIR), Mesa's device-select layer used to print
    // "error: XDG_RUNTIME_DIR is invalid or not set in the environment." twice per probe.
    let dir = tempfile::tempdir().unwrap();
    let line = simulated(dir.path(), "line.csv", 300);
    for args in [
        vec!["estimate", s(&line), "--joint", "--bootstrap", "20"],
        vec!["bench", "--pings", "50", "--beams", "8", "--candidates", "5"],
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_mrualign"))
            .args(&args)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("NODEVICE_SELECT")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{args:?}: {err}");
        assert!(!err.contains("XDG_RUNTIME_DIR"), "{args:?}: {err}");
    }
}

#[test]
fn options_beyond_their_range_are_refused_by_name_before_anything_runs() {
    // Each as a hostile user gave it: refused by the parser (exit 2) or the command (exit
    // 1), the option named with its limit, never a panic (101) or an abort (134), and
    // nothing written.
    let dir = tempfile::tempdir().unwrap();
    let line = simulated(dir.path(), "line.csv", 200);
    let out = dir.path().join("out.csv");
    let l = s(&line);
    let o = s(&out);
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["estimate", l, "--alpha-range=-5:5:1e-9"], "--alpha-range"),
        (vec!["estimate", l, "--alpha-range=-90:90:0.1"], "--alpha-range"),
        (vec!["estimate", l, "--bootstrap", "1000000000"], "--bootstrap"),
        (vec!["estimate", l, "--bootstrap", "18446744073709551615"], "--bootstrap"),
        (vec!["estimate", l, "--bootstrap", "0"], "--bootstrap"),
        (vec!["estimate", l, "--level", "0"], "--level"),
        (vec!["estimate", l, "--level", "50"], "--level"),
        (vec!["estimate", l, "--level", "18446744073709551615"], "--level"),
        (vec!["estimate", l, "--lever", "nan,0,0"], "--lever"),
        (vec!["simulate", "--out", o, "--pings", "1000000000"], "--pings"),
        (vec!["simulate", "--out", o, "--alpha-deg", "nan"], "--alpha-deg"),
        (vec!["simulate", "--out", o, "--roll-scale", "nan"], "--roll-scale"),
        (vec!["simulate", "--out", o, "--lever", "nan,0,0"], "--lever"),
        (vec!["simulate", "--out", o, "--latency-s", "1e9"], "--latency-s"),
        (vec!["correct", l, "--alpha-deg", "nan", "--out", o], "--alpha-deg"),
        (vec!["correct", l, "--alpha-deg", "1e9", "--out", o], "--alpha-deg"),
        (vec!["correct", l, "--roll-scale", "inf", "--out", o], "--roll-scale"),
        (vec!["correct", l, "--latency-s", "1e9", "--out", o], "--latency-s"),
        (vec!["correct", l, "--lever", "1e308,0,0", "--out", o], "--lever"),
        (vec!["inject", l, "--alpha-deg", "inf", "--out", o], "--alpha-deg"),
        (vec!["report", l, "--alpha-deg", "nan", "--out", o], "--alpha-deg"),
        (vec!["estimate", l, "--engine-grid"], "--engine-grid"),
        (vec!["bench", "--only", "3"], "--only"),
        (vec!["bench", "--coverage", "--quick", "--only", "20", "--json", o], "--only 20"),
    ];
    for (args, option) in cases {
        let run = mrualign(&args);
        let err = String::from_utf8_lossy(&run.stderr).into_owned();
        assert!(
            matches!(run.status.code(), Some(1) | Some(2)),
            "mrualign {args:?}: exit {:?}: {err}",
            run.status.code()
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(err.contains(option), "mrualign {args:?}: the error does not name {option}: {err}");
        assert!(!out.exists(), "mrualign {args:?} wrote {}", out.display());
    }
}
