//! Unit tests on small synthetic files built here from the specification's layouts.

use super::ping::{encode_value, encode_values, round_half_away_below_2_52};
use super::*;

fn u16b(v: u16) -> [u8; 2] {
    v.to_be_bytes()
}

fn header_body(version: &str) -> Vec<u8> {
    let mut b = version.as_bytes().to_vec();
    b.resize(12, 0);
    b
}

/// A ping header: 56 bytes (GSF >= 3) or 42 bytes.
fn ping_header(n: u16, v3: bool) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1_500_000_000u32.to_be_bytes()); // seconds
    b.extend(250_000_000u32.to_be_bytes()); // nanoseconds
    b.extend((-705_000_000i32).to_be_bytes()); // longitude -70.5
    b.extend(412_500_000i32.to_be_bytes()); // latitude 41.25
    b.extend(u16b(n));
    b.extend(u16b(n / 2)); // center beam
    b.extend(u16b(0x0004)); // ping flags
    b.extend(u16b(0)); // reserved
    b.extend((-12i16).to_be_bytes()); // tide corrector -0.12 m
    b.extend(9999i32.to_be_bytes()); // depth corrector 99.99 (fill)
    b.extend(u16b(35_999)); // heading 359.99
    b.extend((-150i16).to_be_bytes()); // pitch -1.5
    b.extend(250i16.to_be_bytes()); // roll 2.5
    b.extend((-37i16).to_be_bytes()); // heave -0.37 (up)
    b.extend(u16b(18_000)); // course 180
    b.extend(u16b(812)); // speed 8.12 kn
    if v3 {
        b.extend((-21_500i32).to_be_bytes()); // height -21.5
        b.extend(1_250i32.to_be_bytes()); // separation 1.25
        b.extend((-300i32).to_be_bytes()); // GPS tide -0.3
        b.extend(u16b(0)); // spare
    }
    b
}

fn sub(id: u8, content: &[u8]) -> Vec<u8> {
    let mut b = ((u32::from(id) << 24) | content.len() as u32).to_be_bytes().to_vec();
    b.extend_from_slice(content);
    b
}

fn scale_factors(entries: &[(u8, u8, u32, i32)]) -> Vec<u8> {
    let mut b = (entries.len() as u32).to_be_bytes().to_vec();
    for &(id, flag, mult, off) in entries {
        b.extend(((u32::from(id) << 24) | (u32::from(flag) << 16)).to_be_bytes());
        b.extend(mult.to_be_bytes());
        b.extend(off.to_be_bytes());
    }
    sub(100, &b)
}

fn be_values(vals: &[i64], width: usize) -> Vec<u8> {
    let mut b = Vec::new();
    for &v in vals {
        let w = (v as u32).to_be_bytes();
        b.extend_from_slice(&w[4 - width..]);
    }
    b
}

fn file(version: &str, records: &[(u32, Vec<u8>)], with_checksum: bool) -> Vec<u8> {
    let mut out = frame_record(1, &header_body(version), with_checksum);
    for (id, body) in records {
        out.extend(frame_record(*id, body, with_checksum));
    }
    out
}

/// A 3-beam ping with every decoded array, an unknown id 39 and an EM302-specific subrecord.
fn full_ping(v3: bool) -> Vec<u8> {
    let mut b = ping_header(3, v3);
    b.extend(scale_factors(&[
        (1, 0x40, 1000, -1000),
        (2, 0x00, 100, 0),
        (3, 0x20, 100, 0),
        (4, 0x40, 100_000, 0),
        (5, 0x00, 100, 0),
        (16, 0x00, 1, 0),
        (18, 0x00, 100, 90),
    ]));
    b.extend(sub(1, &be_values(&[500, 1000, 70_000], 4)));
    b.extend(sub(2, &be_values(&[-500, 0, 500], 2)));
    b.extend(sub(3, &be_values(&[-1, 2, -3], 2)));
    b.extend(sub(4, &be_values(&[123_456, 1, 99_999], 4)));
    b.extend(sub(5, &be_values(&[-6000, 0, 6000], 2)));
    b.extend(sub(39, &[1, 2, 3, 4, 5]));
    b.extend(sub(16, &[0, 1, 0x20]));
    b.extend(sub(18, &be_values(&[9000, 0, 18_000], 2)));
    b.extend(sub(134, &[9, 8, 7, 6, 5, 4, 3, 2]));
    b
}

