//! GSF ↔ Line: the conventions at the boundary, the lever arm and applied heading, edits
//! beyond the beam arrays, and the streaming correction where scale factor offsets must move.

use super::*;
use crate::correct::Correction;
use crate::geometry::{vessel_from_mru, RollPitch};

const LEVER_PARAMS: [&str; 3] = [
    "APPLIED_TRANSDUCER_OFFSET=+06.19,+01.80,+06.86",
    "APPLIED_MRU_OFFSET=+01.00,+00.50,-00.50",
    "APPLIED_MRU_HEADING=+00.00",
];

/// `full_ping` with the ping flags and depth corrector replaced.
fn ping_with(flags: u16, depth_corrector_cm: i32) -> Vec<u8> {
    let mut b = full_ping(true);
    b[20..22].copy_from_slice(&flags.to_be_bytes());
    b[26..30].copy_from_slice(&depth_corrector_cm.to_be_bytes());
    b
}

fn conventions_file(params: &[&str]) -> Vec<u8> {
    let mut records = Vec::new();
    if !params.is_empty() {
        records.push((4, params_body(params)));
    }
    records.extend([
        (2, full_ping(true)),
        // Ignore-ping bit, GPS vertical control: depth corrector 1.5 m plus GPS tide -0.3 m.
        (2, ping_with(0x2001, 150)),
        // A ping with no beam arrays at all.
        (2, ping_header(3, true)),
    ]);
    file("GSF-v03.09", &records, false)
}

#[test]
fn line_conventions_at_the_boundary() {
    let f = parse(&conventions_file(&LEVER_PARAMS), "conv.gsf").unwrap();
    let r = line_from_gsf(&f).unwrap();
    let l = &r.line;
    assert_eq!(l.ping_count(), 3);
    assert_eq!(l.ping_offsets, vec![0, 3, 6, 6], "the ping without arrays has no beams");
    // Lever arm: transducer offset minus MRU offset, ship frame.
    for (a, b) in l.lever_arm_m.iter().zip([5.19, 1.30, 7.36]) {
        assert!((a - b).abs() < 1e-12, "{:?}", l.lever_arm_m);
    }
    // Heave positive up; roll and pitch in radians with GSF's signs.
    assert!((l.pings.heave_m[0] - 0.37).abs() < 1e-12);
    assert!((l.pings.roll[0] - 2.5f64.to_radians()).abs() < 1e-12);
    assert!((l.pings.pitch[0] + 1.5f64.to_radians()).abs() < 1e-12);
    assert!((l.pings.heading[0] - 359.99f64.to_radians()).abs() < 1e-12);
    // Depth: the fill depth corrector counts 0, the tide corrector -0.12 m is taken off.
    assert_eq!(r.vertical_offset_m[0], -0.12);
    assert!((l.beams.depth_m[0] - 1000.62).abs() < 1e-9);
    // GPS vertical control: the GPS tide corrector instead of the tide corrector.
    assert!((r.vertical_offset_m[1] - 1.2).abs() < 1e-12);
    assert!((l.beams.depth_m[3] - (1000.5 - 1.2)).abs() < 1e-9);
    // Beam flag bit 0 and ping flag bit 0 make beams invalid; 0x20 alone does not.
    assert_eq!(l.beams.valid, vec![true, false, true, false, false, false]);
    assert_eq!(l.beams.along_m[..3], [-0.01, 0.02, -0.03]);
    assert!(!r.beam_angle_negated);
    assert_eq!(l.beams.beam_angle_deg.as_ref().unwrap()[..3], [-60.0, 0.0, 60.0]);
    let w = r.warnings.join("\n");
    assert!(w.contains("no depth or across-track array") && w.contains("record 4"), "{w}");
    assert!(w.contains("fill value 99.99"), "{w}");
    // Writing the line back unchanged changes no byte.
    let edits = line_edits(&f, &r, l).unwrap();
    assert_eq!(edits.len(), 2);
    let out = encode(&f, &Edits { pings: edits, ..Default::default() }).unwrap();
    assert_eq!(out, f.to_bytes());
}

