//! The streaming GSF reader against the in-memory one: chunks of any size concatenated are
//! `line_from_gsf`'s line (beam angles aside, see `io/gsf/stream.rs`), on real and simulated
//! files, and broken files fail with the error `gsf::read` gives. The one-pass read
//! (`gsf::read_whole`) gives what a stream after a full first pass gives: the same line, the
//! same findings in the same order, the same error.

use crate::common::*;
use mrualign::io::gsf::{self, GsfError, GsfLineStream, LineChunk};
use mrualign::sim::{simulate, SimConfig};
use mrualign::survey::Line;
use std::path::{Path, PathBuf};

/// A simulated line written as GSF, as `mrualign simulate --out X.gsf` writes it.
fn simulated(dir: &Path, name: &str, cfg: &SimConfig) -> PathBuf {
    let s = simulate(cfg);
    let path = dir.join(name);
    std::fs::write(&path, gsf::file_from_line(&s.recorded, name).unwrap()).unwrap();
    path
}

/// `b` appended to `a`: ping arrays, beams, offsets shifted.
fn append(a: &mut Line, b: &Line) {
    let (p, q) = (&mut a.pings, &b.pings);
    for (x, y) in [
        (&mut p.time_s, &q.time_s),
        (&mut p.roll, &q.roll),
        (&mut p.pitch, &q.pitch),
        (&mut p.heave_m, &q.heave_m),
        (&mut p.heading, &q.heading),
    ] {
        x.extend_from_slice(y);
    }
    for (x, y) in [(&mut p.latitude_deg, &q.latitude_deg), (&mut p.longitude_deg, &q.longitude_deg)] {
        x.as_mut().unwrap().extend_from_slice(y.as_ref().unwrap());
    }
    let shift = a.beams.depth_m.len();
    a.ping_offsets.extend(b.ping_offsets.iter().skip(1).map(|o| o + shift));
    let (x, y) = (&mut a.beams, &b.beams);
    for (u, v) in [(&mut x.along_m, &y.along_m), (&mut x.across_m, &y.across_m), (&mut x.depth_m, &y.depth_m)] {
        u.extend_from_slice(v);
    }
    x.valid.extend_from_slice(&y.valid);
    assert!(y.beam_angle_deg.is_none(), "the stream leaves beam angles out");
    match (x.travel_time_s.as_mut(), &y.travel_time_s) {
        (Some(u), Some(v)) => u.extend_from_slice(v),
        _ => x.travel_time_s = None,
    }
}

/// Every chunk of the file, `max_pings` at a time, concatenated; and the stream at its end.
fn read_all(path: &Path, max_pings: usize) -> Result<(LineChunk, GsfLineStream), GsfError> {
    let mut s = GsfLineStream::open(path)?;
    let mut all: Option<LineChunk> = None;
    let mut next = 0;
    while let Some(c) = s.next_chunk(max_pings)? {
        assert_eq!(c.first_ping, next);
        assert!(c.line.ping_count() >= 1 && c.line.ping_count() <= max_pings);
        c.line.validate_shape().unwrap();
        next += c.line.ping_count();
        match all.as_mut() {
            None => all = Some(c),
            Some(a) => {
                append(&mut a.line, &c.line);
                a.vertical_offset_m.extend(c.vertical_offset_m);
                a.attitude_fill.extend(c.attitude_fill);
            }
        }
    }
    assert_eq!(next, s.ping_count());
    assert!(s.next_chunk(max_pings)?.is_none(), "the end stays the end");
    let empty = LineChunk { first_ping: 0, line: Line::default(), vertical_offset_m: vec![], attitude_fill: vec![] };
    Ok((all.unwrap_or(empty), s))
}