fn attitude_body(samples: &[(u16, i16, i16, i16, u16)]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1_500_000_001u32.to_be_bytes());
    b.extend(990_000_000u32.to_be_bytes());
    b.extend(u16b(samples.len() as u16));
    for &(t, p, r, h, hd) in samples {
        b.extend(u16b(t));
        b.extend(p.to_be_bytes());
        b.extend(r.to_be_bytes());
        b.extend(h.to_be_bytes());
        b.extend(u16b(hd));
    }
    b
}

fn params_body(texts: &[&str]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1_500_000_000u32.to_be_bytes());
    b.extend(0u32.to_be_bytes());
    b.extend(u16b(texts.len() as u16));
    for t in texts {
        let mut s = t.as_bytes().to_vec();
        s.push(0);
        b.extend(u16b(s.len() as u16));
        b.extend(s);
    }
    b
}

fn sample_file(with_checksum: bool) -> Vec<u8> {
    file(
        "GSF-v03.09",
        &[
            (4, params_body(&["REFERENCE TIME=1970/001 00:00:00", "APPLIED_MRU_HEADING=+00.00", "NOEQUALS"])),
            (2, full_ping(true)),
            (12, attitude_body(&[(0, 100, -200, 37, 9000), (10, 9900, 9900, 9900, 36_100), (20, -1, 1, 0, 0)])),
            (6, b"comment record kept raw".to_vec()),
            ((5 << 12) | 3, vec![1, 2, 3, 4]),
        ],
        with_checksum,
    )
}

#[test]
fn decodes_a_synthetic_v3_ping() {
    let f = parse(&full_ping_file(true), "syn.gsf").unwrap();
    assert_eq!(f.version, "GSF-v03.09");
    assert_eq!((f.version_major, f.version_minor), (3, 9));
    let p = &f.pings[0];
    assert_eq!(p.time, 1_500_000_000.25);
    assert_eq!((p.longitude, p.latitude), (-70.5, 41.25));
    assert_eq!((p.number_beams, p.center_beam, p.ping_flags), (3, 1, 4));
    assert_eq!((p.tide_corrector, p.depth_corrector), (-0.12, 99.99));
    assert_eq!((p.heading, p.pitch, p.roll, p.heave), (359.99, -1.5, 2.5, -0.37));
    assert_eq!((p.course, p.speed), (180.0, 8.12));
    assert_eq!((p.height, p.separation, p.gps_tide_corrector), (Some(-21.5), Some(1.25), Some(-0.3)));
    assert_eq!(p.fill_fields(), vec!["depth_corrector"]);
    assert_eq!(p.depth, Some(vec![1000.5, 1001.0, 1070.0]));
    assert_eq!(p.across_track, Some(vec![-5.0, 0.0, 5.0]));
    assert_eq!(p.along_track, Some(vec![-0.01, 0.02, -0.03]));
    assert_eq!(p.travel_time, Some(vec![1.23456, 0.00001, 0.99999]));
    assert_eq!(p.beam_angle, Some(vec![-60.0, 0.0, 60.0]));
    assert_eq!(p.beam_flags, Some(vec![0, 1, 0x20]));
    assert_eq!(p.beam_angle_forward, Some(vec![0.0, -90.0, 90.0]));
    assert_eq!(p.subrecord(1).unwrap().bytes_per_value, Some(4));
    assert_eq!(p.subrecord(2).unwrap().bytes_per_value, Some(2));
    // Unknown and sensor-specific subrecords are kept raw.
    assert_eq!(p.subrecord(39).unwrap().raw, vec![1, 2, 3, 4, 5]);
    assert_eq!(p.subrecord(134).unwrap().raw, vec![9, 8, 7, 6, 5, 4, 3, 2]);
    assert!(f.warnings.iter().any(|w| w.contains("id 39") && w.contains("record 1")));
    assert!(!f.warnings.iter().any(|w| w.contains("id 134")));
}

fn full_ping_file(v3: bool) -> Vec<u8> {
    let version = if v3 { "GSF-v03.09" } else { "GSF-v02.09" };
    file(version, &[(2, full_ping(v3))], false)
}

