//! Survey scale: the peak memory of `estimate` does not grow with the number of lines (one
//! line's data and one line's partial are in memory at a time), and a line streamed from its
//! GSF file in small windows gives the α of the line read into memory in one piece.

use std::path::Path;
use std::process::Command;

fn mrualign(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_mrualign")).args(args).output().expect("run mrualign");
    assert!(out.status.success(), "mrualign {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn peak_memory_does_not_grow_with_the_lines() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let mut lines = Vec::new();
    for seed in 1..=24 {
        let name = p(&format!("line{seed:02}.gsf"));
        let seed = seed.to_string();
        mrualign(&[
            "simulate",
            "--out",
            &name,
            "--pings",
            "6000",
            "--beams",
            "40",
            "--alpha-deg",
            "1.2",
            "--seed",
            &seed,
        ]);
        lines.push(name);
    }
    let peak = |files: &[String], json_name: &str| -> (f64, f64) {
        let mut args: Vec<&str> = vec!["estimate", "--bootstrap", "50", "--json"];
        let out = p(json_name);
        args.push(&out);
        args.extend(files.iter().map(|s| s.as_str()));
        mrualign(&args);
        let e = json(Path::new(&out));
        (e["peak_resident_mib"].as_f64().expect("peak_resident_mib"), e["alpha_deg"].as_f64().unwrap())
    };
    let (one, _) = peak(&lines[..1], "one.json");
    let (eight, _) = peak(&lines[..8], "eight.json");
    let (all, alpha) = peak(&lines, "all.json");
    println!("peak resident memory: {one:.1} MiB for 1 line, {eight:.1} for 8, {all:.1} for 24; α̂ {alpha}");
    assert!((alpha - 1.2).abs() < 0.02, "α̂ = {alpha}");
    // The partials (some 0.6 KB a ping) of 16 more lines of 6000 pings would add 54 MiB if
    // they were kept. The allocator settles over the first few lines (a few MiB) and the
    // peak moves by a MiB or two from run to run.
    assert!(all - eight < 10.0, "peak {eight:.1} MiB for eight lines, {all:.1} MiB for 24");
    assert!(all - one < 16.0, "peak {one:.1} MiB for one line, {all:.1} MiB for 24");
}

#[test]
fn a_streamed_line_in_small_windows_gives_the_line_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    mrualign(&["simulate", "--out", &p("line.gsf"), "--pings", "4000", "--alpha-deg", "-0.8", "--seed", "5"]);
    mrualign(&["estimate", &p("line.gsf"), "--bootstrap", "50", "--json", &p("memory.json")]);
    let text = mrualign(&[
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
