//! The GSF reader and writer against the real files in ../shared/data and libgsf 3.09's
//! decoding of them (../shared/data/libgsf/NAME.json).  Every test prints a notice and passes
//! without checking anything when that folder is absent (the data are not part of the
//! repository).

use crate::common::data_dir;
use mrualign::io::gsf::{
    self, dump_json, encode_with_edits, format_angle_param, frame_record, parse, GsfError, GsfFile, PingEdit,
};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// (path, bytes) of every .gsf file in the data folder, sorted by name.
fn gsf_files() -> Vec<(PathBuf, Vec<u8>)> {
    let Some(dir) = data_dir() else {
        return Vec::new();
    };
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("read data dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "gsf"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no .gsf files in {}", dir.display());
    paths
        .into_iter()
        .map(|p| {
            let b = std::fs::read(&p).expect("read gsf");
            (p, b)
        })
        .collect()
}

fn small_file(name: &str) -> Option<(PathBuf, Vec<u8>)> {
    gsf_files().into_iter().find(|(p, _)| p.file_name().is_some_and(|n| n == name))
}

fn libgsf_json(path: &Path) -> Value {
    let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
    let j = path.parent().unwrap().join("libgsf").join(format!("{stem}.json"));
    let text = std::fs::read_to_string(&j).unwrap_or_else(|e| panic!("{}: {e}", j.display()));
    serde_json::from_str(&text).expect("libgsf json")
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("expected a number, got {v}"))
}

/// Resolution of a ping array field from the scale factor the ping used.
fn resolution(f: &GsfFile, ping: usize, id: u8) -> f64 {
    let p = &f.pings[ping];
    let s = p.subrecords.iter().rev().find(|s| s.id == id).and_then(|s| s.scale).expect("scale factor");
    1.0 / f64::from(s.multiplier)
}

/// Equal within the field's resolution `res` (1/multiplier) plus float rounding.
fn close(a: f64, b: f64, res: f64) -> bool {
    (a - b).abs() <= res + 4.0 * f64::EPSILON * a.abs().max(b.abs())
}

/// Much tighter than the resolution (half a count, at most 1e-6, plus rounding): the two
/// decoders read the same stored integer.  libgsf's JSON holds some values rounded to six
/// decimals (e.g. beam angles of EX1604_0029), hence the 1e-6 cap rather than bit equality.
fn same_count(a: f64, b: f64, res: f64) -> bool {
    (a - b).abs() <= (res / 2.0).min(1e-6) + 4.0 * f64::EPSILON * a.abs().max(b.abs())
}

