//! The streaming correction (`gsf::correct_file`) against the in-memory one (`gsf::correct`),
//! the reference: the same bytes or the same error, on real files and on simulated ones laid
//! out in the ways that change what a stream must do (checksums, parameters after the pings,
//! no parameters record, parameters without the keys a correction sets); and a failing
//! correction leaves no output behind and an existing one as it was.

use crate::common::*;
use mrualign::correct::Correction;
use mrualign::io::gsf::{self, GsfError, StreamedCorrection};
use mrualign::sim::{simulate, SimConfig};
use std::path::{Path, PathBuf};

/// A simulated line as GSF, and variants of its layout: (name, bytes).
fn layouts(pings: usize) -> Vec<(&'static str, Vec<u8>)> {
    let s = simulate(&SimConfig { pings, beams: 40, alpha_deg: 1.2, ..Default::default() });
    let base = gsf::file_from_line(&s.recorded, "sim.gsf").unwrap();
    let f = gsf::parse(&base, "sim.gsf").unwrap();
    let records: Vec<&[u8]> = f.records.iter().map(|r| &r.bytes[..]).collect();
    assert_eq!(f.records[1].record_id(), 4, "the simulated file's parameters follow the header");
    let (header, params, rest) = (records[0], records[1], &records[2..]);
    let join = |parts: &[&[u8]]| parts.concat();
    let checksummed: Vec<u8> = f.records.iter().flat_map(|r| gsf::frame_record(r.id_word, r.body(), true)).collect();
    let late = [&[header][..], rest, &[params]].concat().concat();
    let applied_late = parameters_record(&["APPLIED_MRU_HEADING=+01.00"], false);
    let bare = parameters_record(&["REFERENCE TIME=1970/001 00:00:00"], false);
    let lever = parameters_record(&["APPLIED_TRANSDUCER_OFFSET=+01.00,+00.50,+02.00"], false);
    // A comment record whose data size is no multiple of four: a finding, not an error.
    let odd: &[u8] = &[0, 0, 0, 5, 0, 0, 0, 6, b'h', b'e', b'l', b'l', b'o'];
    let middle = rest.len() / 2;
    vec![
        ("plain.gsf", base.clone()),
        ("checksummed.gsf", checksummed),
        ("late_parameters.gsf", late),
        ("applied_late.gsf", join(&[&base, &applied_late])),
        ("no_parameters.gsf", join(&[&[header][..], rest].concat())),
        ("bare_parameters.gsf", join(&[&[header, &bare[..]][..], rest].concat())),
        ("two_parameters.gsf", join(&[&[header, params, &lever[..]][..], rest].concat())),
        ("odd_sizes.gsf", join(&[&[header, odd, params][..], &rest[..middle], &[odd], &rest[middle..]].concat())),
    ]
}

/// The corrections tried on every file.
fn corrections() -> Vec<Correction> {
    vec![
        Correction::alpha(1.5),
        Correction { alpha_deg: -0.7, roll_scale: 0.01, latency_s: 0.03, lever_arm_m: Some([1.0, 2.0, 3.0]) },
        Correction { alpha_deg: 0.0, lever_arm_m: Some([0.5, 0.0, 1.0]), ..Default::default() },
        Correction::alpha(0.0),
        Correction { alpha_deg: 0.8, latency_s: -0.02, ..Default::default() },
    ]
}

fn streamed(input: &Path, out: &Path, c: &Correction, force: bool) -> Result<StreamedCorrection, GsfError> {
    gsf::correct_file(input, out, c, force, &|_, _| {})
}