#[test]
fn unknown_lever_arm_and_port_positive_beam_angles() {
    let mut b = full_ping(true);
    // Beam angles +60, 0, -60 against across-track -5, 0, 5: positive to port.
    let pos = b.len() - (4 + 8) - (4 + 6) - (4 + 3) - (4 + 5) - 6;
    b[pos..pos + 6].copy_from_slice(&be_values(&[6000, 0, -6000], 2));
    let f = parse(
        &file("GSF-v03.09", &[(4, params_body(&["APPLIED_TRANSDUCER_OFFSET=UNKNWN,UNKNWN,UNKNWN"])), (2, b)], false),
        "p.gsf",
    )
    .unwrap();
    assert_eq!(f.pings[0].beam_angle, Some(vec![60.0, 0.0, -60.0]));
    let r = line_from_gsf(&f).unwrap();
    assert!(r.beam_angle_negated);
    assert_eq!(r.line.beams.beam_angle_deg, Some(vec![-60.0, 0.0, 60.0]));
    assert_eq!(r.line.lever_arm_m, [0.0; 3]);
    assert!(r.warnings.iter().any(|w| w.contains("--lever")), "{:?}", r.warnings);
    assert_eq!(parse_offset_triplet("+05.30,- 01.20,+03.62,+05.28,+01.76,+03.68"), Some([5.3, -1.2, 3.62]));
    assert_eq!(parse_offset_triplet("UNKNWN,UNKNWN,UNKNWN"), None);
}

#[test]
fn applied_heading_is_read_and_guarded() {
    let params = ["APPLIED_MRU_HEADING=+02.00", "APPLIED_TRANSDUCER_OFFSET=+00.00,+00.00,+00.00"];
    let f = parse(&conventions_file(&params), "a.gsf").unwrap();
    let r = line_from_gsf(&f).unwrap();
    assert_eq!(r.applied_alpha_deg, 2.0);
    // The header holds the MRU's measurement; the line the vessel attitude the beams agree with.
    let v = vessel_from_mru(RollPitch::from_deg(2.5, -1.5), 2f64.to_radians());
    assert!((r.line.pings.roll[0] - v.roll).abs() < 1e-12 && (r.line.pings.pitch[0] - v.pitch).abs() < 1e-12);
    let c = Correction::alpha(1.0);
    let e = correct(&f, &c, false).unwrap_err();
    let m = e.to_string();
    assert!(m.contains("APPLIED_MRU_HEADING=+02.00") && m.contains("--force-reapply") && m.contains("a.gsf"), "{m}");
    let done = correct(&f, &c, true).unwrap();
    assert_eq!(done.alpha_total_deg, 3.0);
    let g = parse(&done.bytes, "a.gsf").unwrap();
    assert_eq!(g.parameter("APPLIED_MRU_HEADING"), Some("+03.00"));
    // Heading offsets written as 0..360 read as small angles.
    let f = parse(&conventions_file(&["APPLIED_MRU_HEADING=+359.88"]), "w.gsf").unwrap();
    assert!((line_from_gsf(&f).unwrap().applied_alpha_deg + 0.12).abs() < 1e-9);
    let f = parse(&conventions_file(&["APPLIED_MRU_HEADING=sideways"]), "w.gsf").unwrap();
    assert!(line_from_gsf(&f).unwrap_err().to_string().contains("record 1"));
}