/// The stream's line equals the in-memory reader's, chunk size by chunk size.
fn assert_stream_matches(path: &Path) {
    let f = gsf::read(path).unwrap();
    let want = gsf::line_from_gsf(&f).unwrap();
    let mut want_line = want.line.clone();
    want_line.beams.beam_angle_deg = None;
    for max_pings in [1, 7, 1000] {
        let (got, s) = read_all(path, max_pings).unwrap();
        assert_eq!(s.ping_count(), f.pings.len());
        assert_eq!(s.lever_arm_m(), want.line.lever_arm_m);
        assert_eq!(s.applied_alpha_deg(), want.applied_alpha_deg);
        assert_eq!(s.mru_offset_m(), want.mru_offset_m);
        if f.pings.is_empty() {
            continue;
        }
        assert!(got.line == want_line, "{}: chunks of {max_pings}: the lines differ", path.display());
        assert_eq!(got.vertical_offset_m, want.vertical_offset_m);
        assert_eq!(got.attitude_fill, want.attitude_fill);
        assert_eq!(s.warnings(), &want.warnings[..], "{}", path.display());
        let mut a = s.reader_warnings().to_vec();
        let mut b = f.warnings.clone();
        a.sort();
        b.sort();
        assert_eq!(a, b, "{}: reader warnings", path.display());
    }
    // Positions only, in one piece, as an estimate reads a line: the same line without its
    // travel times.
    if !f.pings.is_empty() {
        let mut s = GsfLineStream::open(path).unwrap().positions_only();
        let got = s.next_chunk(usize::MAX).unwrap().unwrap();
        assert!(s.next_chunk(usize::MAX).unwrap().is_none());
        assert!(want_line.beams.travel_time_s.is_some(), "{}: no travel times to leave out", path.display());
        let mut positions = want_line.clone();
        positions.beams.travel_time_s = None;
        assert!(got.line == positions, "{}: positions only: the lines differ", path.display());
    }
}

#[test]
fn chunks_of_real_files_are_the_in_memory_line() {
    for path in gsf_files() {
        assert_stream_matches(&path);
    }
}

#[test]
fn chunks_of_simulated_files_are_the_in_memory_line() {
    let dir = tempfile::tempdir().unwrap();
    for (name, cfg) in [
        ("plain.gsf", SimConfig { pings: 2500, beams: 64, ..Default::default() }),
        ("rolling.gsf", SimConfig { pings: 777, beams: 126, alpha_deg: 1.5, roll_scale: 0.02, ..Default::default() }),
        ("one.gsf", SimConfig { pings: 1, beams: 5, ..Default::default() }),
    ] {
        assert_stream_matches(&simulated(dir.path(), name, &cfg));
    }
    // Records whose data size is no multiple of four: findings of the reader, reported once.
    let path = simulated(dir.path(), "odd.gsf", &SimConfig { pings: 40, beams: 8, ..Default::default() });
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.extend([0, 0, 0, 5, 0, 0, 0, 6, b'h', b'e', b'l', b'l', b'o']);
    std::fs::write(&path, &bytes).unwrap();
    assert!(gsf::read(&path).unwrap().warnings.iter().any(|w| w.contains("not a multiple of four")));
    assert_stream_matches(&path);
}

/// `gsf::read` then `line_from_gsf`, and the stream read to its end, on the same bytes: the
/// same error (message and all) or the same line.
fn assert_same_outcome(path: &Path) {
    assert_same_outcome_in_chunks(path, 5)
}

/// [`assert_same_outcome`] with the stream read `max_pings` at a time.
fn assert_same_outcome_in_chunks(path: &Path, max_pings: usize) {
    let memory = gsf::read(path).and_then(|f| gsf::line_from_gsf(&f));
    let streamed = read_all(path, max_pings);
    let whole = gsf::read_whole(path, false);
    match (&memory, streamed) {
        (Ok(m), Ok((s, _))) => {
            let mut l = m.line.clone();
            l.beams.beam_angle_deg = None;
            if l.ping_count() > 0 {
                assert!(s.line == l, "{}", path.display());
            }
        }
        (Err(a), Err(b)) => {
            assert_eq!(a.to_string(), b.to_string());
            assert_eq!(a.record(), b.record());
        }
        (a, b) => panic!(
            "{}: in memory {:?}, streamed {:?}",
            path.display(),
            a.as_ref().err(),
            b.err().map(|e| e.to_string())
        ),
    }
    match (memory, whole) {
        (Ok(m), Ok((w, _))) => {
            let mut l = m.line;
            l.beams.beam_angle_deg = None;
            if l.ping_count() > 0 {
                assert!(w == Some(l), "{}: read whole", path.display());
            }
        }
        (Err(a), Err(b)) => {
            assert_eq!(a.to_string(), b.to_string(), "read whole");
            assert_eq!(a.record(), b.record());
        }
        (a, b) => {
            panic!("{}: in memory {:?}, read whole {:?}", path.display(), a.err(), b.err().map(|e| e.to_string()))
        }
    }
}

/// A stream after a full first pass read to its end in one chunk: its line and its
/// findings (`warnings`, then `reader_warnings`), in order.
fn full_read(path: &Path) -> (Option<Line>, Vec<String>) {
    let mut s = GsfLineStream::open(path).unwrap();
    let line = s.next_chunk(usize::MAX).unwrap().map(|c| c.line);
    assert!(s.next_chunk(usize::MAX).unwrap().is_none());
    (line, s.warnings().iter().chain(s.reader_warnings()).cloned().collect())
}

