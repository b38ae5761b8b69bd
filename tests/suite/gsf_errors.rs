//! Broken and odd GSF files through the command line: truncation, bad checksums, counts that
//! run past their record, fill values. Each is a clear error or a warning naming the record,
//! never a panic, and never an output file half written.

use crate::common::*;
use mrualign::io::gsf;
use std::path::Path;

/// Runs every command that reads `input` and writes an output into `dir`; each must fail with
/// a message holding all of `needles`, and leave no file behind.
fn every_command_fails(input: &Path, dir: &Path, needles: &[&str]) {
    let before: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    let out = dir.join("out.gsf");
    let json = dir.join("out.json");
    let runs: [Vec<&str>; 4] = [
        vec!["estimate", s(input), "--json", s(&json)],
        vec!["correct", s(input), "--alpha-deg", "1", "--out", s(&out)],
        vec!["inject", s(input), "--alpha-deg", "1", "--out", s(&out)],
        vec!["dump", s(input), "--json", s(&json)],
    ];
    for args in runs {
        let err = fails(&args);
        for n in needles {
            assert!(err.contains(n), "mrualign {args:?}: `{n}` not in: {err}");
        }
    }
    let after: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(before, after, "a failed command left a file behind");
}

#[test]
fn truncated_files() {
    let Some(path) = data_file("EM302_0059.gsf") else {
        return;
    };
    let bytes = std::fs::read(&path).unwrap();
    let f = gsf::parse(&bytes, "x").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ping = &f.records[f.pings[20].record];
    for (cut, what) in
        [(ping.offset as usize + 300, "record data"), (ping.offset as usize + 5, "record size and identifier words")]
    {
        let input = dir.path().join("cut.gsf");
        std::fs::write(&input, &bytes[..cut]).unwrap();
        let record = format!("record {}", ping.index);
        every_command_fails(&input, dir.path(), &["truncated", what, &record, "cut.gsf"]);
    }
}

#[test]
fn bad_checksums_are_refused_and_good_ones_recomputed() {
    let Some(path) = data_file("gsfpy_test_data.gsf") else {
        return;
    };
    let f = gsf::read(&path).unwrap();
    let mut bytes = Vec::new();
    for r in &f.records {
        bytes.extend(gsf::frame_record(r.id_word, r.body(), true));
    }
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("checksummed.gsf");
    std::fs::write(&good, &bytes).unwrap();
    // With checksums intact, a correction recomputes them; our reader and libgsf verify them.
    let out = dir.path().join("corrected.gsf");
    ok(&["correct", s(&good), "--alpha-deg", "0.75", "--out", s(&out)]);
    let g = gsf::read(&out).unwrap();
    assert!(g.records.iter().all(|r| r.has_checksum()));
    assert_eq!(g.parameter("APPLIED_MRU_HEADING"), Some("+00.75"));
    gsfpy(&[&out]);
    std::fs::remove_file(&out).unwrap();
    // One flipped byte in a ping record's data.
    let c = gsf::parse(&bytes, "c").unwrap();
    let rec = &c.records[c.pings[2].record];
    bytes[rec.offset as usize + 12 + 40] ^= 0x10;
    let bad = dir.path().join("flipped.gsf");
    std::fs::write(&bad, &bytes).unwrap();
    let record = format!("record {}", rec.index);
    every_command_fails(&bad, dir.path(), &["bad checksum", &record, "flipped.gsf"]);
}

#[test]
fn counts_that_run_past_their_record() {
    let Some(path) = data_file("EX1604_0029.gsf") else {
        return;
    };
    let mut bytes = std::fs::read(&path).unwrap();
    let f = gsf::parse(&bytes, "x").unwrap();
    let dir = tempfile::tempdir().unwrap();
    // The attitude record's sample count (after the 8-byte base time), raised by 50.
    let att = &f.records[f.attitude[3].record];
    let at = att.offset as usize + att.header_len() + 8;
    let n = u16::from_be_bytes([bytes[at], bytes[at + 1]]) + 50;
    bytes[at..at + 2].copy_from_slice(&n.to_be_bytes());
    let input = dir.path().join("count.gsf");
    std::fs::write(&input, &bytes).unwrap();
    let record = format!("record {}", att.index);
    every_command_fails(&input, dir.path(), &["attitude measurement count", "runs past", &record]);
    // A ping's beam count larger than its arrays hold.
    let mut bytes = std::fs::read(&path).unwrap();
    let ping = &f.records[f.pings[5].record];
    let at = ping.offset as usize + ping.header_len() + 16;
    bytes[at..at + 2].copy_from_slice(&500u16.to_be_bytes());
    std::fs::write(&input, &bytes).unwrap();
    let record = format!("record {}", ping.index);
    every_command_fails(&input, dir.path(), &["runs past", &record, "beam count 500"]);
}

#[test]
fn fill_values_are_warnings_naming_the_record() {
    let Some(path) = data_file("EX1604_0029.gsf") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let j = dir.path().join("dump.json");
    let o = mrualign(&["dump", s(&path), "--json", s(&j)]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    let f = gsf::read(&path).unwrap();
    let with_fills: Vec<usize> =
        f.attitude.iter().filter(|a| a.samples.iter().any(|s| s.is_fill())).map(|a| a.record).collect();
    assert!(!with_fills.is_empty());
    for r in &with_fills {
        assert!(err.contains(&format!("record {r} ")) && err.contains("hold a fill value"), "record {r}: {err}");
    }
    assert!(err.contains("depth_corrector"), "the fill depth corrector is reported: {err}");
    // A replay skips the fill samples.
    let out = dir.path().join("replay.csv");
    ok(&["simulate", "--attitude-from", s(&path), "--out", s(&out), "--pings", "100", "--beams", "32"]);
    let line = mrualign::io::text::read_line(&out).unwrap();
    assert!(line.pings.roll.iter().all(|r| r.to_degrees().abs() < 30.0));
}

#[test]
fn garbage_missing_and_unwritable() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.gsf");
    std::fs::write(&junk, b"this is not a GSF file at all, only some text").unwrap();
    every_command_fails(&junk, dir.path(), &["junk.gsf", "record 0"]);
    let empty = dir.path().join("empty.gsf");
    std::fs::write(&empty, b"").unwrap();
    every_command_fails(&empty, dir.path(), &["empty.gsf", "no records"]);
    std::fs::remove_file(&junk).unwrap();
    std::fs::remove_file(&empty).unwrap();
    let err = fails(&["estimate", s(&dir.path().join("absent.gsf"))]);
    assert!(err.contains("absent.gsf"), "{err}");
    // A value the output format cannot hold names the ping and beam; no file is written.
    let out = dir.path().join("deep.gsf");
    let err = fails(&["simulate", "--out", s(&out), "--depth", "1e7", "--pings", "20", "--beams", "8"]);
    assert!(err.contains("ping 0") && err.contains("beam 0") && err.contains("depth"), "{err}");
    assert!(!out.exists());
    let err = fails(&["simulate", "--out", s(&dir.path().join("no/such/dir/x.gsf")), "--pings", "20"]);
    assert!(err.contains("x.gsf"), "{err}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