#[test]
fn v2_pings_have_the_42_byte_header() {
    let f = parse(&full_ping_file(false), "v2.gsf").unwrap();
    let p = &f.pings[0];
    assert_eq!(p.height, None);
    assert_eq!(p.depth, Some(vec![1000.5, 1001.0, 1070.0]));
    assert_eq!(p.subrecords.first().map(|s| s.header_offset), Some(42));
    // Reading the same record with the v3 header length goes wrong, without a panic.
    let mut b = full_ping_file(false);
    b[13] = b'3';
    assert!(parse(&b, "v2as3.gsf").map(|f| f.pings[0].depth.clone()).ok() != Some(p.depth.clone()));
}

#[test]
fn scale_factors_carry_over_and_merge() {
    let mut a = ping_header(2, true);
    a.extend(scale_factors(&[(1, 0, 100, 0), (2, 0, 10, 0)]));
    a.extend(sub(1, &be_values(&[150, 250], 2)));
    let mut b = ping_header(2, true);
    b.extend(sub(1, &be_values(&[150, 250], 2)));
    let mut c = ping_header(2, true);
    c.extend(scale_factors(&[(2, 0, 100, 0)]));
    c.extend(sub(1, &be_values(&[150, 250], 2)));
    c.extend(sub(2, &be_values(&[-150, 250], 2)));
    let f = parse(&file("GSF-v03.06", &[(2, a), (2, b), (2, c)], false), "sf.gsf").unwrap();
    assert_eq!(f.pings[0].depth, Some(vec![1.5, 2.5]));
    assert!(!f.pings[1].has_scale_factors_subrecord);
    assert_eq!(f.pings[1].depth, Some(vec![1.5, 2.5]));
    assert_eq!(f.pings[2].depth, Some(vec![1.5, 2.5]));
    assert_eq!(f.pings[2].across_track, Some(vec![-1.5, 2.5]));
    assert_eq!(f.pings[2].scale_factors.get(&2).unwrap().multiplier, 100);
}

#[test]
fn repeated_and_returning_scale_factors_decode_as_written() {
    // Subrecords A, A, B, A, none: a decoder that skips one equal to the last it took must
    // still take A again after B, and a ping without one keeps the table of the one before.
    let ping = |sf: Option<u32>| {
        let mut p = ping_header(2, true);
        if let Some(m) = sf {
            p.extend(scale_factors(&[(1, 0, m, 0)]));
        }
        p.extend(sub(1, &be_values(&[150, 250], 2)));
        p
    };
    let pings = [Some(100), Some(100), Some(10), Some(100), None];
    let records: Vec<(u32, Vec<u8>)> = pings.iter().map(|&m| (2, ping(m))).collect();
    let bytes = file("GSF-v03.06", &records, false);
    let want = [[1.5, 2.5], [1.5, 2.5], [15.0, 25.0], [1.5, 2.5], [1.5, 2.5]];
    let f = parse(&bytes, "sf.gsf").unwrap();
    for (p, w) in f.pings.iter().zip(want) {
        assert_eq!(p.depth.as_deref(), Some(&w[..]));
    }
    // The streaming reader's walk and its decoding, in spans of one ping and of several.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sf.gsf");
    std::fs::write(&path, &bytes).unwrap();
    let blocks = blocks::RecordBlocks::open(&path, "sf.gsf", 1 << 20, blocks::Verify::All).unwrap();
    let block = { blocks }.next_block(&mut Vec::new(), None).unwrap().unwrap();
    for span_pings in [1, 2, 5] {
        let (mut table, mut next) = (ScaleFactors::new(), 0usize);
        let all = 0..block.records.len();
        let (found, err) = batch::spans(&block, all, "sf.gsf", 3, &mut table, &mut next, span_pings);
        assert!(err.is_none());
        assert_eq!(table.get(&1).unwrap().multiplier, 100);
        let keep = ping::Keep { other_arrays: false, raw: false };
        let c =
            batch::Conversion { name: "sf.gsf", major: 3, alpha: 0.0, keep_beam_angles: false, keep_pings: true, keep };
        let decoded: Vec<Ping> = found
            .iter()
            .flat_map(|s| batch::decode_span(&block.bytes, 0, &block.records, s, &c, &mut Vec::new()).unwrap().pings)
            .collect();
        assert_eq!(decoded.len(), want.len());
        for (p, w) in decoded.iter().zip(want) {
            assert_eq!(p.depth.as_deref(), Some(&w[..]), "spans of {span_pings}");
        }
    }
}