/// A speculative stream read to its end, `max_pings` at a time, as `read_whole` reads it:
/// its line, its findings in order, and whether it asked to be read again.
fn speculative_read(path: &Path, max_pings: usize) -> (Option<Line>, Vec<String>, bool) {
    let mut s = GsfLineStream::open_speculative(path).unwrap();
    let mut line: Option<Line> = None;
    while let Some(c) = s.next_chunk(max_pings).unwrap() {
        match line.as_mut() {
            Some(l) => append(l, &c.line),
            None => line = Some(c.line),
        }
    }
    let warnings = s.warnings().iter().chain(s.reader_warnings()).cloned().collect();
    if !s.restart_needed() {
        assert_eq!(s.ping_count(), line.as_ref().map_or(0, |l| l.ping_count()), "the pings counted along the way");
    }
    (line, warnings, s.restart_needed())
}

/// Files laid out in the ways that change what a read in one pass must do: findings of the
/// framing and of other records before and after the first ping, checksums, and processing
/// parameters after the first ping (which must send the read back to a full first pass).
#[test]
fn a_read_in_one_pass_is_the_read_after_a_full_first_pass() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(&SimConfig { pings: 3000, beams: 126, alpha_deg: 1.2, ..Default::default() });
    let base = gsf::file_from_line(&sim.recorded, "sim.gsf").unwrap();
    assert!(base.len() > 2 * (2 << 20), "{} bytes: fewer than three blocks", base.len());
    let f = gsf::parse(&base, "sim.gsf").unwrap();
    let records: Vec<&[u8]> = f.records.iter().map(|r| &r.bytes[..]).collect();
    assert_eq!(f.records[1].record_id(), 4, "the simulated file's parameters follow the header");
    let (header, params, rest) = (records[0], records[1], &records[2..]);
    let checksummed: Vec<u8> = f.records.iter().flat_map(|r| gsf::frame_record(r.id_word, r.body(), true)).collect();
    let lever = parameters_record(&["APPLIED_TRANSDUCER_OFFSET=+01.00,+00.50,+02.00"], false);
    // A comment record whose data size is no multiple of four: a finding, not an error.
    let odd: &[u8] = &[0, 0, 0, 5, 0, 0, 0, 6, b'h', b'e', b'l', b'l', b'o'];
    let (near, far) = (10, rest.len() * 3 / 4);
    let layouts: Vec<(&str, Vec<u8>, bool)> = vec![
        ("plain.gsf", base.clone(), false),
        ("checksummed.gsf", checksummed, false),
        (
            "findings.gsf",
            [&[header, odd, params][..], &rest[..near], &[odd, header], &rest[near..far], &[odd], &rest[far..]]
                .concat()
                .concat(),
            false,
        ),
        ("late_lever.gsf", [&[header, params][..], &rest[..far], &[&lever[..]], &rest[far..]].concat().concat(), true),
        ("late_same.gsf", [&[header, params][..], &rest[..near], &[params], &rest[near..]].concat().concat(), true),
        ("no_parameters.gsf", [&[header][..], rest].concat().concat(), false),
    ];
    for (name, bytes, restarts) in layouts {
        let path = dir.path().join(name);
        std::fs::write(&path, &bytes).unwrap();
        let (line, warnings) = full_read(&path);
        assert!(line.as_ref().is_some_and(|l| l.ping_count() == 3000), "{name}");
        assert_eq!(GsfLineStream::open(&path).unwrap().parameters_precede_pings(), !restarts, "{name}");
        if name == "findings.gsf" {
            let found = |what: &str| warnings.iter().filter(|w| w.contains(what)).count();
            assert_eq!((found("not a multiple of four"), found("a second header")), (3, 1), "{name}: {warnings:?}");
        }
        for max_pings in [usize::MAX, 1000] {
            let (l, w, restart) = speculative_read(&path, max_pings);
            assert_eq!(restart, restarts, "{name}");
            if !restarts {
                assert!(l == line, "{name}: the line read in one pass differs");
                assert_eq!(w, warnings, "{name}: the findings read in one pass");
            }
        }
        let (l, w) = gsf::read_whole(&path, false).unwrap();
        assert!(l == line, "{name}: read_whole's line differs");
        assert_eq!(w, warnings, "{name}: read_whole's findings");
    }
    // The real files, whatever their layout.
    for path in gsf_files() {
        let (line, warnings) = full_read(&path);
        assert_eq!(gsf::read_whole(&path, false).unwrap(), (line, warnings), "{}", path.display());
    }
}