#[test]
fn every_file_matches_libgsf() {
    for (path, bytes) in gsf_files() {
        let name = path.display().to_string();
        let f = parse(&bytes, &name).unwrap_or_else(|e| panic!("{e}"));
        let ours = dump_json(&f);
        let theirs = libgsf_json(&path);

        // Same top-level keys, same file name, same record counts.
        let keys = |v: &Value| {
            let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        assert_eq!(keys(&ours), keys(&theirs), "{name}: top-level keys");
        assert_eq!(ours["file"], theirs["file"], "{name}");
        assert_eq!(ours["records"], theirs["records"], "{name}: record counts");
        let mut counts = f.record_counts();
        assert_eq!(counts.remove(&1), Some(1), "{name}: one header record");
        for (id, n) in counts {
            assert_eq!(theirs["records"][id.to_string()].as_u64(), Some(n as u64), "{name}: records of id {id}");
        }

        // Pings: every header value and every beam value.
        let op = ours["pings"].as_array().unwrap();
        let tp = theirs["pings"].as_array().unwrap();
        assert_eq!(op.len(), tp.len(), "{name}: ping count");
        let header_res = [
            ("time", 1e-6),
            ("latitude", 1e-7),
            ("longitude", 1e-7),
            ("heading", 0.01),
            ("pitch", 0.01),
            ("roll", 0.01),
            ("heave", 0.01),
            ("depth_corrector", 0.01),
            ("tide_corrector", 0.01),
        ];
        let arrays = [("depth", 1u8), ("across_track", 2), ("along_track", 3), ("travel_time", 4), ("beam_angle", 5)];
        let (mut values, mut exact) = (0usize, 0usize);
        for (i, (o, t)) in op.iter().zip(tp).enumerate() {
            assert_eq!(keys(o), keys(t), "{name}: ping {i} keys");
            for (k, res) in header_res {
                let (a, b) = (num(&o[k]), num(&t[k]));
                assert!(same_count(a, b, res), "{name}: ping {i} {k}: ours {a}, libgsf {b}");
                values += 1;
                exact += usize::from(a == b);
            }
            assert_eq!(o["number_beams"], t["number_beams"], "{name}: ping {i}");
            for (k, id) in arrays {
                let res = resolution(&f, i, id);
                let (a, b) = (o[k].as_array().unwrap(), t[k].as_array().unwrap());
                assert_eq!(a.len(), b.len(), "{name}: ping {i} {k} length");
                for (j, (x, y)) in a.iter().zip(b).enumerate() {
                    let (x, y) = (num(x), num(y));
                    assert!(
                        same_count(x, y, res),
                        "{name}: ping {i} {k}[{j}]: ours {x}, libgsf {y} (resolution {res})"
                    );
                    values += 1;
                    exact += usize::from(x == y);
                }
            }
            assert_eq!(o["beam_flags"], t["beam_flags"], "{name}: ping {i} beam_flags");
        }

        // Attitude samples, fill values included.
        let oa = ours["attitude"].as_array().unwrap();
        let ta = theirs["attitude"].as_array().unwrap();
        assert_eq!(oa.len(), ta.len(), "{name}: attitude sample count");
        let mut json_fill = 0usize;
        for (i, (o, t)) in oa.iter().zip(ta).enumerate() {
            let (o, t) = (o.as_array().unwrap(), t.as_array().unwrap());
            assert_eq!(o.len(), 5);
            for c in 0..5 {
                let res = if c == 0 { 1e-6 } else { 0.01 };
                let (a, b) = (num(&o[c]), num(&t[c]));
                assert!(same_count(a, b, res), "{name}: attitude {i}[{c}]: {a} vs {b}");
                values += 1;
                exact += usize::from(a == b);
            }
            json_fill += usize::from((1..4).any(|c| num(&t[c]) == 99.0) || num(&t[4]) == 361.0);
        }
        let our_fill = f.attitude_samples().filter(|s| s.is_fill()).count();
        assert_eq!(our_fill, json_fill, "{name}: fill samples");
        if our_fill > 0 {
            assert!(
                f.warnings.iter().any(|w| w.contains("fill value") && w.contains("record")),
                "{name}: a warning names the records with fill samples"
            );
        }
        eprintln!(
            "{name}: {} ({} records, {} pings, {} attitude samples, {our_fill} fill): {values} values compared, {exact} bit-identical; {} warnings",
            f.version,
            f.records.len(),
            f.pings.len(),
            oa.len(),
            f.warnings.len()
        );
    }
}

#[test]
fn versions_and_header_lengths() {
    for (path, bytes) in gsf_files() {
        let f = parse(&bytes, &path.display().to_string()).unwrap();
        assert!(f.version.starts_with("GSF-v"));
        for p in &f.pings {
            // Height, separation and GPS tide corrector exist from GSF 3 on.
            assert_eq!(p.height.is_some(), f.version_major >= 3, "{}", f.version);
            // No subrecord id 39 when the header length follows the version.
            assert!(p.subrecords.iter().all(|s| s.id != 39));
        }
        if f.version_major < 3 {
            assert_eq!(f.version, "GSF-v02.09");
        }
    }
}

#[test]
fn round_trip_without_edits_is_byte_identical() {
    for (path, bytes) in gsf_files() {
        let f = parse(&bytes, &path.display().to_string()).unwrap();
        assert_eq!(f.to_bytes(), bytes);
        let out = encode_with_edits(&f, &[], &[]).unwrap();
        assert!(out == bytes, "{}: no-edit encode differs", path.display());
    }
}

#[test]
fn round_trip_with_decoded_values() {
    for (path, bytes) in gsf_files() {
        let name = path.display().to_string();
        let f = parse(&bytes, &name).unwrap();
        let edits: Vec<PingEdit> = f
            .pings
            .iter()
            .enumerate()
            .map(|(i, p)| PingEdit {
                ping: i,
                depth_m: p.depth.clone(),
                across_m: p.across_track.clone(),
                along_m: p.along_track.clone(),
            })
            .collect();
        let out = encode_with_edits(&f, &edits, &[]).unwrap();
        assert_eq!(out.len(), bytes.len());
        let g = parse(&out, &name).unwrap();
        assert_eq!(g.records.len(), f.records.len());
        for (a, b) in f.records.iter().zip(&g.records) {
            if a.record_id() != 2 {
                assert_eq!(a.bytes, b.bytes, "{name}: record {} changed", a.index);
            }
        }
        for (i, (p, q)) in f.pings.iter().zip(&g.pings).enumerate() {
            for (id, a, b) in
                [(1, &p.depth, &q.depth), (2, &p.across_track, &q.across_track), (3, &p.along_track, &q.along_track)]
            {
                let res = resolution(&f, i, id);
                let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
                assert!(a.iter().zip(b).all(|(x, y)| close(*x, *y, res)));
            }
        }
        let changed = bytes.iter().zip(&out).filter(|(a, b)| a != b).count();
        eprintln!("{name}: re-encoding the decoded values changed {changed} bytes");
    }
}

#[test]
fn edited_values_read_back_and_nothing_else_changes() {
    for (path, bytes) in gsf_files() {
        let name = path.display().to_string();
        let f = parse(&bytes, &name).unwrap();
        let i = f.pings.len() / 2;
        let p = &f.pings[i];
        let depth: Vec<f64> = p.depth.as_ref().unwrap().iter().map(|d| d + 0.5).collect();
        let across: Vec<f64> = p.across_track.as_ref().unwrap().iter().map(|y| y * 0.99).collect();
        let edit = PingEdit { ping: i, depth_m: Some(depth.clone()), across_m: Some(across.clone()), along_m: None };
        let out = encode_with_edits(&f, &[edit], &[]).unwrap();
        let g = parse(&out, &name).unwrap();
        let q = &g.pings[i];
        let (rd, ra) = (resolution(&f, i, 1), resolution(&f, i, 2));
        for (a, b) in q.depth.as_ref().unwrap().iter().zip(&depth) {
            assert!((a - b).abs() <= rd / 2.0 + 1e-9, "{name}: depth {a} vs {b}");
        }
        for (a, b) in q.across_track.as_ref().unwrap().iter().zip(&across) {
            assert!((a - b).abs() <= ra / 2.0 + 1e-9, "{name}: across {a} vs {b}");
        }
        assert_eq!(q.along_track, p.along_track);
        assert_eq!(q.travel_time, p.travel_time);
        // Every record but the edited ping is identical; in it only depth/across bytes moved.
        for (a, b) in f.records.iter().zip(&g.records) {
            if a.index != p.record {
                assert_eq!(a.bytes, b.bytes);
            }
        }
        for (s, t) in p.subrecords.iter().zip(&q.subrecords) {
            assert_eq!((s.id, s.len), (t.id, t.len));
            if s.id != 1 && s.id != 2 {
                assert_eq!(s.raw, t.raw, "{name}: subrecord {} changed", s.id);
            }
        }
    }
}

#[test]
fn out_of_range_value_names_ping_beam_and_field() {
    let Some((path, bytes)) = small_file("gsfpy_test_data.gsf") else {
        return;
    };
    let f = parse(&bytes, &path.display().to_string()).unwrap();
    let mut depth = f.pings[1].depth.clone().unwrap();
    depth[7] = 1.0e7;
    let e =
        encode_with_edits(&f, &[PingEdit { ping: 1, depth_m: Some(depth), ..Default::default() }], &[]).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, GsfError::ValueOutOfRange { ping: 1, beam: 7, .. }), "{msg}");
    assert!(msg.contains("ping 1") && msg.contains("beam 7") && msg.contains("depth"), "{msg}");
    // A wrong number of values is an error too.
    let e = encode_with_edits(&f, &[PingEdit { ping: 0, along_m: Some(vec![0.0; 3]), ..Default::default() }], &[])
        .unwrap_err();
    assert!(e.to_string().contains("along_track"), "{e}");
}

