//! Survey scale: the peak memory of `estimate` does not grow with the number of lines (one
//! line's data and one line's partial are in memory at a time), and a line streamed from its
//! GSF file in small windows gives the α of the line read into memory in one piece.

use crate::common::{json, ok};
use std::path::Path;

#[test]
fn peak_memory_does_not_grow_with_the_lines() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let mut lines = Vec::new();
    for seed in 1..=24 {
        let name = p(&format!("line{seed:02}.gsf"));
        let seed = seed.to_string();
        ok(&["simulate", "--out", &name, "--pings", "6000", "--beams", "40", "--alpha-deg", "1.2", "--seed", &seed]);
        lines.push(name);
    }
    let peak = |files: &[String], json_name: &str| -> (f64, f64) {
        let mut args: Vec<&str> = vec!["estimate", "--bootstrap", "50", "--json"];
        let out = p(json_name);
        args.push(&out);
        args.extend(files.iter().map(|s| s.as_str()));
        ok(&args);
        let e = json(Path::new(&out));
        (e["peak_resident_mib"].as_f64().expect("peak_resident_mib"), e["alpha_deg"].as_f64().unwrap())
    };
    let (four, _) = peak(&lines[..4], "four.json");
    let (twelve, _) = peak(&lines[..12], "twelve.json");
    let (all, alpha) = peak(&lines, "all.json");
    println!("peak resident memory: {four:.1} MiB for 4 lines, {twelve:.1} for 12, {all:.1} for 24; α̂ {alpha}");
    assert!((alpha - 1.2).abs() < 0.02, "α̂ = {alpha}");
    // What keeping the partials would cost: per ping at least its moments (49 numbers), its
    // regressor sums (6), side sums (8), base coefficients (6) and attitude (2), 8 bytes each.
    let kept_per_line_mib = 6000.0 * 71.0 * 8.0 / 1048576.0;
    // The peak moves by a few MiB from run to run as the allocator settles over the first
    // lines (29 to 45 MiB from one line to eight, then within 1 MiB to 24, on one run): the
    // bounds are half of what the partials of the lines added would take, 19 MiB from 12 to
    // 24 lines and 32 MiB from 4 to 24, so that a peak that grows with the lines fails and
    // the allocator's moods do not.
    let bound = |added: usize| 0.5 * added as f64 * kept_per_line_mib;
    assert!(
        all - twelve < bound(12),
        "peak {twelve:.1} MiB for 12 lines, {all:.1} MiB for 24 (bound {:.1})",
        bound(12)
    );
    assert!(all - four < bound(20), "peak {four:.1} MiB for 4 lines, {all:.1} MiB for 24 (bound {:.1})", bound(20));
}

#[test]
fn a_streamed_line_in_small_windows_gives_the_line_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    ok(&["simulate", "--out", &p("line.gsf"), "--pings", "4000", "--alpha-deg", "-0.8", "--seed", "5"]);
    ok(&["estimate", &p("line.gsf"), "--bootstrap", "50", "--json", &p("memory.json")]);
    let text = ok(&[
        "estimate",
        &p("line.gsf"),
        "--bootstrap",
        "50",
        "--stream",
        "--window-beams",
        "60000",
        "--json",
        &p("streamed.json"),
    ]);
    let (a, b) = (json(&dir.path().join("memory.json")), json(&dir.path().join("streamed.json")));
    let (a, b) = (a["alpha_deg"].as_f64().unwrap(), b["alpha_deg"].as_f64().unwrap());
    println!("α̂ in memory {a}, streamed in windows {b}: {text}");
    assert!((a - b).abs() < 1e-9, "α̂ {a} in memory, {b} streamed");
    assert!((a + 0.8).abs() < 0.03);
}
