//! `mrualign report` as a user runs it: the files it writes, a self-contained page, the map
//! of a multi-line survey, α from an estimate file, and quiet output when not on a terminal.

use crate::common::{json, mrualign};
use mrualign::io::text;
use mrualign::report::asc;
use mrualign::sim::{simulate, SimConfig};
use std::path::Path;

fn ok(args: &[&str]) -> std::process::Output {
    let out = mrualign(args);
    assert!(out.status.success(), "mrualign {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn png_size(path: &Path) -> (u32, u32) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let r = dec.read_info().unwrap();
    let i = r.info();
    (i.width, i.height)
}

/// Checks a report folder: the page embeds every figure and fetches nothing.
fn check_page(dir: &Path) -> String {
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    let images = html.matches("<img ").count();
    assert!(images >= 5, "{images} images");
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), images, "every image is embedded");
    for banned in ["http://", "https://", "<script", "<link", "src=\"file", "url("] {
        assert!(!html.contains(banned), "the page holds `{banned}`");
    }
    for f in ["terrain", "scatter", "slope_curve", "spectra", "s44", "hillshade_before", "hillshade_after"] {
        let (w, h) = png_size(&dir.join(format!("{f}.png")));
        assert!(w > 100 && h > 100, "{f}.png is {w}×{h}");
    }
    html
}

#[test]
fn one_line_with_alpha_from_an_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    ok(&["simulate", "--out", &p("line.csv"), "--pings", "800", "--seed", "4"]);
    ok(&["estimate", &p("line.csv"), "--json", &p("e.json"), "--bootstrap", "50"]);
    // The CPU backend: `auto` would say on stderr which adapter it took.
    let out = ok(&["report", &p("line.csv"), "--out", &p("rep"), "--from", &p("e.json"), "--backend", "cpu"]);
    // Not a terminal: no progress bar on stderr.
    assert!(out.stderr.is_empty(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("stripes:") && stdout.contains("index.html"), "{stdout}");
    let rep = dir.path().join("rep");
    let html = check_page(&rep);
    assert!(html.contains("from ") && html.contains("misalignment"));
    let e = json(&dir.path().join("e.json"));
    let s = json(&rep.join("summary.json"));
    assert_eq!(s["alpha_deg"], e["alpha_deg"]);
    assert_eq!(s["alpha_stderr_deg"], e["alpha_stderr_deg"]);
    assert!(s["alpha_source"].as_str().unwrap().starts_with("from "));
    assert!(s["estimate"].is_null());
    assert_eq!(s["grid"]["frame"]["track"]["along_from"], "positions");
    assert!(s["stripes"]["ratio"].as_f64().unwrap() > 10.0, "{}", s["stripes"]);
    assert_eq!(s["s44"].as_array().unwrap().len(), 5);
    for key in ["scatter_fits_before", "scatter_fits_after", "diagnosis_text", "zero_crossing_deg", "files"] {
        assert!(!s[key].is_null(), "summary.json lacks {key}");
    }
    for f in s["files"].as_array().unwrap() {
        assert!(rep.join(f.as_str().unwrap()).is_file(), "{f} listed but not written");
    }
    // The grid opens as an ESRI ASCII grid of elevations.
    let g = asc::read_grid(&rep.join("terrain_before.asc")).unwrap();
    let (lo, hi) = g.range().unwrap();
    assert!(lo > -90.0 && hi < -60.0, "elevations {lo} … {hi}");
    assert_eq!(
        (g.columns, g.rows),
        (s["grid"]["columns"].as_u64().unwrap() as usize, s["grid"]["rows"].as_u64().unwrap() as usize)
    );
    // A rerun into the same folder replaces the files.
    ok(&["report", &p("line.csv"), "--out", &p("rep"), "--alpha-deg", "1.5"]);
    let s = json(&rep.join("summary.json"));
    assert_eq!(s["alpha_deg"], 1.5);
    assert!(s["alpha_interval_95_deg"].is_null());
}

#[test]
fn a_survey_of_lines_on_the_map_and_a_line_without_positions() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let base = SimConfig { pings: 500, ..Default::default() };
    let out = simulate(&SimConfig { seed: 2, ..base.clone() }).recorded;
    let back = simulate(&SimConfig { seed: 3, course_deg: 215.0, ..base.clone() }).recorded;
    let mut blind = simulate(&SimConfig { seed: 5, ..base }).recorded;
    blind.pings.latitude_deg = None;
    blind.pings.longitude_deg = None;
    text::write_line(Path::new(&p("a_out.csv")), &out).unwrap();
    text::write_line(Path::new(&p("b_back.csv")), &back).unwrap();
    text::write_line(Path::new(&p("c_blind.csv")), &blind).unwrap();
    let lines = dir.path().join("lines");
    std::fs::create_dir(&lines).unwrap();
    for f in ["a_out.csv", "b_back.csv", "c_blind.csv"] {
        std::fs::rename(dir.path().join(f), lines.join(f)).unwrap();
    }
    let out = ok(&["report", lines.to_str().unwrap(), "--out", &p("rep"), "--alpha-deg", "2"]);
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("lines without positions") && stdout.contains("c_blind.csv"), "{stdout}");
    let rep = dir.path().join("rep");
    let html = check_page(&rep);
    assert!(html.contains("left off the map") && html.contains("c_blind.csv"));
    let s = json(&rep.join("summary.json"));
    assert_eq!(s["grid"]["frame"]["map"]["zone"]["number"], 51);
    assert_eq!(s["lines_without_positions"].as_array().unwrap().len(), 1);
    // Light from straight ahead of the longest line with positions: its course, 35°.
    let az = s["grid"]["light"]["azimuth_deg"].as_f64().unwrap();
    assert!((az - 35.0).abs() < 1.0 || (az - 215.0).abs() < 1.0, "{az}");
    let prj = std::fs::read_to_string(rep.join("terrain_before.prj")).unwrap();
    assert!(prj.contains("UTM_Zone_51N") && prj.contains("\"Central_Meridian\",123.0"), "{prj}");
    let g = asc::read_grid(&rep.join("terrain_before.asc")).unwrap();
    assert!(g.x_min > 400_000.0 && g.x_min < 600_000.0 && g.y_min > 3_300_000.0, "{} {}", g.x_min, g.y_min);
    // The longest line is also shown, and measured, in its own track coordinates.
    assert!(rep.join("track_terrain.png").is_file() && rep.join("track_before.asc").is_file());
    assert!(s["stripes"]["ratio"].as_f64().unwrap() > 1.0);
}

#[test]
fn alpha_and_from_exclude_each_other_and_a_bad_estimate_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    ok(&["simulate", "--out", &p("line.csv"), "--pings", "100"]);
    let both = mrualign(&["report", &p("line.csv"), "--out", &p("rep"), "--alpha-deg", "1", "--from", &p("e.json")]);
    assert!(!both.status.success());
    std::fs::write(p("e.json"), "{\"alpha\": 1}").unwrap();
    let bad = mrualign(&["report", &p("line.csv"), "--out", &p("rep"), "--from", &p("e.json")]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("e.json") && err.contains("alpha_deg"), "{err}");
}
