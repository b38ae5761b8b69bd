//! `correct` on real GSF files: α = 0 changes nothing a reader can see, a non-zero α is
//! recorded in APPLIED_MRU_HEADING and guarded against, and libgsf reads what was written.

use crate::common::*;
use mrualign::io::gsf::{self, GsfFile};
use serde_json::Value;

/// The multiplier of the scale factor a ping's array `id` was decoded with.
fn multiplier(f: &GsfFile, ping: usize, id: u8) -> u32 {
    f.pings[ping].subrecords.iter().rev().find(|s| s.id == id).and_then(|s| s.scale).expect("scale").multiplier
}

/// Every beam of `b` equals `a`'s within the resolution of `b`'s fields.
fn assert_beams_equal(a: &GsfFile, b: &GsfFile) {
    assert_eq!(a.pings.len(), b.pings.len());
    for (i, (p, q)) in a.pings.iter().zip(&b.pings).enumerate() {
        for (id, x, y) in
            [(1u8, &p.depth, &q.depth), (2, &p.across_track, &q.across_track), (3, &p.along_track, &q.along_track)]
        {
            let (Some(x), Some(y)) = (x, y) else {
                assert_eq!(x.is_some(), y.is_some(), "ping {i} array {id}");
                continue;
            };
            let m = multiplier(b, i, id);
            for (j, (u, v)) in x.iter().zip(y).enumerate() {
                assert!(
                    (u - v).abs() <= 1.0 / f64::from(m) + 1e-9,
                    "{}: ping {i} array {id} beam {j}: {u} vs {v}",
                    b.name()
                );
            }
        }
        assert_eq!(p.beam_flags, q.beam_flags);
        assert_eq!((p.roll, p.pitch, p.heave, p.heading), (q.roll, q.pitch, q.heave, q.heading));
    }
}

/// libgsf's reading of `ours` agrees with our decoding: record counts and depths.
fn assert_libgsf_agrees(report: &Value, ours: &[GsfFile]) {
    for (r, f) in report["files"].as_array().unwrap().iter().zip(ours) {
        let counts = gsf::dump_json(f)["records"].clone();
        assert_eq!(r["records"], counts, "{}: record counts", f.name());
        let pings = r["pings"].as_array().unwrap();
        assert_eq!(pings.len(), f.pings.len());
        for (i, (lp, p)) in pings.iter().zip(&f.pings).enumerate() {
            if let (Some(d), Value::Array(ld)) = (&p.depth, &lp["depth"]) {
                let m = multiplier(f, i, 1);
                for (j, (x, y)) in d.iter().zip(ld).enumerate() {
                    let y = y.as_f64().unwrap();
                    assert!(within_resolution(*x, y, m), "{}: ping {i} depth[{j}]: ours {x}, libgsf {y}", f.name());
                }
            }
        }
    }
}

#[test]
fn alpha_zero_changes_no_beam_and_no_other_record() {
    let files = gsf_files();
    if files.is_empty() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    let mut parsed = Vec::new();
    for input in &files {
        let out = dir.path().join(input.file_name().unwrap());
        let text = ok(&["correct", s(input), "--alpha-deg", "0", "--out", s(&out)]);
        assert!(text.contains("corrected"), "{text}");
        let a = gsf::read(input).unwrap();
        let b = gsf::read(&out).unwrap();
        let identical_pings = assert_records_unchanged_except(&a, &b, &[2]);
        assert_beams_equal(&a, &b);
        assert_eq!(b.parameter("APPLIED_MRU_HEADING"), a.parameter("APPLIED_MRU_HEADING"));
        println!("{}: {} of {} ping records byte-identical", b.name(), identical_pings, a.pings.len());
        outs.push(out);
        parsed.push(b);
    }
    let paths: Vec<&std::path::Path> = outs.iter().map(|p| p.as_path()).collect();
    if let Some(report) = gsfpy(&paths) {
        assert_libgsf_agrees(&report, &parsed);
    }
}

#[test]
fn a_correction_is_recorded_and_not_applied_twice_by_accident() {
    let Some(input) = data_file("EM302_0059.gsf") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let once = dir.path().join("once.gsf");
    ok(&["correct", s(&input), "--alpha-deg", "1.5", "--out", s(&once)]);
    let a = gsf::read(&input).unwrap();
    let b = gsf::read(&once).unwrap();
    assert_eq!(b.parameter("APPLIED_MRU_HEADING"), Some("+01.50"));
    assert_records_unchanged_except(&a, &b, &[2, 4]);
    // The beams moved, the headers did not.
    let moved = a.pings.iter().zip(&b.pings).filter(|(p, q)| p.depth != q.depth).count();
    assert!(moved > 40, "{moved} pings moved");
    assert!(a.pings.iter().zip(&b.pings).all(|(p, q)| (p.roll, p.pitch) == (q.roll, q.pitch)));

    // Estimating on the corrected file starts from what was applied.
    let e0 = dir.path().join("e0.json");
    let e1 = dir.path().join("e1.json");
    ok(&["estimate", s(&input), "--json", s(&e0), "--bootstrap", "100"]);
    ok(&["estimate", s(&once), "--json", s(&e1), "--bootstrap", "100"]);
    let (a0, a1) = (json(&e0)["alpha_deg"].as_f64().unwrap(), json(&e1)["alpha_deg"].as_f64().unwrap());
    println!("α̂ before {a0:.4}°, after correcting 1.5°: {a1:.4}°");
    assert!((a0 - a1 - 1.5).abs() < 0.2, "{a0} → {a1}");

    // A second correction needs the flag, says what was applied and writes nothing.
    let twice = dir.path().join("twice.gsf");
    let err = fails(&["correct", s(&once), "--alpha-deg", "0.5", "--out", s(&twice)]);
    assert!(err.contains("APPLIED_MRU_HEADING=+01.50") && err.contains("--force-reapply"), "{err}");
    assert!(!twice.exists());
    ok(&["correct", s(&once), "--alpha-deg", "-0.5", "--out", s(&twice), "--force-reapply"]);
    let c = gsf::read(&twice).unwrap();
    assert_eq!(c.parameter("APPLIED_MRU_HEADING"), Some("+01.00"));
    if let Some(report) = gsfpy(&[&once, &twice]) {
        assert_libgsf_agrees(&report, &[b, c]);
        assert_eq!(report["files"][0]["parameters"]["APPLIED_MRU_HEADING"], "+01.50");
    }
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 4, "{names:?}");
}

#[test]
fn gsf_corrected_to_text_keeps_the_conventions() {
    let Some(input) = data_file("gsfpy_test_data.gsf") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("line.csv");
    ok(&["correct", s(&input), "--alpha-deg", "0", "--out", s(&out)]);
    let text = mrualign::io::text::read_line(&out).unwrap();
    let f = gsf::read(&input).unwrap();
    let read = gsf::line_from_gsf(&f).unwrap();
    assert_eq!(text.ping_offsets, read.line.ping_offsets);
    assert_eq!(text.beams.valid, read.line.beams.valid);
    for (i, p) in f.pings.iter().enumerate() {
        // Heave positive up in the line, positive down in GSF; depths less the correctors.
        assert!((text.pings.heave_m[i] + p.heave).abs() < 1e-4);
        assert!((text.pings.roll[i].to_degrees() - p.roll).abs() < 1e-5);
        let r = read.line.beam_range(i);
        for (k, j) in r.enumerate() {
            let expected = p.depth.as_ref().unwrap()[k] - read.vertical_offset_m[i];
            assert!((text.beams.depth_m[j] - expected).abs() < 1e-4);
        }
    }
}
