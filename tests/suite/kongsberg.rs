//! The Kongsberg readers against the real files in ../shared/data/kongsberg and independent
//! decodings of them: pykmall for `.kmall` (`scripts/fixtures_kmall.py`), a decoder written
//! from the format specification with Python's `struct` for `.all` (`scripts/fixtures_all.py`),
//! both in tests/fixtures/kongsberg/. Each test prints a notice and checks nothing where the
//! data folder is absent.

use crate::common::{data_file, fails, gsfpy, json, ok, python_check, s};
use mrualign::geometry::{BeamPosition, PingFrame, RollPitch};
use mrualign::io::kongsberg::{all, dump, kmall, KongsbergLine};
use serde_json::Value;
use std::path::{Path, PathBuf};

const KMALL: [&str; 2] = ["OS01.kmall", "eg.kmall"];
const ALL: [&str; 2] = ["EM122_0243.all", "EM2040_Belgica_0077.all"];

fn file(name: &str) -> Option<PathBuf> {
    data_file(&format!("kongsberg/{name}"))
}

fn fixture(name: &str) -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/kongsberg").join(format!("{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Two decoded values agree: the same float32 (or float64) widened alike, so to rounding.
fn same(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{what}: {a} against {b}");
}

/// The left-to-right sum the fixture scripts make.
fn sum(v: &Value) -> f64 {
    v.as_array().unwrap().iter().fold(0.0, |s, x| s + num(x))
}

/// Every key of `keys` of `ours` and `theirs` (pings or attitude rows) agrees; the sums of
/// every beam array agree with the fixture's `sums`, its `beams` where it lists them.
fn same_pings(ours: &Value, theirs: &Value, keys: &[&str], arrays: &[&str], file: &str) {
    let (ours, theirs) = (ours.as_array().unwrap(), theirs.as_array().unwrap());
    assert_eq!(ours.len(), theirs.len(), "{file}: pings");
    for (i, (o, t)) in ours.iter().zip(theirs).enumerate() {
        for k in keys {
            same(num(&o[*k]), num(&t[*k]), &format!("{file} ping {i} {k}"));
        }
        for a in arrays {
            same(sum(&o["beams"][*a]), num(&t["sums"][*a]), &format!("{file} ping {i} sum of {a}"));
            if !t["beams"].is_null() {
                let (ob, tb) = (o["beams"][*a].as_array().unwrap(), t["beams"][*a].as_array().unwrap());
                assert_eq!(ob.len(), tb.len(), "{file} ping {i} {a}");
                for (k, (x, y)) in ob.iter().zip(tb).enumerate() {
                    same(num(x), num(y), &format!("{file} ping {i} {a}[{k}]"));
                }
            }
        }
    }
}

fn same_rows(ours: &Value, theirs: &Value, columns: usize, what: &str) {
    let (ours, theirs) = (ours.as_array().unwrap(), theirs.as_array().unwrap());
    assert_eq!(ours.len(), theirs.len(), "{what}: rows");
    for (i, (o, t)) in ours.iter().zip(theirs).enumerate() {
        for c in 0..columns {
            same(num(&o[c]), num(&t[c]), &format!("{what} row {i} column {c}"));
        }
    }
}

#[test]
fn kmall_dump_agrees_with_pykmall() {
    for name in KMALL {
        let Some(path) = file(name) else { return };
        let ours = dump::kmall_json(&kmall::read(&path).unwrap());
        let theirs = fixture(name);
        assert_eq!(ours["datagrams"], theirs["datagrams"], "{name}");
        let keys = [
            "time_s",
            "ping_counter",
            "rx_fan_index",
            "dgm_version",
            "heading_deg",
            "tx_transducer_depth_m",
            "z_water_level_m",
            "latitude_deg",
            "longitude_deg",
            "number_soundings",
            "number_main",
        ];
        let arrays = ["z_m", "y_m", "x_m", "beam_angle_deg", "travel_time_s", "detection_type"];
        same_pings(&ours["pings"], &theirs["pings"], &keys, &arrays, name);
        same_rows(&ours["attitude"], &theirs["attitude"], 5, &format!("{name} attitude"));
        // pykmall 1.1.1 reads a u8 after #IIP's status ("3H1B"), the text's first character.
        let text = ours["installation"].as_str().unwrap();
        assert_eq!(&text[1..], theirs["installation"].as_str().unwrap(), "{name}");
        assert!(text.starts_with("OSCV:"), "{name}: {}", &text[..20]);
    }
}

#[test]
fn all_dump_agrees_with_the_specification_decoder() {
    for name in ALL {
        let Some(path) = file(name) else { return };
        let ours = dump::all_json(&all::read(&path).unwrap());
        let theirs = fixture(name);
        assert_eq!(ours["datagrams"], theirs["datagrams"], "{name}");
        assert_eq!(ours["checksums_ok"], theirs["checksums_ok"], "{name}");
        let keys = [
            "time_s",
            "ping_counter",
            "serial",
            "model",
            "heading_deg",
            "sound_speed_m_s",
            "tx_transducer_depth_m",
            "number_beams",
            "number_valid",
        ];
        let arrays = ["z_m", "y_m", "x_m", "detection_info", "quality_factor"];
        same_pings(&ours["pings"], &theirs["pings"], &keys, &arrays, name);
        same_rows(&ours["attitude"], &theirs["attitude"], 6, &format!("{name} attitude"));
        same_rows(&ours["network_attitude"], &theirs["network_attitude"], 5, &format!("{name} network attitude"));
        // The fixture keeps the descriptor byte; the reader its motion sensor (bits 4–5).
        for (kind, col) in [("attitude", 6), ("network_attitude", 5)] {
            for (o, t) in ours[kind].as_array().unwrap().iter().zip(theirs[kind].as_array().unwrap()) {
                assert_eq!(o[col].as_u64().unwrap(), (t[col].as_u64().unwrap() >> 4) & 3, "{name} {kind} sensor");
            }
        }
        assert_eq!(ours["installation"], theirs["installation"], "{name}");
        same_rows(&ours["positions"], &theirs["positions"], 4, &format!("{name} positions"));
        // Each ping's position is the active system's at its time.
        let (_, read) = all::read_line(&path).unwrap();
        let active: Vec<&Value> =
            theirs["positions"].as_array().unwrap().iter().filter(|p| num(&p[3]) >= 128.0).collect();
        let lat = read.line.pings.latitude_deg.as_ref().expect("positions");
        let (lo, hi) = active
            .iter()
            .map(|p| num(&p[1]))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        assert!(
            lat.iter().all(|l| l.is_nan() || (lo - 1e-9..=hi + 1e-9).contains(l)),
            "{name}: {lat:?} outside {lo}..{hi}"
        );
        assert!(lat.iter().any(|l| !l.is_nan()), "{name}: no ping has a position");
        let (raw_ours, raw_theirs) =
            (ours["raw_range_angle"].as_array().unwrap(), theirs["raw_range_angle"].as_array().unwrap());
        assert_eq!(raw_ours.len(), raw_theirs.len(), "{name}: raw range and angle datagrams");
        for (o, t) in raw_ours.iter().zip(raw_theirs) {
            assert_eq!(o["ping_counter"], t["ping_counter"]);
            assert_eq!(o["beam_angle_deg"].as_array().unwrap().len() as u64, t["number_beams"].as_u64().unwrap());
            for a in ["beam_angle_deg", "travel_time_s"] {
                same(sum(&o[a]), num(&t["sums"][a]), &format!("{name} raw range and angle {a}"));
            }
        }
    }
}

/// A ping's time and its soundings' (x, y, z) as the file records them.
type Recorded = (f64, Vec<[f64; 3]>);

/// The line of a shared file and the soundings of its pings as recorded, in the line's
/// order (the pings of a line are the file's swaths in time order, receivers joined).
fn line_and_recorded(name: &str, path: &Path) -> (KongsbergLine, Vec<Recorded>) {
    let mut recorded: Vec<Recorded> = Vec::new();
    let mut keys: Vec<u16> = Vec::new();
    // A datagram of a ping already begun among the last few (another fan or receiver) joins it.
    let mut push = |t: f64, key: u16, xyz: Vec<[f64; 3]>| {
        let recent = keys.len().saturating_sub(8);
        match keys[recent..].iter().rposition(|k| *k == key) {
            Some(k) => recorded[recent + k].1.extend(xyz),
            None => {
                recorded.push((t, xyz));
                keys.push(key);
            }
        }
    };
    let line = if name.ends_with(".kmall") {
        let (f, line) = kmall::read_line(path).unwrap();
        for p in &f.pings {
            let s = &p.soundings;
            let xyz = (0..p.number_main).map(|k| [s.x_m[k], s.y_m[k], s.z_m[k]]).collect();
            push(p.time_s, p.ping_counter, xyz);
        }
        line
    } else {
        let (f, line) = all::read_line(path).unwrap();
        for p in &f.pings {
            let xyz = (0..p.z_m.len()).map(|k| [p.x_m[k], p.y_m[k], p.z_m[k]]).collect();
            push(p.time_s, p.ping_counter, xyz);
        }
        line
    };
    (line, recorded)
}

/// Back-computed to the transducer-frame vector (§2.3 step 2) and re-georeferenced under the
/// same attitude, heave and lever arm, every valid beam of every shared file gives the
/// recorded sounding back, in the file's own coordinates, within 1 cm.
#[test]
fn back_computation_gives_the_recorded_soundings_within_1_cm() {
    for name in KMALL.iter().chain(&ALL) {
        let Some(path) = file(name) else { return };
        let (k, recorded) = line_and_recorded(name, &path);
        let line = &k.line;
        assert!(line.ping_count() > 0, "{name}");
        let (mut worst, mut checked) = (0.0f64, 0);
        for i in 0..line.ping_count() {
            let att = RollPitch { roll: line.pings.roll[i], pitch: line.pings.pitch[i] };
            let frame = PingFrame::new(att, line.pings.heave_m[i], line.lever_arm_m);
            let (_, rec) = recorded.iter().find(|(t, _)| *t == line.pings.time_s[i]).expect("the ping in the file");
            let r = line.beam_range(i);
            assert_eq!(r.len(), rec.len(), "{name} ping {i}");
            for (j, want) in r.zip(rec) {
                if !line.beams.valid[j] {
                    continue;
                }
                let b = &line.beams;
                let v = frame.back_compute(BeamPosition {
                    along_m: b.along_m[j],
                    across_m: b.across_m[j],
                    depth_m: b.depth_m[j],
                });
                let got = k.convention.file_coordinates(line, i, frame.georeference(v));
                let err = (0..3).map(|c| (got[c] - want[c]).abs()).fold(0.0, f64::max);
                worst = worst.max(err);
                checked += 1;
            }
        }
        assert!(checked > 100, "{name}: {checked} beams");
        assert!(worst < 0.01, "{name}: worst {worst} m");
        eprintln!("{name}: {checked} beams back-computed and re-georeferenced, worst {worst:.2e} m");
    }
}

/// The straight-ray vector of each beam, back-computed with the attitude the line says the
/// system applied, points across the swath at the angle the file recorded for the beam (re
/// the receive array, turned by the array's mounting roll), to what ray bending leaves; and it
/// is as long as half the two-way travel time at 1500 m/s, to the sound speed's few per cent.
/// The test that tells the attitude right: the ping's mean angle difference does not follow
/// its roll (slope 0 where the roll applied is the system's, 1 where none was, 2 where its
/// sign is wrong), within ±30° of the array's normal, where ray bending is least. The slope
/// is held where the line's roll spans more than a degree.
///
/// `EM122_0243.all` (3.5 km deep, 5 s from a ping to its beams' reception) is the one that
/// tells at what time: with the attitude at the ping's time its nine pings gave a mean
/// difference of +0.65° that followed the roll at 1.46 per degree; at the median beam's
/// reception, −0.007° and +0.04 per degree.
#[test]
fn beams_point_where_the_recorded_angles_say() {
    const NEAR_NADIR_DEG: f64 = 30.0;
    for name in ["OS01.kmall", "eg.kmall", "EM2040_Belgica_0077.all", "EM122_0243.all"] {
        let Some(path) = file(name) else { return };
        let (k, _) = line_and_recorded(name, &path);
        let line = &k.line;
        let angles = line.beams.beam_angle_deg.as_ref().expect("beam angles");
        // A ping of two receivers holds the first one's beams first; the line's transducer is
        // the first receiver, so the second's rays start 0.76 m from where they are taken to
        // (EM2040_Belgica_0077.all): only the first receiver's are held to their angles.
        let first_receiver =
            if name.ends_with(".all") { all::read(&path).unwrap().pings[0].z_m.len() } else { usize::MAX };
        let times = line.beams.travel_time_s.as_ref().expect("travel times");
        let (mut per_ping, mut ratios) = (Vec::new(), Vec::new());
        for i in 0..line.ping_count() {
            let att = RollPitch { roll: line.pings.roll[i], pitch: line.pings.pitch[i] };
            let frame = PingFrame::new(att, line.pings.heave_m[i], line.lever_arm_m);
            let mut d = Vec::new();
            let r = line.beam_range(i);
            let first = r.start;
            for j in
                r.filter(|&j| line.beams.valid[j] && angles[j].abs() < NEAR_NADIR_DEG && j - first < first_receiver)
            {
                let b = &line.beams;
                let v = frame.back_compute(BeamPosition {
                    along_m: b.along_m[j],
                    across_m: b.across_m[j],
                    depth_m: b.depth_m[j],
                });
                d.push(v.y.atan2(v.z).to_degrees() - angles[j]);
                ratios.push(v.norm() / (times[j] * 1500.0 / 2.0));
            }
            if !d.is_empty() {
                per_ping.push((att.roll.to_degrees(), d.iter().sum::<f64>() / d.len() as f64));
            }
        }
        let n = per_ping.len() as f64;
        let (mr, md) = (per_ping.iter().map(|p| p.0).sum::<f64>() / n, per_ping.iter().map(|p| p.1).sum::<f64>() / n);
        let var = per_ping.iter().map(|p| (p.0 - mr).powi(2)).sum::<f64>();
        let slope = per_ping.iter().map(|p| (p.0 - mr) * (p.1 - md)).sum::<f64>() / var;
        let ratio = ratios.iter().sum::<f64>() / ratios.len() as f64;
        eprintln!(
            "{name}: {} pings, roll {:.2}° to {:.2}°: angle difference {md:+.3}° on average, {slope:+.3} per degree of roll; |v|/(c t/2) {ratio:.4}",
            per_ping.len(),
            per_ping.iter().map(|p| p.0).fold(f64::INFINITY, f64::min),
            per_ping.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
        );
        let span = per_ping.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
            - per_ping.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
        assert!(span < 1.0 || slope.abs() < 0.5, "{name}: the beams' angles follow the roll: {slope:+.3} per degree");
        assert!(md.abs() < 1.0, "{name}: the beams are tilted by {md:+.3}°");
        assert!((ratio - 1.0).abs() < 0.03, "{name}: |v|/(c t/2) = {ratio}");
    }
}

/// `correct` from a Kongsberg file writes GSF (read by libgsf) and the text format, never the
/// raw format, and leaves the raw file as it was; `estimate` takes a folder of mixed formats.
#[test]
fn kongsberg_lines_are_estimated_and_corrected_into_gsf() {
    let (Some(os01), Some(belgica), Some(gsf)) =
        (file("OS01.kmall"), file("EM2040_Belgica_0077.all"), data_file("gsfpy_test_data.gsf"))
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mrualign-kongsberg-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let raw = std::fs::read(&os01).unwrap();
    let input = dir.join("OS01.kmall");
    std::fs::write(&input, &raw).unwrap();
    for other in [&belgica, &gsf] {
        std::fs::copy(other, dir.join(other.file_name().unwrap())).unwrap();
    }
    let survey = dir.join("survey.json");
    let said = ok(&["estimate", s(&dir), "--json", s(&survey)]);
    let lines = json(&survey)["lines"].as_array().unwrap().len();
    assert_eq!(lines, 3, "a .kmall, a .all and a .gsf line");
    // Lines too short to tell say so, without a value (the JSON keeps it, not identifiable).
    for l in json(&survey)["lines"].as_array().unwrap() {
        if l["identifiable"] == false {
            let file = l["file"].as_str().unwrap();
            assert!(said.contains(&format!("  {file}: cannot tell α: ")), "{said}");
            assert!(!said.contains(&format!("  {file}: α = ")), "{said}");
        }
    }

    let (out_gsf, out_csv) = (dir.join("os01.gsf"), dir.join("os01.csv"));
    ok(&["correct", s(&input), "--alpha-deg", "0.5", "--out", s(&out_gsf)]);
    ok(&["correct", s(&input), "--alpha-deg", "0.5", "--out", s(&out_csv)]);
    let e = fails(&["correct", s(&input), "--alpha-deg", "0.5", "--out", s(&dir.join("x.kmall"))]);
    assert!(e.contains("only read"), "{e}");
    let e = fails(&["correct", s(&input), "--alpha-deg", "0.5", "--out", s(&input)]);
    assert!(e.contains("would replace the input"), "{e}");
    assert_eq!(std::fs::read(&input).unwrap(), raw, "the raw file is unchanged");
    assert!(!dir.join("x.kmall").exists());
    let (k, _) = line_and_recorded("OS01.kmall", &os01);
    let text = std::fs::read_to_string(&out_csv).unwrap();
    assert!(text.contains("# applied_mru_heading_deg: 0.5"), "the text line records what was applied");
    if let Some(v) = gsfpy(&[&out_gsf]) {
        let pings = v["files"][0]["pings"].as_array().map(|p| p.len()).unwrap_or(0);
        assert_eq!(pings, k.line.ping_count(), "libgsf reads every ping of the corrected line: {v}");
    }
    // Uncorrected into GSF, a line's depths are below the water line, as the system's are
    // (z_reRefPoint − z_waterLevelReRefPoint), to the GSF depth corrector's 0.01 m.
    let zero = dir.join("zero.gsf");
    ok(&["correct", s(&input), "--alpha-deg", "0", "--out", s(&zero)]);
    if let Some(v) = gsfpy(&[&zero]) {
        let theirs = fixture("OS01.kmall");
        let mut listed: Vec<&Value> = theirs["pings"].as_array().unwrap().iter().collect();
        listed.sort_by(|a, b| num(&a["time_s"]).total_cmp(&num(&b["time_s"])));
        let gsf_pings = v["files"][0]["pings"].as_array().unwrap();
        let mut compared = 0;
        for (p, g) in listed.iter().zip(gsf_pings).filter(|(p, _)| !p["beams"].is_null()) {
            let (z, wl) = (p["beams"]["z_m"].as_array().unwrap(), num(&p["z_water_level_m"]));
            let depth = g["depth"].as_array().unwrap();
            for (k, (zk, d)) in z.iter().zip(depth).enumerate() {
                if p["beams"]["detection_type"][k] == 0 {
                    let want = num(zk) - wl;
                    assert!((num(d) - want).abs() < 0.011, "beam {k}: libgsf reads {d}, the system's depth is {want}");
                    compared += 1;
                }
            }
        }
        assert!(compared > 500, "{compared} beams compared");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// What pykmall reads of `.kmall` files (`scripts/check_pykmall.py`), where it is installed
/// (where MRUALIGN_REQUIRE_PYKMALL=1, it must be).
fn pykmall(paths: &[&Path]) -> Option<Value> {
    python_check("check_pykmall.py", paths, "MRUALIGN_REQUIRE_PYKMALL", "pykmall")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mrualign-kongsberg-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `simulate --out x.kmall` writes a line that `estimate` reads back to its α (within 0.01°)
/// with the heading offset to enter, and that pykmall reads as mrualign does. A line whose
/// installation already holds the right offset (the vessel's attitude written as the
/// sensor's, turned by it) gives α ≈ 0 and proposes the offset it has: the writer and the
/// reader turn the attitude the same way.
#[test]
fn simulated_kmall_gives_alpha_and_the_heading_offset_to_enter() {
    let dir = scratch("simulated");
    let x = dir.join("x.kmall");
    ok(&["simulate", "--out", s(&x), "--alpha-deg", "1.5", "--pings", "1200", "--beams", "64"]);
    let est = dir.join("x.json");
    let said = ok(&["estimate", s(&x), "--json", s(&est)]);
    let e = json(&est);
    let alpha = num(&e["alpha_deg"]);
    assert!((alpha - 1.5).abs() < 0.01, "α = {alpha}");
    let advice = &e["installation"][0];
    assert_eq!(advice["parameter"], "ATTI_1 H (#IIP)");
    assert_eq!(num(&advice["current"]), 0.0);
    same(num(&advice["proposed"]), alpha, "proposed heading offset");
    assert!(said.contains("set it to +1.5"), "{said}");
    eprintln!("x.kmall: α = {alpha}° ± {}°, proposed {}", num(&e["alpha_stderr_deg"]), advice["proposed"]);

    let sim = mrualign::sim::simulate(&mrualign::sim::SimConfig { pings: 1200, beams: 64, ..Default::default() });
    let mut truth = sim.truth.clone();
    truth.applied_alpha_deg = 1.5;
    let y = dir.join("y.kmall");
    std::fs::write(&y, mrualign::io::kongsberg::kmall_write::kmall_bytes(&truth).unwrap()).unwrap();
    let est_y = dir.join("y.json");
    ok(&["estimate", s(&y), "--json", s(&est_y)]);
    let e = json(&est_y);
    let residual = num(&e["alpha_deg"]);
    assert!(residual.abs() < 0.01, "α = {residual} on a line whose offset is already right");
    eprintln!("y.kmall (H = 1.5° already): α = {residual}°, proposed {}", e["installation"][0]["proposed"]);
    assert!((num(&e["installation"][0]["proposed"]) - 1.5).abs() < 0.01, "{}", e["installation"]);

    // pykmall reads the written file as mrualign's reader does.
    if let Some(v) = pykmall(&[&x]) {
        let theirs = &v["files"][0];
        let ours = dump::kmall_json(&kmall::read(&x).unwrap());
        assert_eq!(ours["datagrams"], theirs["datagrams"]);
        let keys = ["time_s", "ping_counter", "heading_deg", "number_soundings", "number_main"];
        let arrays = ["z_m", "y_m", "x_m", "beam_angle_deg", "travel_time_s", "detection_type"];
        same_pings(&ours["pings"], &theirs["pings"], &keys, &arrays, "x.kmall");
        same_rows(&ours["attitude"], &theirs["attitude"], 5, "x.kmall attitude");
        assert_eq!(&ours["installation"].as_str().unwrap()[1..], theirs["installation"].as_str().unwrap());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `inject` takes a Kongsberg line (into GSF or the text format); the shared files are too
/// short to tell α, and the estimate of the injected line says so, with its reason, exit 0.
#[test]
fn injected_kongsberg_lines_say_they_cannot_tell() {
    let dir = scratch("inject");
    for name in ["OS01.kmall", "EM2040_Belgica_0077.all"] {
        let Some(path) = file(name) else { return };
        for out in ["injected.gsf", "injected.csv"] {
            let out = dir.join(format!("{name}.{out}"));
            let said = ok(&["inject", s(&path), "--alpha-deg", "1.0", "--out", s(&out)]);
            assert!(said.contains("injected α = 1°"), "{said}");
            let est = dir.join("e.json");
            ok(&["estimate", s(&out), "--json", s(&est)]);
            let e = json(&est);
            assert_eq!(e["identifiable"], false, "{name}: {e}");
            assert!(!e["why"].as_array().unwrap().is_empty(), "{name}: a reason");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A Kongsberg file cut short or with a byte changed is refused with an error that names the
/// file, the datagram, its type and byte offset, and the field; never a panic.
#[test]
fn truncated_and_corrupted_files_name_the_datagram_and_offset() {
    let dir = scratch("corrupt");
    for name in KMALL.iter().chain(&ALL) {
        let Some(path) = file(name) else { return };
        let bytes = std::fs::read(&path).unwrap();
        let bad = dir.join(name);
        let read = |b: &[u8]| {
            std::fs::write(&bad, b).unwrap();
            if name.ends_with(".kmall") {
                kmall::read(&bad).map(|_| ()).map_err(|e| e.to_string())
            } else {
                all::read(&bad).map(|_| ()).map_err(|e| e.to_string())
            }
        };
        // Cut inside the second datagram, and 7 bytes before the end.
        for cut in [bytes.len() / 3, bytes.len() - 7] {
            let e = read(&bytes[..cut]).unwrap_err();
            assert!(
                e.contains(s(&bad)) && e.contains("datagram") && e.contains("byte offset"),
                "{name} cut at {cut}: {e}"
            );
            assert!(e.contains("truncated"), "{name} cut at {cut}: {e}");
        }
        // The first datagram's length made absurd.
        let mut b = bytes.clone();
        b[..4].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = read(&b).unwrap_err();
        assert!(e.contains("datagram 0") && e.contains("byte offset 0"), "{name}: {e}");
        // A byte of the last datagram changed: .all's checksum, .kmall's repeated length.
        let mut b = bytes.clone();
        let at = b.len() - 2;
        b[at] ^= 0x10;
        let e = read(&b).unwrap_err();
        let expected = if name.ends_with(".all") { "checksum" } else { "repeated at the end" };
        assert!(e.contains(expected) && e.contains("byte offset"), "{name}: {e}");
    }
    // Not a Kongsberg file at all.
    let gsf = dir.join("not.kmall");
    std::fs::write(&gsf, b"this is a text file, not a datagram stream\n").unwrap();
    let e = fails(&["estimate", s(&gsf)]);
    assert!(e.contains("not.kmall") && e.contains("datagram 0"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `estimate --joint` on a `.kmall` line with a roll scale error and a latency says what to
/// enter for the parameters it finds present: the heading offset and the delay, each the
/// recorded value plus the estimate, and the sensor's own roll scale (#IIP has no setting).
#[test]
fn joint_estimate_on_kmall_proposes_the_delay_too() {
    let dir = scratch("joint");
    let x = dir.join("x.kmall");
    ok(&[
        "simulate",
        "--out",
        s(&x),
        "--alpha-deg",
        "1.5",
        "--roll-scale",
        "0.02",
        "--latency-s",
        "0.05",
        "--seed",
        "21",
    ]);
    let est = dir.join("j.json");
    let said = ok(&["estimate", s(&x), "--joint", "--json", s(&est)]);
    let e = json(&est);
    let advice = e["installation"].as_array().expect("advice");
    let find = |p: &str| advice.iter().find(|a| a["parameter"] == p);
    let heading = find("ATTI_1 H (#IIP)").expect("the heading offset");
    same(num(&heading["proposed"]), num(&e["alpha_deg"]), "heading offset");
    if e["parameters"].as_array().unwrap().iter().any(|p| p["name"] == "latency_s" && p["present"] == true) {
        let delay = find("ATTI_1 D (#IIP)").expect("the delay");
        same(num(&delay["proposed"]), num(&e["latency_s"]) * 1e3, "delay in ms");
        eprintln!(
            "joint on x.kmall: τ = {} ± {} s → ATTI_1 D {} ms",
            e["latency_s"], e["latency_stderr_s"], delay["proposed"]
        );
    }
    assert!(
        advice.iter().all(|a| !a["parameter"].as_str().unwrap().contains("MAS")),
        "no roll scale setting in .kmall"
    );
    assert!(said.contains("installation: ATTI_1 H (#IIP)"), "{said}");
    let _ = std::fs::remove_dir_all(&dir);
}