#[test]
fn processing_parameter_replacement() {
    for (path, bytes) in gsf_files() {
        let name = path.display().to_string();
        let f = parse(&bytes, &name).unwrap();
        assert!(f.parameter("APPLIED_MRU_HEADING").is_some(), "{name}");
        let new = format_angle_param(2.0);
        assert_eq!(new, "+02.00");
        let params = vec![("APPLIED_MRU_HEADING".to_string(), new.clone())];
        let out = encode_with_edits(&f, &[], &params).unwrap();
        let g = parse(&out, &name).unwrap();
        assert_eq!(g.parameter("APPLIED_MRU_HEADING"), Some("+02.00"));
        assert_eq!(g.processing_parameters.len(), f.processing_parameters.len());
        for ((k1, v1), (k2, v2)) in f.processing_parameters.iter().zip(&g.processing_parameters) {
            assert_eq!(k1, k2);
            if k1 != "APPLIED_MRU_HEADING" {
                assert_eq!(v1, v2);
            }
        }
        for (a, b) in f.records.iter().zip(&g.records) {
            if a.record_id() == 4 {
                assert_eq!(b.bytes.len() % 4, 0);
            } else {
                assert_eq!(a.bytes, b.bytes);
            }
        }
        // A longer value re-frames the record.
        let params = vec![("APPLIED_MRU_HEADING".to_string(), "-123.456789".to_string())];
        let g = parse(&encode_with_edits(&f, &[], &params).unwrap(), &name).unwrap();
        assert_eq!(g.parameter("APPLIED_MRU_HEADING"), Some("-123.456789"));
        assert_eq!(g.pings, f.pings);
        // An unknown key is an error.
        let params = vec![("NO_SUCH_KEY".to_string(), "1".to_string())];
        let e = encode_with_edits(&f, &[], &params).unwrap_err();
        assert!(e.to_string().contains("NO_SUCH_KEY"));
    }
}

