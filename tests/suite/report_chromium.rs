//! The report opens in a real browser: headless Chromium loads `index.html` from the file
//! system, every image decodes (naturalWidth > 0) and nothing reaches the console.
//!
//! Where Chromium is not installed the test says so and passes, unless
//! MRUALIGN_REQUIRE_CHROMIUM=1 (CI sets it: `.ci/run.report-snippet`). MRUALIGN_CHROMIUM names
//! the browser where it is not `chromium` or `chromium-browser` on the PATH.
//!
//! How: a copy of the page gets a small probe script that records window errors and
//! console.error calls and, on load, writes each image's state into the DOM; Chromium's
//! `--dump-dom` prints the DOM, and `--enable-logging=stderr --v=0` prints every console
//! message as an `INFO:CONSOLE` line, so a message the probe did not see is caught there.

use mrualign::engine::cpu::CpuEngine;
use mrualign::report::{build, write, AlphaChoice, ReportConfig};
use mrualign::sim::{simulate, SimConfig};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const PROBE: &str = r#"<script>
window.__mrualignErrors = [];
window.addEventListener('error', function (e) {
  window.__mrualignErrors.push('error: ' + (e.message || (e.target && (e.target.src || e.target.href)) || 'unknown'));
}, true);
console.error = function () { window.__mrualignErrors.push('console.error: ' + Array.prototype.join.call(arguments, ' ')); };
window.addEventListener('load', function () {
  var states = Array.prototype.map.call(document.images, function (i) {
    return { ok: i.complete && i.naturalWidth > 0, width: i.naturalWidth, height: i.naturalHeight };
  });
  var out = document.createElement('pre');
  out.id = 'mrualign-probe';
  out.textContent = JSON.stringify({ images: states, errors: window.__mrualignErrors });
  document.body.appendChild(out);
});
</script>"#;

fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("MRUALIGN_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n))).find(|p| p.is_file())
}

/// Runs Chromium on `page`, returning (DOM, stderr); kills it after `limit`.
fn dump_dom(chromium: &Path, page: &Path, limit: Duration) -> (String, String) {
    let profile = tempfile::tempdir().unwrap();
    let out = tempfile::NamedTempFile::new().unwrap();
    let err = tempfile::NamedTempFile::new().unwrap();
    let mut child = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", page.display()))
        .stdin(Stdio::null())
        .stdout(out.reopen().unwrap())
        .stderr(err.reopen().unwrap())
        .spawn()
        .expect("start Chromium");
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "Chromium exited with {status}");
            break;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("Chromium did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    (std::fs::read_to_string(out.path()).unwrap(), std::fs::read_to_string(err.path()).unwrap())
}

#[test]
fn the_report_opens_in_headless_chromium_with_every_image_decoded() {
    let required = std::env::var("MRUALIGN_REQUIRE_CHROMIUM").is_ok_and(|v| v == "1");
    let Some(chromium) = find_chromium() else {
        assert!(!required, "MRUALIGN_REQUIRE_CHROMIUM=1 but no chromium on the PATH (apt-get install chromium)");
        eprintln!("NOTICE: Chromium not found: the browser check of the report is skipped");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let s = simulate(&SimConfig { pings: 600, ..Default::default() });
    let cfg = ReportConfig { alpha: AlphaChoice::Given { alpha_deg: 2.0 }, ..Default::default() };
    let mut r = build(std::slice::from_ref(&s.recorded), &cfg, &CpuEngine, &|_, _, _| {}).unwrap();
    let folder = dir.path().join("report");
    write(&mut r, &folder, &|_, _, _| {}).unwrap();
    let html = std::fs::read_to_string(folder.join("index.html")).unwrap();
    let expected = html.matches("<img ").count();
    assert!(expected >= 5);
    let probed = html.replacen("<head>", &format!("<head>\n{PROBE}"), 1);
    let page = folder.join("index.probe.html");
    std::fs::write(&page, probed).unwrap();

    let (dom, stderr) = dump_dom(&chromium, &page, Duration::from_secs(120));
    let marker = "<pre id=\"mrualign-probe\">";
    let start = dom.find(marker).expect("the probe ran: the page loaded") + marker.len();
    let end = start + dom[start..].find("</pre>").unwrap();
    let text = dom[start..end].replace("&quot;", "\"").replace("&amp;", "&");
    let probe: serde_json::Value = serde_json::from_str(&text).unwrap();
    println!("{chromium:?}: {text}");
    let images = probe["images"].as_array().unwrap();
    assert_eq!(images.len(), expected, "every <img> of the page is in the DOM");
    for (k, i) in images.iter().enumerate() {
        assert!(i["ok"].as_bool().unwrap() && i["width"].as_u64().unwrap() > 0, "image {k} did not decode: {i}");
    }
    assert!(probe["errors"].as_array().unwrap().is_empty(), "errors on the page: {}", probe["errors"]);
    let console: Vec<&str> = stderr.lines().filter(|l| l.contains(":CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:#?}");
}