#[test]
fn missing_and_unknown_scale_factors_are_errors() {
    let mut a = ping_header(2, true);
    a.extend(sub(1, &be_values(&[1, 2], 2)));
    let e = parse(&file("GSF-v03.06", &[(2, a)], false), "nosf.gsf").unwrap_err();
    assert!(matches!(e, GsfError::Invalid { .. }));
    let m = e.to_string();
    assert!(m.contains("nosf.gsf") && m.contains("record 1") && m.contains("'depth'"), "{m}");

    for (flag, mult, len, what) in
        [(0x01u8, 100u32, 4usize, "compression"), (0x30, 100, 5, "field size"), (0, 0, 4, "multiplier")]
    {
        let mut p = ping_header(2, true);
        p.extend(scale_factors(&[(1, flag, mult, 0)]));
        p.extend(sub(1, &vec![0u8; len]));
        let e = parse(&file("GSF-v03.06", &[(2, p)], false), "enc.gsf").unwrap_err();
        let m = e.to_string();
        assert!(matches!(e, GsfError::UnknownScaleEncoding { .. }), "{m}");
        assert!(m.contains("'depth'") && m.contains(what) && m.contains("record 1"), "{m}");
    }
}

#[test]
fn field_size_follows_the_subrecord_length() {
    // Flag says 4 bytes, the subrecord holds 2 per beam (and one extra byte): libgsf trusts
    // length / beams.
    let mut p = ping_header(3, true);
    p.extend(scale_factors(&[(1, 0x40, 10, 0)]));
    p.extend(sub(1, &[0, 10, 0, 20, 0, 30, 0xFF]));
    let f = parse(&file("GSF-v03.06", &[(2, p)], false), "fs.gsf").unwrap();
    assert_eq!(f.pings[0].depth, Some(vec![1.0, 2.0, 3.0]));
    assert!(f.warnings.iter().any(|w| w.contains("not a multiple")));
}

#[test]
fn overruns_are_errors() {
    // More beams than the depth subrecord holds.
    let mut p = ping_header(4, true);
    p.extend(scale_factors(&[(1, 0x20, 10, 0)]));
    p.extend(sub(1, &be_values(&[1, 2, 3], 2)));
    let e = parse(&file("GSF-v03.06", &[(2, p)], false), "beams.gsf").unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, GsfError::Overrun { .. }) && m.contains("beam count 4") && m.contains("'depth'"), "{m}");
    // Same for beam flags.
    let mut p = ping_header(4, true);
    p.extend(sub(16, &[0, 0]));
    let m = parse(&file("GSF-v03.06", &[(2, p)], false), "f.gsf").unwrap_err().to_string();
    assert!(m.contains("beam_flags") && m.contains("beam count"), "{m}");
    // A subrecord size past the record.
    let mut p = ping_header(1, true);
    p.extend(sub(134, &[1, 2, 3, 4]));
    let n = p.len();
    p[n - 5] = 200; // size 4 -> 200
    let e = parse(&file("GSF-v03.06", &[(2, p)], false), "size.gsf").unwrap_err();
    let m = e.to_string();
    assert!(m.contains("sensor_specific (134) size") && m.contains("runs past") && m.contains("record 1"), "{m}");
    // A scale factor count past the subrecord.
    let mut p = ping_header(1, true);
    let mut sf = scale_factors(&[(1, 0, 1, 0)]);
    sf[7] = 9;
    p.extend(sf);
    let m = parse(&file("GSF-v03.06", &[(2, p)], false), "sf.gsf").unwrap_err().to_string();
    assert!(m.contains("scale factors count"), "{m}");
    // A ping shorter than its header.
    let m = parse(&file("GSF-v03.06", &[(2, ping_header(1, false))], false), "short.gsf").unwrap_err().to_string();
    assert!(m.contains("'height'") && m.contains("runs past"), "{m}");
}