/// The file with every record re-framed with a checksum.
fn with_checksums(f: &GsfFile) -> Vec<u8> {
    let mut out = Vec::new();
    for r in &f.records {
        out.extend(frame_record(r.id_word, r.body(), true));
    }
    out
}

#[test]
fn checksums_are_verified_and_recomputed() {
    let Some((path, bytes)) = small_file("gsfpy_test_data.gsf") else {
        return;
    };
    let name = path.display().to_string();
    let f = parse(&bytes, &name).unwrap();
    assert!(f.records.iter().all(|r| !r.has_checksum()));
    let ck = with_checksums(&f);
    let g = parse(&ck, &name).unwrap();
    assert!(g.records.iter().all(|r| r.has_checksum() && r.checksum.is_some()));
    assert_eq!(g.pings.len(), f.pings.len());
    assert_eq!(g.pings[2].depth, f.pings[2].depth);
    assert_eq!(dump_json(&g)["attitude"], dump_json(&f)["attitude"]);

    // A flipped byte under a checksum.
    for k in [1usize, 4, 7, g.records.len() - 1] {
        let r = &g.records[k];
        let mut bad = ck.clone();
        let pos = r.offset as usize + 12 + r.body().len() / 2;
        bad[pos] ^= 0x5A;
        let e = parse(&bad, &name).unwrap_err();
        assert!(matches!(e, GsfError::BadChecksum { .. }), "{e}");
        assert_eq!(e.record(), Some(k));
        assert!(e.to_string().contains(&format!("record {k} ")), "{e}");
    }

    // Edits and parameter changes keep the checksums valid.
    let p = &g.pings[0];
    let depth: Vec<f64> = p.depth.as_ref().unwrap().iter().map(|d| d + 1.0).collect();
    let out = encode_with_edits(
        &g,
        &[PingEdit { ping: 0, depth_m: Some(depth), ..Default::default() }],
        &[("APPLIED_MRU_HEADING".into(), "+01.25".into())],
    )
    .unwrap();
    let h = parse(&out, &name).unwrap();
    assert_eq!(h.parameter("APPLIED_MRU_HEADING"), Some("+01.25"));
    assert!(h.records.iter().all(|r| r.has_checksum()));
}