#[test]
fn correct_records_alpha_where_the_file_had_no_such_parameter() {
    let c = Correction { alpha_deg: 1.234, lever_arm_m: Some([1.0, 2.0, 3.004]), ..Default::default() };
    // A parameters record without the keys: they are appended to it.
    let f = parse(&conventions_file(&["REFERENCE TIME=1970/001 00:00:00"]), "m.gsf").unwrap();
    let done = correct(&f, &c, false).unwrap();
    assert_eq!(done.alpha_applied_deg, 1.23);
    let g = parse(&done.bytes, "m.gsf").unwrap();
    assert_eq!(g.parameter("APPLIED_MRU_HEADING"), Some("+01.23"));
    assert_eq!(g.parameter("APPLIED_TRANSDUCER_OFFSET"), Some("+01.00,+02.00,+03.00"));
    assert_eq!(g.parameter("REFERENCE TIME"), Some("1970/001 00:00:00"));
    assert_eq!(line_from_gsf(&g).unwrap().line.lever_arm_m, [1.0, 2.0, 3.0]);
    // No parameters record at all: one is added after the header record.
    let f = parse(&conventions_file(&[]), "n.gsf").unwrap();
    let g = parse(&correct(&f, &c, false).unwrap().bytes, "n.gsf").unwrap();
    assert_eq!(g.records[1].record_id(), 4);
    assert_eq!(g.records.len(), f.records.len() + 1);
    assert_eq!(g.parameter("APPLIED_MRU_HEADING"), Some("+01.23"));
    // Setting a parameter to the value it has leaves its record as it is.
    let f = parse(&sample_file(true), "s.gsf").unwrap();
    let out = encode_with_edits(&f, &[], &[("APPLIED_MRU_HEADING".into(), "+00.00".into())]).unwrap();
    assert_eq!(out, f.to_bytes());
}

/// Two pings of two beams: the first carries scale factors for depth (2-byte unsigned at
/// 0.01 m from 1000 m), the second inherits them.
fn inherited_scale_file(with_checksum: bool) -> Vec<u8> {
    let mut a = ping_header(2, true);
    a.extend(scale_factors(&[(1, 0x20, 100, -1000), (2, 0x20, 100, 0)]));
    a.extend(sub(1, &be_values(&[5_000, 6_000], 2)));
    a.extend(sub(2, &be_values(&[-100, 100], 2)));
    let mut b = ping_header(2, true);
    b.extend(sub(1, &be_values(&[7_000, 8_000], 2)));
    b.extend(sub(2, &be_values(&[-100, 100], 2)));
    file("GSF-v03.09", &[(2, a), (2, b)], with_checksum)
}

#[test]
fn offsets_widen_where_values_move_past_the_field() {
    for ck in [false, true] {
        let f = parse(&inherited_scale_file(ck), "w.gsf").unwrap();
        assert_eq!(f.pings[1].depth, Some(vec![1070.0, 1080.0]));
        let edit = PingEdit { ping: 1, depth_m: Some(vec![999.5, 1080.0]), ..Default::default() };
        // Strict: an error naming ping and beam.
        let e = encode_with_edits(&f, std::slice::from_ref(&edit), &[]).unwrap_err();
        assert!(matches!(e, GsfError::ValueOutOfRange { ping: 1, beam: 0, .. }), "{e}");
        // Widening: the first ping's entry moves to an offset of -999, both pings re-encoded.
        let out = encode(&f, &Edits { pings: vec![edit], widen_offsets: true, ..Default::default() }).unwrap();
        let g = parse(&out, "w.gsf").unwrap();
        assert_eq!(g.pings[0].depth, Some(vec![1050.0, 1060.0]));
        assert_eq!(g.pings[1].depth, Some(vec![999.5, 1080.0]));
        assert_eq!(g.pings[0].scale_factors[&1].offset, -999);
        assert_eq!(g.pings[0].across_track, f.pings[0].across_track);
        assert_eq!(out.len(), f.to_bytes().len());
        // A span wider than the field holds at this multiplier cannot be helped.
        let edit = PingEdit { ping: 1, depth_m: Some(vec![999.0, 1700.0]), ..Default::default() };
        let e = encode(&f, &Edits { pings: vec![edit], widen_offsets: true, ..Default::default() }).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("ping 1") && m.contains("beam 0") && m.contains("no offset"), "{m}");
    }
}