#[test]
fn intensity_series_size_includes_its_identifier_word() {
    let mut p = ping_header(1, true);
    p.extend(sub(16, &[0]));
    let content = [8u8, 0, 0, 0, 0, 1, 2, 3];
    p.extend(((21u32 << 24) | (content.len() as u32 + 4)).to_be_bytes());
    p.extend(content);
    let f = parse(&file("GSF-v03.07", &[(2, p)], false), "i.gsf").unwrap();
    let s = f.pings[0].subrecord(21).unwrap();
    assert_eq!((s.declared_size, s.len), (12, 8));
    assert_eq!(s.raw, content.to_vec());
}

#[test]
fn zero_beam_ping_does_not_fail() {
    let mut p = ping_header(0, true);
    p.extend(scale_factors(&[(1, 0, 10, 0)]));
    p.extend(sub(1, &[]));
    let f = parse(&file("GSF-v03.06", &[(2, p)], false), "z.gsf").unwrap();
    assert_eq!(f.pings[0].depth, Some(vec![]));
    assert!(f.warnings.iter().any(|w| w.contains("0 beams")));
}

#[test]
fn attitude_samples_and_fill_values() {
    let f = parse(&sample_file(false), "att.gsf").unwrap();
    let a = &f.attitude[0];
    assert_eq!(a.samples.len(), 3);
    let s = a.samples[0];
    assert_eq!((s.pitch, s.roll, s.heave, s.heading), (1.0, -2.0, 0.37, 90.0));
    assert!((s.time - 1_500_000_001.99).abs() < 1e-6);
    assert!((a.samples[2].time - 1_500_000_002.01).abs() < 1e-6);
    assert!(!s.is_fill());
    let t = a.samples[1];
    assert!(t.is_fill() && t.pitch_is_fill() && t.roll_is_fill() && t.heave_is_fill() && t.heading_is_fill());
    assert!(f.warnings.iter().any(|w| w.contains("record 3") && w.contains("1 of 3 samples")));
    let j = dump_json(&f);
    assert_eq!(j["attitude"][1][1], 99.0);

    let mut body = attitude_body(&[(0, 0, 0, 0, 0)]);
    body[9] = 7; // count 7, one sample present
    let e = parse(&file("GSF-v03.06", &[(12, body)], false), "att.gsf").unwrap_err();
    let m = e.to_string();
    assert!(m.contains("attitude measurement count") && m.contains("record 1"), "{m}");
}

#[test]
fn processing_parameters_decode_and_replace() {
    for ck in [false, true] {
        let f = parse(&sample_file(ck), "pp.gsf").unwrap();
        assert_eq!(
            f.processing_parameters,
            vec![
                ("REFERENCE TIME".to_string(), "1970/001 00:00:00".to_string()),
                ("APPLIED_MRU_HEADING".to_string(), "+00.00".to_string()),
                ("NOEQUALS".to_string(), String::new()),
            ]
        );
        let out = encode_with_edits(&f, &[], &[("APPLIED_MRU_HEADING".into(), "-123.456789".into())]).unwrap();
        let g = parse(&out, "pp.gsf").unwrap();
        assert_eq!(g.parameter("APPLIED_MRU_HEADING"), Some("-123.456789"));
        assert_eq!(g.parameter("NOEQUALS"), Some(""));
        let r = &g.records[1];
        assert_eq!(r.data_size % 4, 0);
        assert_eq!(r.has_checksum(), ck);
        assert_eq!(r.data_size as usize, f.records[1].data_size as usize + 4);
        for i in 2..f.records.len() {
            assert_eq!(f.records[i].bytes, g.records[i].bytes);
        }
    }
    // A count that runs past the record.
    let mut body = params_body(&["A=1", "B=2"]);
    body[9] = 5;
    let m = parse(&file("GSF-v03.06", &[(4, body)], false), "pp.gsf").unwrap_err().to_string();
    assert!(m.contains("processing parameter 3 size") && m.contains("runs past"), "{m}");
}

#[test]
fn checksums() {
    let plain = parse(&sample_file(false), "c.gsf").unwrap();
    let bytes = sample_file(true);
    let f = parse(&bytes, "c.gsf").unwrap();
    assert_eq!(f.pings, plain.pings);
    for r in &f.records {
        assert_eq!(r.checksum, Some(checksum(r.body())));
    }
    let r = &f.records[2];
    let mut bad = bytes.clone();
    bad[r.offset as usize + 12 + 20] ^= 1;
    let e = parse(&bad, "c.gsf").unwrap_err();
    assert!(matches!(e, GsfError::BadChecksum { .. }));
    assert!(e.to_string().contains("record 2 ") && e.to_string().contains("checksum"));
    // The checksum word itself.
    let mut bad = bytes.clone();
    bad[r.offset as usize + 11] ^= 1;
    assert_eq!(parse(&bad, "c.gsf").unwrap_err().record(), Some(2));
}