#[test]
fn truncated_files_are_errors() {
    for (path, bytes) in gsf_files() {
        let name = path.display().to_string();
        let f = parse(&bytes, &name).unwrap();
        let r = &f.records[f.records.len() / 2];
        let cuts = [0usize, 3, 7, 10, r.offset as usize + 5, r.offset as usize + r.bytes.len() / 2, bytes.len() - 1];
        for cut in cuts {
            if cut == 0 {
                // An empty file holds no header record.
                let e = parse(&[], &name).unwrap_err();
                assert!(e.to_string().contains("header"), "{e}");
                continue;
            }
            let e = parse(&bytes[..cut], &name).unwrap_err();
            let msg = e.to_string();
            assert!(matches!(e, GsfError::Truncated { .. }), "{name} cut at {cut}: {msg}");
            assert!(msg.contains("truncated") && msg.contains("record"), "{msg}");
            assert!(msg.contains(&name), "{msg}");
        }
    }
}

#[test]
fn subrecord_size_past_the_record_is_an_error() {
    for (path, bytes) in gsf_files() {
        let name = path.display().to_string();
        let f = parse(&bytes, &name).unwrap();
        let p = &f.pings[0];
        let rec = &f.records[p.record];
        let sub = p.subrecords.iter().find(|s| s.id == 1).unwrap();
        let mut bad = bytes.clone();
        let pos = rec.offset as usize + rec.header_len() + sub.header_offset;
        bad[pos + 1..pos + 4].copy_from_slice(&[0x7F, 0xFF, 0xF0]);
        let e = parse(&bad, &name).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, GsfError::Overrun { .. }), "{msg}");
        assert_eq!(e.record(), Some(p.record));
        assert!(msg.contains("depth") && msg.contains("runs past"), "{msg}");
    }
}

#[test]
fn beam_count_larger_than_the_subrecord_is_an_error() {
    for (path, bytes) in gsf_files() {
        let name = path.display().to_string();
        let f = parse(&bytes, &name).unwrap();
        let p = &f.pings[0];
        let rec = &f.records[p.record];
        let mut bad = bytes.clone();
        let pos = rec.offset as usize + rec.header_len() + 16;
        let n = p.number_beams + 100;
        bad[pos..pos + 2].copy_from_slice(&n.to_be_bytes());
        let e = parse(&bad, &name).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, GsfError::Overrun { .. }), "{msg}");
        assert!(msg.contains(&format!("record {} ", p.record)), "{msg}");
        assert!(msg.contains("beam count") && msg.contains("depth"), "{msg}");
    }
}

