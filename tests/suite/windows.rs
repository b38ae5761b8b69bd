//! A long line estimated window by window (estimate/window.rs) gives what the line in one
//! piece gives: the same per-ping moments to rounding and the same α to 1e-9°, on every
//! engine, with flagged beams and a swath that narrows; and a GSF file read again for every
//! pass gives what the line read from it into memory gives.

use mrualign::engine::cpu::CpuEngine;
use mrualign::engine::moments::MomentsEngine;
use mrualign::engine::Engine;
use mrualign::estimate::window::GsfSource;
use mrualign::estimate::{line_partial, line_partial_from, EstimateConfig, LinePartial};
use mrualign::io::gsf;
use mrualign::sim::{simulate, SimConfig, Terrain};
use mrualign::survey::Line;

fn partial(line: &Line, window_beams: usize, engine: &dyn Engine) -> LinePartial {
    let cfg = EstimateConfig { window_beams, ..Default::default() };
    line_partial(line, &cfg, engine, &|_, _, _| {}).expect("partial")
}

/// A 6000-ping line over sand waves with flagged beams and the outer beams of a stretch of
/// pings missing (a gap shorter than the windows' margin).
fn long_line() -> Line {
    let mut line = simulate(&SimConfig {
        pings: 6000,
        beams: 41,
        alpha_deg: 1.3,
        terrain: Terrain::Sandwaves,
        seed: 4,
        ..Default::default()
    })
    .recorded;
    for p in 0..line.ping_count() {
        let r = line.beam_range(p);
        for (k, j) in r.clone().enumerate() {
            let outer_gap = (2500..2700).contains(&p) && (k < 3 || k + 3 >= r.len());
            if outer_gap || (p * 41 + k) % 97 == 0 {
                line.beams.valid[j] = false;
            }
        }
    }
    line
}

/// The largest difference of two partials' moments, relative to the largest magnitude of
/// that moment over the line's pings (a sum that cancels to nearly zero in one ping differs
/// in its last bits when summed in another order).
fn max_relative_difference(a: &LinePartial, b: &LinePartial) -> f64 {
    assert_eq!(a.moments.len(), b.moments.len());
    let flat = |m: &mrualign::engine::moments::PingMoments| -> Vec<f64> {
        let mut out = vec![m.e0, m.e0e0, m.e0gp, m.e0gr];
        for v in [&m.u[..], &m.e0u, &m.ugp, &m.ugr, &m.uu] {
            out.extend_from_slice(v);
        }
        out
    };
    let (fa, fb): (Vec<Vec<f64>>, Vec<Vec<f64>>) =
        (a.moments.iter().map(flat).collect(), b.moments.iter().map(flat).collect());
    let fields = fa[0].len();
    let mut worst = 0.0f64;
    for k in 0..fields {
        let scale = fa.iter().map(|m| m[k].abs()).fold(0.0, f64::max).max(1e-300);
        for (x, y) in fa.iter().zip(&fb) {
            worst = worst.max((x[k] - y[k]).abs() / scale);
        }
    }
    worst
}

#[test]
fn windows_give_the_line_in_one_piece() {
    let line = long_line();
    for engine in [&MomentsEngine as &dyn Engine, &CpuEngine] {
        let whole = partial(&line, usize::MAX, engine);
        // 41 beams a ping: windows of about 500 pings' interior plus 448 of margin each side.
        let windowed = partial(&line, 41 * 500, engine);
        println!(
            "{}: α history one piece {:?}, windows {:?}",
            engine.name(),
            whole.alpha_history_deg,
            windowed.alpha_history_deg
        );
        assert_eq!(whole.beams_used, windowed.beams_used);
        assert_eq!(whole.alpha_history_deg.len(), windowed.alpha_history_deg.len());
        for (a, b) in whole.alpha_history_deg.iter().zip(&windowed.alpha_history_deg) {
            assert!((a - b).abs() < 1e-9, "α {a} in one piece, {b} in windows");
        }
        let rel = max_relative_difference(&whole, &windowed);
        println!("largest relative difference of a moment: {rel:e}");
        assert!(rel < 1e-9, "moments differ by {rel:e}");
        // The last base α differs in its last bits, and the regressors with it.
        for (a, b) in whole.regressors.iter().zip(&windowed.regressors) {
            assert_eq!(a.n, b.n);
            for (x, y) in [(a.gp, b.gp), (a.gr, b.gr), (a.gp2, b.gp2), (a.gr2, b.gr2), (a.gpgr, b.gpgr)] {
                assert!((x - y).abs() <= 1e-12 * a.n, "regressor sums {x} and {y}");
            }
        }
        assert!((whole.alpha_history_deg.last().unwrap() - 1.3).abs() < 0.05);
    }
}

/// A GSF file read for every pass (`GsfSource`: a full first pass on the first read, and
/// speculative streams after it where the processing parameters all precede the first
/// ping) gives the moments and α of the line read from it into memory and cut into the
/// same windows; so does a file with a processing parameters record after its first ping,
/// which every read must then make a full first pass over.
#[test]
fn a_gsf_file_read_for_every_pass_gives_the_line_read_into_memory() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = gsf::file_from_line(&long_line(), "long.gsf").unwrap();
    let f = gsf::parse(&bytes, "long.gsf").unwrap();
    let records: Vec<&[u8]> = f.records.iter().map(|r| &r.bytes[..]).collect();
    assert_eq!(f.records[1].record_id(), 4, "the simulated file's parameters follow the header");
    let late = [&records[..12], &[records[1]], &records[12..]].concat().concat();
    let cfg = EstimateConfig { window_beams: 41 * 500, ..Default::default() };
    for (name, bytes, precede) in [("long.gsf", bytes.clone(), true), ("late.gsf", late, false)] {
        let path = dir.path().join(name);
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(gsf::GsfLineStream::open(&path).unwrap().parameters_precede_pings(), precede, "{name}");
        let line = gsf::read_whole(&path, true).unwrap().0.unwrap();
        let memory = line_partial(&line, &cfg, &MomentsEngine, &|_, _, _| {}).unwrap();
        let source = GsfSource::new(path.clone());
        let read = line_partial_from(&source, &cfg, &MomentsEngine, &|_, _, _| {}).unwrap();
        assert!(memory.alpha_history_deg.len() >= 2, "{name}: {:?}", memory.alpha_history_deg);
        assert_eq!(memory.alpha_history_deg, read.alpha_history_deg, "{name}");
        assert_eq!(memory.beams_used, read.beams_used, "{name}");
        let rel = max_relative_difference(&memory, &read);
        assert!(rel == 0.0, "{name}: moments differ by {rel:e}");
    }
}
