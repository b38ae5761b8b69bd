//! The records decoded and encoded: pings and their scale factors, attitude, processing
//! parameters, checksums, edits in place, value encoding and rounding, and files cut short
//! or corrupted.

use super::*;
use crate::io::gsf::ping::{encode_value, encode_values, round_half_away_below_2_52};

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