#[test]
fn header_and_attitude_edits_in_place() {
    for ck in [false, true] {
        let f = parse(&sample_file(ck), "h.gsf").unwrap();
        let edits = Edits {
            ping_attitude: vec![PingAttitudeEdit { ping: 0, roll_deg: -3.214, pitch_deg: 4.5 }],
            attitude: vec![AttitudeEdit {
                record: 0,
                roll_pitch_deg: vec![Some((1.25, -0.5)), None, Some((0.0, 0.01))],
            }],
            ..Default::default()
        };
        let out = encode(&f, &edits).unwrap();
        assert_eq!(out.len(), f.to_bytes().len());
        let g = parse(&out, "h.gsf").unwrap();
        assert_eq!((g.pings[0].roll, g.pings[0].pitch), (-3.21, 4.5));
        assert_eq!((g.pings[0].heave, g.pings[0].depth.clone()), (f.pings[0].heave, f.pings[0].depth.clone()));
        let s = &g.attitude[0].samples;
        assert_eq!((s[0].roll, s[0].pitch, s[0].heave, s[0].heading), (1.25, -0.5, 0.37, 90.0));
        assert_eq!(s[1], f.attitude[0].samples[1], "a None sample (here a fill) is left alone");
        assert_eq!((s[2].roll, s[2].pitch), (0.0, 0.01));
        for i in [0usize, 1, 4, 5] {
            assert_eq!(f.records[i].bytes, g.records[i].bytes);
        }
        let bad =
            Edits { attitude: vec![AttitudeEdit { record: 0, roll_pitch_deg: vec![None] }], ..Default::default() };
        assert!(encode(&f, &bad).unwrap_err().to_string().contains("3 samples"));
    }
}

#[test]
fn a_line_written_as_gsf_reads_back() {
    let s = crate::sim::simulate(&crate::sim::SimConfig { pings: 30, beams: 16, ..Default::default() });
    let line = &s.recorded;
    let bytes = file_from_line(line, "sim.gsf").unwrap();
    let f = parse(&bytes, "sim.gsf").unwrap();
    assert!(f.warnings.is_empty(), "{:?}", f.warnings);
    assert_eq!(f.version, "GSF-v03.09");
    assert_eq!(f.attitude.iter().map(|a| a.samples.len()).sum::<usize>(), 30);
    let r = line_from_gsf(&f).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    let back = &r.line;
    assert_eq!(back.ping_offsets, line.ping_offsets);
    assert_eq!(back.beams.valid, line.beams.valid);
    assert_eq!(back.lever_arm_m, line.lever_arm_m);
    let close = |a: &[f64], b: &[f64], tol: f64, what: &str| {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= tol, "{what}[{i}]: {x} vs {y}");
        }
    };
    let rad = 0.005f64.to_radians() + 1e-12;
    close(&back.pings.time_s, &line.pings.time_s, 1e-6, "time");
    close(&back.pings.roll, &line.pings.roll, rad, "roll");
    close(&back.pings.pitch, &line.pings.pitch, rad, "pitch");
    close(&back.pings.heave_m, &line.pings.heave_m, 0.005 + 1e-12, "heave");
    close(&back.beams.depth_m, &line.beams.depth_m, 0.0005 + 1e-9, "depth");
    close(&back.beams.across_m, &line.beams.across_m, 0.0005 + 1e-9, "across");
    close(&back.beams.along_m, &line.beams.along_m, 0.0005 + 1e-9, "along");
    close(
        back.beams.beam_angle_deg.as_ref().unwrap(),
        line.beams.beam_angle_deg.as_ref().unwrap(),
        0.005 + 1e-9,
        "angle",
    );
    close(back.beams.travel_time_s.as_ref().unwrap(), line.beams.travel_time_s.as_ref().unwrap(), 5e-7 + 1e-12, "tt");
    // A value the format cannot hold names the ping and beam.
    let mut bad = line.clone();
    bad.beams.across_m[16 * 3 + 5] = 1e7;
    let e = file_from_line(&bad, "bad.gsf").unwrap_err();
    assert!(matches!(e, GsfError::ValueOutOfRange { ping: 3, beam: 5, .. }), "{e}");
}