fn next(state: &mut u64) -> u64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    state.wrapping_mul(0x2545_F491_4F6C_DD1D)
}

/// A file of several blocks read in chunks that span blocks (a piece is decoded while the
/// one before it is added): a file cut, or a ping broken, in a later block fails as in
/// memory, with the same error, and an intact one gives the same line.
#[test]
fn faults_in_later_blocks_fail_as_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulated(dir.path(), "long.gsf", &SimConfig { pings: 2500, beams: 126, ..Default::default() });
    let bytes = std::fs::read(&sim).unwrap();
    assert!(bytes.len() > 3 * (2 << 20), "{} bytes: fewer than four blocks", bytes.len());
    let path = dir.path().join("broken.gsf");
    let mut state = 0x0FED_CBA9_8765_4321u64;
    let mut errors = 0;
    for k in 0..60 {
        let mut b = bytes.clone();
        let pos = bytes.len() / 3 + (next(&mut state) as usize) % (bytes.len() * 2 / 3);
        if k % 4 == 0 {
            b.truncate(pos);
        } else {
            b[pos] ^= (next(&mut state) as u8) | 1;
        }
        std::fs::write(&path, &b).unwrap();
        errors += usize::from(gsf::read(&path).and_then(|f| gsf::line_from_gsf(&f)).is_err());
        for max_pings in [usize::MAX, 1000] {
            assert_same_outcome_in_chunks(&path, max_pings);
        }
    }
    assert!(errors >= 15, "{errors} of 60 faults were errors");
    assert_same_outcome_in_chunks(&sim, usize::MAX);
}

#[test]
fn truncated_and_corrupted_files_fail_as_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulated(dir.path(), "sim.gsf", &SimConfig { pings: 30, beams: 12, ..Default::default() });
    let mut sources = vec![std::fs::read(&sim).unwrap()];
    if let Some(p) = data_file("gsfpy_test_data.gsf") {
        let f = gsf::read(&p).unwrap();
        // With checksums on every record, so that flipped bytes are found as such.
        sources.push(f.records.iter().flat_map(|r| gsf::frame_record(r.id_word, r.body(), true)).collect());
        sources.push(f.to_bytes());
    }
    let path = dir.path().join("broken.gsf");
    let mut state = 0x0123_4567_89AB_CDEFu64;
    let (mut errors, mut cases) = (0, 0);
    for bytes in &sources {
        let step = (bytes.len() / 300).max(1);
        for cut in (0..bytes.len()).step_by(step) {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            assert_same_outcome(&path);
            cases += 1;
        }
        for pos in (0..bytes.len()).step_by(step) {
            let mut b = bytes.clone();
            b[pos] ^= (next(&mut state) as u8) | 1;
            std::fs::write(&path, &b).unwrap();
            errors += usize::from(gsf::read(&path).is_err());
            assert_same_outcome(&path);
            cases += 1;
        }
    }
    assert!(errors > 10, "{errors} of {cases} corruptions were errors");
}

#[test]
fn errors_name_the_file_record_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulated(dir.path(), "named.gsf", &SimConfig { pings: 20, beams: 8, ..Default::default() });
    let bytes = std::fs::read(&sim).unwrap();
    let f = gsf::parse(&bytes, "x").unwrap();
    let rec = &f.records[f.pings[12].record];
    let path = dir.path().join("cut.gsf");
    std::fs::write(&path, &bytes[..rec.offset as usize + 40]).unwrap();
    let e = GsfLineStream::open(&path).unwrap_err();
    let m = e.to_string();
    assert!(m.contains("cut.gsf") && m.contains(&format!("record {}", rec.index)) && m.contains("record data"), "{m}");
    assert!(m.contains(&format!("byte offset {}", rec.offset)), "{m}");
    // A beam count past the arrays: found when the stream reaches the ping.
    let mut b = bytes.clone();
    let at = rec.offset as usize + rec.header_len() + 16;
    b[at..at + 2].copy_from_slice(&500u16.to_be_bytes());
    std::fs::write(&path, &b).unwrap();
    let mut s = GsfLineStream::open(&path).unwrap();
    let first = s.next_chunk(10).unwrap().unwrap();
    assert_eq!(first.line.ping_count(), 10);
    let m = s.next_chunk(10).unwrap_err().to_string();
    assert!(m.contains(&format!("record {}", rec.index)) && m.contains("beam count 500"), "{m}");
    assert!(s.next_chunk(10).is_err(), "a failed stream stays failed");
    assert!(GsfLineStream::open(&dir.path().join("absent.gsf")).unwrap_err().to_string().contains("absent.gsf"));
}
