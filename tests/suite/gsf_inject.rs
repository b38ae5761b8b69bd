//! `inject` on real GSF files: the known α comes back out of the estimator, the measured
//! attitude is in the ping headers and the attitude records, and nothing else changes.

use crate::common::*;
use mrualign::correct::Correction;
use mrualign::engine::cpu::CpuEngine;
use mrualign::estimate::{estimate, Estimate, EstimateConfig};
use mrualign::geometry::{mru_from_vessel, RollPitch};
use mrualign::io::gsf::{self, GsfFile};

fn estimate_file(f: &GsfFile) -> Estimate {
    let read = gsf::line_from_gsf(f).unwrap();
    estimate(std::slice::from_ref(&read.line), &EstimateConfig::default(), &CpuEngine, &|_, _, _| {}).unwrap()
}

/// EM302_0059.gsf: 50 pings, one every 6 s, in 1.7–2.3 km of water. What the estimator finds
/// on the file itself is the file's own (unknown) α plus whatever the seafloor and the sea put
/// there; injecting A on top must move the estimate by A.
#[test]
fn injected_alpha_comes_back_on_em302() {
    let Some(path) = data_file("EM302_0059.gsf") else {
        return;
    };
    let f = gsf::read(&path).unwrap();
    let e0 = estimate_file(&f);
    println!(
        "EM302_0059 as recorded: α̂ = {:.4}° ± {:.4}° (level {})",
        e0.alpha_deg, e0.alpha_stderr_deg, e0.wavelet_levels
    );
    for a in [-2.0, 2.5] {
        let (bytes, _) = gsf::inject(&f, a, None).unwrap();
        let e = estimate_file(&gsf::parse(&bytes, "injected.gsf").unwrap());
        let moved = e.alpha_deg - e0.alpha_deg;
        println!(
            "injected {a:+}°: α̂ = {:.4}° ± {:.4}°, moved {moved:+.4}° (error {:+.4}°)",
            e.alpha_deg,
            e.alpha_stderr_deg,
            moved - a
        );
        assert!((moved - a).abs() <= 0.2, "injected {a}°: the estimate moved {moved}°");
        assert!((moved - a).abs() <= 3.0 * e.alpha_stderr_deg, "{moved} vs {a} ± {}", e.alpha_stderr_deg);
    }
}

#[test]
fn the_measured_attitude_goes_into_headers_and_attitude_records() {
    let Some(path) = data_file("EM302_0059.gsf") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("injected.gsf");
    ok(&["inject", s(&path), "--alpha-deg", "2.5", "--out", s(&out)]);
    let a = gsf::read(&path).unwrap();
    let b = gsf::read(&out).unwrap();
    let turn = 2.5f64.to_radians();
    let tol = 0.005 + 1e-9;
    let expect = |roll: f64, pitch: f64| {
        let m = mru_from_vessel(RollPitch::from_deg(roll, pitch), turn);
        (m.roll.to_degrees(), m.pitch.to_degrees())
    };
    for (p, q) in a.pings.iter().zip(&b.pings) {
        let (r, pt) = expect(p.roll, p.pitch);
        assert!((q.roll - r).abs() <= tol && (q.pitch - pt).abs() <= tol, "{} {} vs {r} {pt}", q.roll, q.pitch);
        assert_eq!((p.heave, p.heading, p.time), (q.heave, q.heading, q.time));
    }
    let mut changed = 0;
    for (s0, s1) in a.attitude_samples().zip(b.attitude_samples()) {
        let (r, pt) = expect(s0.roll, s0.pitch);
        assert!((s1.roll - r).abs() <= tol && (s1.pitch - pt).abs() <= tol);
        assert_eq!((s0.heave, s0.heading, s0.time), (s1.heave, s1.heading, s1.time));
        changed += usize::from((s0.roll, s0.pitch) != (s1.roll, s1.pitch));
    }
    println!("{changed} of {} attitude samples changed", a.attitude_samples().count());
    assert!(changed > 60_000);
    assert_records_unchanged_except(&a, &b, &[2, 12]);
    assert_eq!(b.parameter("APPLIED_MRU_HEADING"), Some("+00.00"), "the sonar did not know");
    gsfpy(&[&out]);

    // Correcting the injected α gives the beams back: the beams were georeferenced with the
    // measured attitude at full precision, so the 0.01° headers err only by rounding × α.
    let back = gsf::correct(&b, &Correction::alpha(2.5), false).unwrap();
    let c = gsf::parse(&back.bytes, "back.gsf").unwrap();
    let (mut worst_depth, mut worst_across) = (0.0f64, 0.0f64);
    for (p, q) in a.pings.iter().zip(&c.pings) {
        let flags = p.beam_flags.as_ref().unwrap();
        for (j, &flag) in flags.iter().enumerate().take(usize::from(p.number_beams)) {
            if flag & 1 != 0 {
                assert_eq!(p.depth.as_ref().unwrap()[j], q.depth.as_ref().unwrap()[j], "a rejected beam moved");
                continue;
            }
            let d = p.depth.as_ref().unwrap()[j];
            worst_depth = worst_depth.max((q.depth.as_ref().unwrap()[j] - d).abs() / d);
            worst_across =
                worst_across.max((q.across_track.as_ref().unwrap()[j] - p.across_track.as_ref().unwrap()[j]).abs());
        }
    }
    println!(
        "inject 2.5° then correct 2.5°: depth within {:.4}% , across-track within {worst_across:.3} m",
        100.0 * worst_depth
    );
    assert!(worst_depth < 2e-5 && worst_across < 0.05);
}

#[test]
fn fill_samples_stay_and_are_reported() {
    let Some(path) = data_file("EX1604_0029.gsf") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("injected.gsf");
    let o = mrualign(&["inject", s(&path), "--alpha-deg", "-1", "--out", s(&out)]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("warning") && err.contains("fill value") && err.contains("record"), "{err}");
    let a = gsf::read(&path).unwrap();
    let b = gsf::read(&out).unwrap();
    let fills = a.attitude_samples().filter(|s| s.roll_is_fill() || s.pitch_is_fill()).count();
    assert!(fills > 0);
    for (s0, s1) in a.attitude_samples().zip(b.attitude_samples()) {
        if s0.roll_is_fill() || s0.pitch_is_fill() {
            assert_eq!(s0, s1, "a fill sample was changed");
        }
    }
    println!("{fills} fill samples left as they were");
    gsfpy(&[&out]);
}

#[test]
fn injection_into_a_text_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    ok(&["simulate", "--out", s(&p("flat.csv")), "--alpha-deg", "0", "--pings", "1200", "--seed", "4"]);
    ok(&["inject", s(&p("flat.csv")), "--alpha-deg", "-1.25", "--out", s(&p("turned.csv"))]);
    ok(&["estimate", s(&p("turned.csv")), "--json", s(&p("e.json")), "--bootstrap", "100"]);
    let a = json(&p("e.json"))["alpha_deg"].as_f64().unwrap();
    println!("injected -1.25° into a simulated line with none: α̂ = {a:.4}°");
    assert!((a + 1.25).abs() < 0.03, "{a}");
    // A GSF output needs a GSF (or Kongsberg) input.
    let err = fails(&["inject", s(&p("flat.csv")), "--alpha-deg", "1", "--out", s(&p("x.gsf"))]);
    assert!(err.contains("GSF or Kongsberg input"), "{err}");
}