#[test]
fn corrupted_files_never_panic_the_line_functions() {
    let bytes = conventions_file(&LEVER_PARAMS);
    let mut state = 0x0BAD_5EED_1234_5678u64;
    for pos in 0..bytes.len() {
        for _ in 0..3 {
            let mut b = bytes.clone();
            b[pos] = next(&mut state) as u8;
            if let Ok(f) = parse(&b, "c.gsf") {
                if let Ok(r) = line_from_gsf(&f) {
                    let _ = line_edits(&f, &r, &r.line);
                }
                let _ = correct(&f, &Correction::alpha(1.0), true);
                let _ = inject(&f, -2.0, Some([1.0, 1.0, 1.0]));
                let _ = attitude_series(&f);
            }
        }
    }
}

// ---- The streaming correction where scale factor offsets must move ----

/// A two-beam ping with 2-byte depths stored at 0.01 m from 1000 m (its own scale factors
/// where `defines`, else those of an earlier ping) and pitch `pitch_centi_deg`.
fn shallow_field_ping(depths_cm: [i64; 2], defines: bool, pitch_centi_deg: i16) -> Vec<u8> {
    let mut p = ping_header(2, true);
    p[32..34].copy_from_slice(&pitch_centi_deg.to_be_bytes());
    if defines {
        p.extend(scale_factors(&[(1, 0x20, 100, -1000), (2, 0x20, 100, 0)]));
    }
    p.extend(sub(1, &be_values(&depths_cm, 2)));
    p.extend(sub(2, &be_values(&[-100, 100], 2)));
    p
}

/// The in-memory and the streaming correction of `bytes` with a lever arm that moves the
/// depths by about 1.3 m: the same bytes or the same error; the streamed result.
fn streamed_against_memory(bytes: &[u8], c: &Correction) -> Result<StreamedCorrection, GsfError> {
    let dir = tempfile::tempdir().unwrap();
    let (input, out) = (dir.path().join("shallow.gsf"), dir.path().join("out.gsf"));
    std::fs::write(&input, bytes).unwrap();
    let memory = read(&input).and_then(|f| correct(&f, c, false));
    let streamed = correct_file(&input, &out, c, false, &|_, _| {});
    match (&memory, &streamed) {
        (Ok(m), Ok(_)) => assert!(std::fs::read(&out).unwrap() == m.bytes, "the streamed file differs"),
        (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
        (a, b) => panic!("in memory {:?}, streamed {:?}", a.as_ref().err(), b.as_ref().err()),
    }
    streamed
}

#[test]
fn streamed_correction_moves_scale_factor_offsets_as_encode_does() {
    let params = params_body(&["APPLIED_TRANSDUCER_OFFSET=+00.00,+00.00,+00.00", "APPLIED_MRU_HEADING=+00.00"]);
    // Pitch -1.5° and a lever arm of -50 m forward: every depth rises by 50·sin 1.5° ≈ 1.31 m.
    let c = Correction { alpha_deg: 0.5, lever_arm_m: Some([-50.0, 0.0, 0.0]), ..Default::default() };
    for ck in [false, true] {
        let records = [
            (4, params.clone()),
            (2, shallow_field_ping([2, 100], true, -150)),
            (2, shallow_field_ping([1, 200], false, -150)),
            (2, shallow_field_ping([20_000, 20_100], true, -150)),
            (2, shallow_field_ping([30_000, 30_100], false, -150)),
        ];
        let bytes = file("GSF-v03.09", &records, ck);
        let s = streamed_against_memory(&bytes, &c).unwrap();
        assert_eq!(s.reads, 2, "the first group's offset moved: a second pass");
        // The first ping's pitch turned up: its group spans more than the field holds.
        let records = [
            (4, params.clone()),
            (2, shallow_field_ping([2, 100], true, -150)),
            (2, shallow_field_ping([65_530, 60_000], false, 150)),
        ];
        let e = streamed_against_memory(&file("GSF-v03.09", &records, ck), &c).unwrap_err();
        assert!(e.to_string().contains("no offset of the scale factor"), "{e}");
    }
}