/// The streamed correction of `input` is the in-memory one: bytes, findings, or error.
fn assert_parity(input: &Path, out: &Path, c: &Correction, force: bool) -> Option<StreamedCorrection> {
    let memory = gsf::read(input).and_then(|f| Ok((gsf::correct(&f, c, force)?, f.warnings)));
    let _ = std::fs::remove_file(out);
    let stream = streamed(input, out, c, force);
    let what = format!("{} with {c:?}, force {force}", input.display());
    match (memory, stream) {
        (Ok((m, reader_warnings)), Ok(s)) => {
            let bytes = std::fs::read(out).unwrap();
            assert!(bytes == m.bytes, "{what}: the streamed file differs");
            assert_eq!(s.warnings, m.warnings, "{what}");
            let (mut a, mut b) = (s.reader_warnings.clone(), reader_warnings);
            a.sort();
            b.sort();
            assert_eq!(a, b, "{what}: reader warnings");
            assert_eq!((s.alpha_applied_deg, s.alpha_total_deg), (m.alpha_applied_deg, m.alpha_total_deg));
            assert_eq!((s.pings, s.valid_beams), (m.line.ping_count(), m.line.valid_beam_count()), "{what}");
            Some(s)
        }
        (Err(a), Err(b)) => {
            assert_eq!(a.to_string(), b.to_string(), "{what}");
            assert!(!out.exists(), "{what}: a failed correction left {}", out.display());
            None
        }
        (a, b) => panic!("{what}: in memory {:?}, streamed {:?}", a.err(), b.err()),
    }
}

#[test]
fn streamed_correction_of_simulated_layouts_is_the_in_memory_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.gsf");
    for (name, bytes) in layouts(700) {
        let input = dir.path().join(name);
        std::fs::write(&input, &bytes).unwrap();
        for c in corrections() {
            for force in [false, true] {
                let Some(s) = assert_parity(&input, &out, &c, force) else { continue };
                // One read where the parameters precede the pings and no latency is asked for.
                let late = name.contains("late");
                let want = if late || c.latency_s != 0.0 { 2 } else { 1 };
                assert_eq!(s.reads, want, "{name} with {c:?}");
            }
        }
    }
}

#[test]
fn streamed_correction_of_real_files_is_the_in_memory_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.gsf");
    for input in gsf_files() {
        for c in corrections() {
            assert_parity(&input, &out, &c, true);
        }
    }
}

#[test]
fn streamed_correction_of_a_large_simulated_file_is_the_in_memory_one() {
    // Several blocks of records, so that spans and scale factors cross block boundaries.
    let dir = tempfile::tempdir().unwrap();
    let s = simulate(&SimConfig { pings: 12_000, beams: 126, alpha_deg: 0.9, ..Default::default() });
    let input = dir.path().join("large.gsf");
    std::fs::write(&input, gsf::file_from_line(&s.recorded, "large.gsf").unwrap()).unwrap();
    assert!(std::fs::metadata(&input).unwrap().len() > 3 * (8 << 20));
    let out = dir.path().join("out.gsf");
    for c in [Correction::alpha(0.9), Correction { alpha_deg: 0.9, latency_s: 0.01, ..Default::default() }] {
        assert_parity(&input, &out, &c, false);
    }
    // A processing parameters record after the last ping: the one-pass correction learns
    // of it blocks after its correctors started, and starts again from a full first pass.
    let mut late = std::fs::read(&input).unwrap();
    late.extend(parameters_record(&["APPLIED_MRU_HEADING=+00.40"], false));
    let late_input = dir.path().join("late.gsf");
    std::fs::write(&late_input, &late).unwrap();
    let s = assert_parity(&late_input, &out, &Correction::alpha(0.9), true).unwrap();
    assert_eq!(s.reads, 2);
    // A ping broken in the middle of the file: the error of that record, no output.
    let f = gsf::parse(&late, "late.gsf").unwrap();
    let rec = &f.records[f.pings[f.pings.len() / 2].record];
    let mut broken = late.clone();
    let at = rec.offset as usize + rec.header_len() + 16;
    broken[at..at + 2].copy_from_slice(&500u16.to_be_bytes());
    let broken_input = dir.path().join("broken_middle.gsf");
    std::fs::write(&broken_input, &broken).unwrap();
    assert!(assert_parity(&broken_input, &out, &Correction::alpha(0.9), true).is_none());
}