#[test]
fn edits_are_encoded_in_place() {
    for ck in [false, true] {
        let f = parse(&sample_file(ck), "e.gsf").unwrap();
        let edit = PingEdit {
            ping: 0,
            depth_m: Some(vec![1000.0, 1234.5678, 5000.0]),
            across_m: Some(vec![-327.68, 1.234, 327.67]),
            along_m: Some(vec![0.0, -0.015, 0.015]),
        };
        let out = encode_with_edits(&f, &[edit], &[]).unwrap();
        assert_eq!(out.len(), f.to_bytes().len());
        let g = parse(&out, "e.gsf").unwrap();
        let p = &g.pings[0];
        assert_eq!(p.depth, Some(vec![1000.0, 1234.568, 5000.0]));
        assert_eq!(p.across_track, Some(vec![-327.68, 1.23, 327.67]));
        let along = p.along_track.clone().unwrap();
        assert!((along[1] + 0.02).abs() < 1e-12 || (along[1] + 0.01).abs() < 1e-12);
        assert_eq!(p.travel_time, f.pings[0].travel_time);
        assert_eq!(p.subrecord(39).unwrap().raw, vec![1, 2, 3, 4, 5]);
        for i in [0usize, 1, 3, 4, 5] {
            assert_eq!(f.records[i].bytes, g.records[i].bytes);
        }
        // Out of range: across is a signed 2-byte field at 0.01 m.
        let e = encode_with_edits(
            &f,
            &[PingEdit { ping: 0, across_m: Some(vec![0.0, 0.0, 400.0]), ..Default::default() }],
            &[],
        )
        .unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("ping 0") && m.contains("beam 2") && m.contains("across_track") && m.contains("signed"),
            "{m}"
        );
        // Depth below the field's offset does not fit an unsigned field.
        let e = encode_with_edits(
            &f,
            &[PingEdit { ping: 0, depth_m: Some(vec![999.0, 1000.0, 1000.0]), ..Default::default() }],
            &[],
        )
        .unwrap_err();
        assert!(
            matches!(
                e,
                GsfError::ValueOutOfRange { beam: 0, reason: EncodeError::DoesNotFit { signed: false, .. }, .. }
            ),
            "{e}"
        );
        // Ping index out of range, edited twice.
        assert!(encode_with_edits(&f, &[PingEdit { ping: 9, ..Default::default() }], &[]).is_err());
        let twice = [PingEdit::default(), PingEdit::default()];
        assert!(encode_with_edits(&f, &twice, &[]).unwrap_err().to_string().contains("twice"));
    }
}

#[test]
fn encode_value_ranges() {
    let sf = ScaleFactor { compression_flag: 0, multiplier: 100, offset: 0 };
    assert_eq!(encode_value(655.35, 2, false, &sf), Ok(65535));
    assert!(encode_value(655.36, 2, false, &sf).is_err());
    assert!(encode_value(-0.01, 2, false, &sf).is_err());
    assert_eq!(encode_value(-327.68, 2, true, &sf), Ok(-32768));
    assert!(encode_value(f64::INFINITY, 4, true, &sf).is_err());
    assert!(encode_value(f64::NAN, 4, false, &sf).is_err());
    assert_eq!(encode_value(1.27, 1, true, &sf), Ok(127));
    assert_eq!(format_angle_param(0.0), "+00.00");
    assert_eq!(format_angle_param(-1.48), "-01.48");
    assert_eq!(format_angle_param(359.88), "+359.88");
    assert_eq!(format_angle_param(2.0), "+02.00");
}