/// xorshift64*: a small seeded generator for the corruption loop.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn random_corruption_never_panics() {
    let mut rng = Rng(0x5EED_0F65_F00D_1234);
    let (mut ok, mut err) = (0usize, 0usize);
    for (path, bytes) in gsf_files() {
        let name = path.display().to_string();
        // GSF_FUZZ_ITERATIONS=N runs N corruptions per small file (default 400).
        let base: usize = std::env::var("GSF_FUZZ_ITERATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(400);
        let iterations = if bytes.len() > 1_000_000 { base / 10 } else { base };
        // Bytes that hold structure: record size/id words, ping header counts, subrecord
        // identifier words, attitude and parameter counts.  Half the corruptions hit these.
        let f = parse(&bytes, &name).unwrap();
        let mut structural = Vec::new();
        for r in &f.records {
            let o = r.offset as usize;
            structural.extend(o..o + 8);
            match r.record_id() {
                4 | 12 => structural.extend(o + 16..o + 18),
                _ => {}
            }
        }
        for p in &f.pings {
            let o = f.records[p.record].offset as usize + 8;
            structural.extend(o + 16..o + 18);
            for s in &p.subrecords {
                structural.extend(o + s.header_offset..o + s.header_offset + 4);
                if s.id == 100 {
                    structural.extend(o + s.content_offset..o + s.content_offset + 16);
                }
            }
        }
        for _ in 0..iterations {
            let mut b = bytes.clone();
            for _ in 0..1 + rng.below(8) {
                let i = if rng.below(2) == 0 { structural[rng.below(structural.len())] } else { rng.below(b.len()) };
                b[i] = rng.next() as u8;
            }
            if rng.below(4) == 0 {
                let cut = rng.below(b.len());
                b.truncate(cut);
            }
            match parse(&b, &name) {
                Ok(f) => {
                    ok += 1;
                    // The other entry points must not panic on what parsed either.
                    let _ = dump_json(&f);
                    let edits: Vec<PingEdit> = f
                        .pings
                        .iter()
                        .enumerate()
                        .take(3)
                        .map(|(i, p)| PingEdit {
                            ping: i,
                            depth_m: p.depth.clone(),
                            across_m: p.across_track.clone(),
                            along_m: p.along_track.clone(),
                        })
                        .collect();
                    let _ = encode_with_edits(&f, &edits, &[]);
                }
                Err(e) => {
                    err += 1;
                    assert!(e.to_string().contains(&name));
                }
            }
        }
    }
    if data_dir().is_some() {
        assert!(ok + err > 0);
        eprintln!("corruption loop: {ok} parsed, {err} errors, no panic");
    }

    // Under checksums every corruption of record data is caught.
    if let Some((path, bytes)) = small_file("EX1604_0029.gsf") {
        let name = path.display().to_string();
        let f = parse(&bytes, &name).unwrap();
        let ck = with_checksums(&f);
        let g = parse(&ck, &name).unwrap();
        for _ in 0..200 {
            let r = &g.records[rng.below(g.records.len())];
            let body_len = r.body().len();
            if body_len == 0 {
                continue;
            }
            let mut b = ck.clone();
            let pos = r.offset as usize + 12 + rng.below(body_len);
            b[pos] = b[pos].wrapping_add(1 + rng.below(255) as u8);
            let e = parse(&b, &name).unwrap_err();
            assert!(matches!(e, GsfError::BadChecksum { .. }), "{e}");
            assert_eq!(e.record(), Some(r.index));
        }
    }
}

#[test]
fn atomic_write_leaves_no_partial_file() {
    let Some((path, bytes)) = small_file("6_184_1440.gsf") else {
        return;
    };
    let f = parse(&bytes, &path.display().to_string()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.gsf");
    let params = vec![("APPLIED_MRU_HEADING".to_string(), format_angle_param(-1.48))];
    gsf::write_with_edits(&f, &[], &params, &out).unwrap();
    let g = gsf::read(&out).unwrap();
    assert_eq!(g.parameter("APPLIED_MRU_HEADING"), Some("-01.48"));
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 1, "{names:?}");

    // A failing edit writes nothing.
    let bad = dir.path().join("bad.gsf");
    let e = gsf::write_with_edits(
        &f,
        &[PingEdit { ping: 0, depth_m: Some(vec![f64::NAN]), ..Default::default() }],
        &[],
        &bad,
    )
    .unwrap_err();
    assert!(e.to_string().contains("depth"), "{e}");
    assert!(!bad.exists());
    // A missing directory is an I/O error naming the path.
    let e = gsf::write_with_edits(&f, &[], &[], &dir.path().join("no/such/dir.gsf")).unwrap_err();
    assert!(matches!(e, GsfError::Io { .. }) && e.to_string().contains("dir.gsf"));
}