/// The file with the last ping record's data changed after its checksum was made.
fn broken_at_the_end(dir: &Path) -> (PathBuf, usize) {
    let (_, bytes) = layouts(300).into_iter().find(|(n, _)| *n == "checksummed.gsf").unwrap();
    let f = gsf::parse(&bytes, "x").unwrap();
    let rec = &f.records[f.pings.last().unwrap().record];
    let mut bytes = bytes.clone();
    bytes[rec.offset as usize + 12 + 60] ^= 0x40;
    let input = dir.join("broken.gsf");
    std::fs::write(&input, &bytes).unwrap();
    (input, rec.index)
}

#[test]
fn a_failed_correction_leaves_no_output_and_an_existing_one_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let (input, record) = broken_at_the_end(dir.path());
    let out = dir.path().join("fixed.gsf");
    let e = streamed(&input, &out, &Correction::alpha(1.0), false).unwrap_err();
    let m = e.to_string();
    assert!(m.contains("bad checksum") && m.contains(&format!("record {record}")) && m.contains("broken.gsf"), "{m}");
    assert!(!out.exists());
    std::fs::write(&out, b"an earlier output").unwrap();
    assert!(streamed(&input, &out, &Correction::alpha(1.0), false).is_err());
    assert_eq!(std::fs::read(&out).unwrap(), b"an earlier output");
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "a temporary file was left behind: {names:?}");
    // The command line says the same and exits 1.
    let err = fails(&["correct", s(&input), "--alpha-deg", "1", "--out", s(&out)]);
    assert!(err.contains("bad checksum") && err.contains(&format!("record {record}")), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), b"an earlier output");
}

#[test]
fn errors_name_the_file_record_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let (_, bytes) = layouts(200).swap_remove(0);
    let f = gsf::parse(&bytes, "x").unwrap();
    let rec = &f.records[f.pings[150].record];
    let out = dir.path().join("out.gsf");
    // Truncated inside a ping.
    let cut = dir.path().join("cut.gsf");
    std::fs::write(&cut, &bytes[..rec.offset as usize + 100]).unwrap();
    let m = streamed(&cut, &out, &Correction::alpha(1.0), false).unwrap_err().to_string();
    let at = format!("record {} (byte offset {})", rec.index, rec.offset);
    assert!(m.contains("cut.gsf") && m.contains(&at) && m.contains("truncated") && m.contains("record data"), "{m}");
    // A beam count past the arrays.
    let mut b = bytes.clone();
    let pos = rec.offset as usize + rec.header_len() + 16;
    b[pos..pos + 2].copy_from_slice(&500u16.to_be_bytes());
    let count = dir.path().join("count.gsf");
    std::fs::write(&count, &b).unwrap();
    let m = streamed(&count, &out, &Correction::alpha(1.0), false).unwrap_err().to_string();
    assert!(m.contains(&at) && m.contains("beam count 500") && m.contains("runs past"), "{m}");
    assert!(!out.exists());
}

#[test]
fn the_command_line_streams_gsf_and_keeps_text_and_inject_working() {
    let dir = tempfile::tempdir().unwrap();
    let (_, bytes) = layouts(400).swap_remove(0);
    let input = dir.path().join("line.gsf");
    std::fs::write(&input, &bytes).unwrap();
    let out = dir.path().join("fixed.gsf");
    let o = mrualign(&["correct", s(&input), "--alpha-deg", "1.2", "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains('\u{1b}'), "no progress bar when stderr is not a terminal: {err}");
    let memory = gsf::correct(&gsf::read(&input).unwrap(), &Correction::alpha(1.2), false).unwrap();
    assert!(std::fs::read(&out).unwrap() == memory.bytes);
    let text = dir.path().join("fixed.csv");
    ok(&["correct", s(&input), "--alpha-deg", "1.2", "--out", s(&text)]);
    let line = mrualign::io::text::read_line(&text).unwrap();
    assert_eq!(line.ping_offsets, memory.line.ping_offsets);
    let injected = dir.path().join("injected.gsf");
    ok(&["inject", s(&input), "--alpha-deg", "0.5", "--out", s(&injected)]);
    assert_eq!(gsf::read(&injected).unwrap().pings.len(), 400);
}