#[test]
fn rounding_is_f64_round() {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut specials = vec![0.0, -0.0, 0.5, -0.5, 1.5, -2.5, 0.49999999999999994, -0.49999999999999994];
    specials.extend([4_503_599_627_370_495.5, 4_503_599_627_370_496.0, 9.3e18, -9.3e18, 1e300, f64::MAX, f64::MIN]);
    specials.extend([f64::INFINITY, f64::NEG_INFINITY, f64::MIN_POSITIVE, 2147483647.5, -2147483648.5]);
    for _ in 0..200_000 {
        let bits = next(&mut state);
        specials.push(f64::from_bits(bits));
        specials.push((bits >> 11) as f64 / 1024.0 * if bits & 1 == 0 { 1.0 } else { -1.0 });
    }
    for x in specials {
        let (a, b) = (round_half_away_below_2_52(x), x.round());
        if x.abs() < 4_503_599_627_370_496.0 {
            assert_eq!(a.to_bits(), b.to_bits(), "{x:e}: {a} against {b}");
        } else {
            // Out of its domain: nothing a stored field could hold.
            assert!(a.is_nan() || a.abs() >= 4_503_599_627_370_496.0, "{x:e}: {a}");
        }
    }
    // The array encoder writes what the value encoder gives, and refuses what it refuses.
    let mut state = 7u64;
    for (width, signed) in [(1, false), (1, true), (2, false), (2, true), (4, false), (4, true)] {
        for offset in [0, -1000, 70] {
            let sf = ScaleFactor { compression_flag: 0, multiplier: 100, offset };
            let span = (1u64 << (8 * width)) as f64 / 100.0;
            let values: Vec<f64> =
                (0..500).map(|_| (next(&mut state) % 1_000_000) as f64 / 1e6 * (span - 0.01)).collect();
            let values: Vec<f64> =
                values.iter().map(|v| v - f64::from(offset) - if signed { span / 2.0 } else { 0.0 }).collect();
            let mut fast = vec![0u8; values.len() * width];
            assert!(encode_values(&values, width as u8, signed, &sf, &mut fast), "{width} {signed} {offset}");
            for (v, slot) in values.iter().zip(fast.chunks(width)) {
                let mut one = vec![0u8; width];
                super::ping::put_value(&mut one, encode_value(*v, width as u8, signed, &sf).unwrap(), width as u8);
                assert_eq!(one, slot, "{v} in {width} bytes, signed {signed}, offset {offset}");
            }
            let mut bad = values.clone();
            bad[250] = span * 2.0 - f64::from(offset);
            assert!(!encode_values(&bad, width as u8, signed, &sf, &mut fast), "{width} {signed} {offset}");
            bad[250] = f64::NAN;
            assert!(!encode_values(&bad, width as u8, signed, &sf, &mut fast));
        }
    }
}

#[test]
fn records_are_kept_raw_with_registry_ids() {
    let bytes = sample_file(false);
    let f = parse(&bytes, "r.gsf").unwrap();
    assert_eq!(f.to_bytes(), bytes);
    let r = &f.records[5];
    assert_eq!((r.registry(), r.data_type(), r.record_id()), (5, 3, (5 << 12) | 3));
    let counts = f.record_counts();
    assert_eq!(counts.get(&((5 << 12) | 3)), Some(&1));
    assert_eq!(counts.get(&1), Some(&1));
    let j = dump_json(&f);
    assert!(j["records"].get("1").is_none());
    assert_eq!(j["records"]["2"], 1);
    assert_eq!(j["pings"][0]["number_beams"], 3);
    let mut offset = 0u64;
    for r in &f.records {
        assert_eq!(r.offset, offset);
        offset += r.bytes.len() as u64;
    }
}

#[test]
fn header_errors() {
    let e = parse(&frame_record(2, &full_ping(true), false), "h.gsf").unwrap_err();
    assert!(e.to_string().contains("not the header record"), "{e}");
    let e = parse(&frame_record(1, b"NOT-GSF", false), "h.gsf").unwrap_err();
    assert!(e.to_string().contains("header version") && e.to_string().contains("record 0"), "{e}");
    let e = parse(&[], "h.gsf").unwrap_err();
    assert!(e.to_string().contains("no records"));
}

/// xorshift64* for the corruption loops.
#[test]
fn value_range_is_the_fold_of_min_and_max_without_nan() {
    let mut state = 11u64;
    for n in 0..40usize {
        let mut values: Vec<f64> = (0..n).map(|_| (next(&mut state) % 100_000) as f64 / 7.0 - 5000.0).collect();
        for k in (0..n).step_by(3) {
            values[k] = f64::NAN; // every lane and the remainder meet NaN
        }
        let fold = values
            .iter()
            .filter(|v| !v.is_nan())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        assert_eq!(write::value_range(&values), fold, "{n} values");
    }
    assert_eq!(write::value_range(&[f64::NAN, 2.0, f64::NEG_INFINITY]), (f64::NEG_INFINITY, 2.0));
}

fn next(state: &mut u64) -> u64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    state.wrapping_mul(0x2545_F491_4F6C_DD1D)
}

#[test]
fn every_truncation_and_many_corruptions_fail_cleanly() {
    for ck in [false, true] {
        let bytes = sample_file(ck);
        let full = parse(&bytes, "t.gsf").unwrap();
        let boundaries: Vec<usize> = full.records.iter().skip(1).map(|r| r.offset as usize).collect();
        for cut in 0..bytes.len() {
            let r = parse(&bytes[..cut], "t.gsf");
            if boundaries.contains(&cut) {
                // A cut between records leaves a shorter valid file.
                assert_eq!(r.unwrap().records.len(), boundaries.iter().position(|&b| b == cut).unwrap() + 1);
            } else {
                let e = r.unwrap_err();
                assert!(e.to_string().contains("t.gsf"));
            }
        }
        let mut state = 0x1234_5678_9ABC_DEF0u64;
        let mut errors = 0;
        for pos in 0..bytes.len() {
            for _ in 0..4 {
                let mut b = bytes.clone();
                b[pos] = next(&mut state) as u8;
                if b == bytes {
                    continue;
                }
                match parse(&b, "c.gsf") {
                    Ok(f) => {
                        let _ = dump_json(&f);
                        let _ = encode_with_edits(&f, &[], &[("APPLIED_MRU_HEADING".into(), "1".into())]);
                    }
                    Err(_) => errors += 1,
                }
            }
        }
        assert!(errors > 0);
    }
}

#[test]
fn atomic_write_replaces_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.gsf");
    write_atomic(&p, b"first").unwrap();
    write_atomic(&p, b"second").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"second");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    assert!(write_atomic(&dir.path().join("missing/x.gsf"), b"x").is_err());
}

// ---- GSF ↔ Line, edits beyond the beam arrays ----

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

#[test]
fn a_ping_decoded_in_another_pings_allocations_is_the_same_ping() {
    use crate::sim::{simulate, SimConfig};
    // Pings of two shapes, each decoded fresh and in the allocations of the other line's
    // pings: more beams, fewer, every array or only some.
    let lines = [40usize, 126].map(|beams| {
        let s = simulate(&SimConfig { pings: 30, beams, ..Default::default() });
        let bytes = file_from_line(&s.recorded, "sim.gsf").unwrap();
        let f = parse(&bytes, "sim.gsf").unwrap();
        let bodies: Vec<Vec<u8>> = f.pings.iter().map(|p| f.records[p.record].body().to_vec()).collect();
        (bodies, f.version_major)
    });
    for keep in [ping::Keep { other_arrays: false, raw: false }, ping::Keep::ALL] {
        for (which, (bodies, major)) in lines.iter().enumerate() {
            let (others, other_major) = &lines[1 - which];
            let decode = |body: &[u8], major: u32, table: &mut ScaleFactors, room: ping::Recycled| {
                let ctx = records::Ctx { file: "sim.gsf", record: 7, offset: 0 };
                ping::decode_ping_reusing(body, &ctx, major, table, &mut Vec::new(), &mut Vec::new(), keep, room)
                    .unwrap()
            };
            let mut table = ScaleFactors::new();
            let mut used: Vec<Ping> =
                others.iter().map(|b| decode(b, *other_major, &mut table, Default::default())).collect();
            let (mut fresh_table, mut reused_table) = (ScaleFactors::new(), ScaleFactors::new());
            for body in bodies {
                let fresh = decode(body, *major, &mut fresh_table, Default::default());
                let room = used.pop().map(ping::Recycled::from).unwrap_or_default();
                let reused = decode(body, *major, &mut reused_table, room);
                assert_eq!(fresh, reused);
                assert!(fresh.depth.is_some() && fresh.beam_flags.is_some());
            }
            assert_eq!(fresh_table, reused_table);
        }
    }
}
