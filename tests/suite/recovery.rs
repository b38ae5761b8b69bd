//! Recovery of α from simulated surveys: the "Done when" of the core method. Each case
//! simulates a line with a known α (paper Fig. 3 defaults unless said), estimates it with the
//! CPU engine, and checks the estimate, its uncertainty and the diagnosis.

use mrualign::correct::{correct_line, diff_lines, Correction};
use mrualign::engine::cpu::CpuEngine;
use mrualign::estimate::{estimate, Estimate, EstimateConfig};
use mrualign::sim::{simulate, SimConfig, Terrain};
use mrualign::spectrum::Diagnosis;
use mrualign::survey::Line;

fn run(line: &Line) -> Estimate {
    estimate(std::slice::from_ref(line), &EstimateConfig::default(), &CpuEngine, &|_, _, _| {}).expect("estimate")
}

fn sim(alpha_deg: f64, terrain: Terrain, seed: u64) -> SimConfig {
    SimConfig { alpha_deg, terrain, seed, ..Default::default() }
}

#[test]
fn defaults_give_two_degrees_a_misalignment_and_the_pitch_period() {
    let s = simulate(&SimConfig::default());
    let e = run(&s.recorded);
    println!(
        "α̂ = {} ± {}, diagnosis {:?}, residual period {:?}",
        e.alpha_deg, e.alpha_stderr_deg, e.diagnosis, e.residual_period_s
    );
    assert!((e.alpha_deg - 2.0).abs() <= 0.02, "α̂ = {}", e.alpha_deg);
    assert!(e.misalignment_significant);
    assert_eq!(e.diagnosis, Diagnosis::Misalignment, "{:?}", e.spectral_evidence);
    let t = e.residual_period_s.expect("a residual period");
    assert!((t - 20.0).abs() <= 2.0, "residual period {t} s");
    assert!(e.iterations >= 1 && e.candidates == 1001 && e.beams_used > 250_000);
    // The slope on tanθ·sin p′ is ≈ sin α before and gone after (eq. 16).
    assert!((e.slope_pitch_before - 2f64.to_radians().sin()).abs() < 0.003, "{}", e.slope_pitch_before);
    assert!(e.slope_pitch_after.abs() < 3.0 * e.slope_pitch_after_stderr);
}

#[test]
fn no_misalignment_is_found_where_there_is_none() {
    for seed in [1, 2, 3] {
        let e = run(&simulate(&sim(0.0, Terrain::Sandwaves, seed)).recorded);
        println!("seed {seed}: α̂ = {} ± {} (z {}), {:?}", e.alpha_deg, e.alpha_stderr_deg, e.alpha_z, e.diagnosis);
        assert!(e.alpha_deg.abs() <= 0.02, "seed {seed}: α̂ = {}", e.alpha_deg);
        assert!(!e.misalignment_significant, "seed {seed}: z = {}", e.alpha_z);
        assert_eq!(e.diagnosis, Diagnosis::None, "seed {seed}: {:?}", e.spectral_evidence);
    }
}

#[test]
fn alphas_of_both_signs_over_sand_waves_within_three_hundredths() {
    for alpha in [-3.0, -1.0, 0.5, 3.0] {
        for seed in [1, 2, 3] {
            let e = run(&simulate(&sim(alpha, Terrain::Sandwaves, seed)).recorded);
            println!("α {alpha} seed {seed}: α̂ = {} ± {}", e.alpha_deg, e.alpha_stderr_deg);
            assert!((e.alpha_deg - alpha).abs() <= 0.03, "α {alpha} seed {seed}: α̂ = {}", e.alpha_deg);
            assert!(e.misalignment_significant);
        }
    }
}

#[test]
fn a_two_percent_slope_across_track() {
    for seed in [1, 2] {
        let e = run(&simulate(&sim(1.5, Terrain::Slope, seed)).recorded);
        println!("slope seed {seed}: α̂ = {} ± {}", e.alpha_deg, e.alpha_stderr_deg);
        assert!((e.alpha_deg - 1.5).abs() <= 0.03, "seed {seed}: α̂ = {}", e.alpha_deg);
    }
}

#[test]
fn the_corrected_line_is_the_truth_and_shows_no_misalignment() {
    let s = simulate(&SimConfig::default());
    let e = run(&s.recorded);
    let fixed = correct_line(&s.recorded, &Correction::alpha(e.alpha_deg)).unwrap();
    let before = diff_lines(&s.recorded, &s.truth).unwrap();
    let after = diff_lines(&fixed, &s.truth).unwrap();
    println!("RMS against the truth: {} m before, {} m after", before.rms_m, after.rms_m);
    assert!(after.rms_m <= 0.1 * before.rms_m, "{after:?} vs {before:?}");
    let again = run(&fixed);
    println!("on the corrected line: α̂ = {} ± {} (z {})", again.alpha_deg, again.alpha_stderr_deg, again.alpha_z);
    assert!(!again.misalignment_significant, "z = {}", again.alpha_z);
    assert!(again.slope_pitch_before.abs() < 3.0 * again.slope_pitch_before_stderr);
}

#[test]
fn the_standard_error_matches_the_scatter_over_seeds() {
    // Eight independent lines of 1200 pings: the reported standard error and the scatter of
    // the estimates about the truth must agree within a factor of two.
    let mut errors = Vec::new();
    let mut se = Vec::new();
    for seed in 10..18 {
        let e = run(&simulate(&SimConfig { pings: 1200, seed, ..Default::default() }).recorded);
        errors.push(e.alpha_deg - 2.0);
        se.push(e.alpha_stderr_deg);
    }
    let rms = (errors.iter().map(|x| x * x).sum::<f64>() / errors.len() as f64).sqrt();
    let mean_se = se.iter().sum::<f64>() / se.len() as f64;
    println!("scatter {rms}°, mean reported standard error {mean_se}°");
    assert!(rms < 2.0 * mean_se && rms > 0.5 * mean_se, "scatter {rms} vs standard error {mean_se}");
}

#[test]
fn bedforms_in_the_motion_band_are_terrain_not_misalignment() {
    // Sand waves 0.24 m high and 17 m long, crests across the track, crossed at 2.5 m/s: a
    // period of 6.8 s, inside the motion band, which the wavelet trend leaves whole in the
    // residual (estimate/footprint.rs). Before the along-track profile: errors to +0.020° at
    // σ 0.012–0.016°.
    let bedforms = mrualign::sim::Bedforms { wavelength_m: 17.0, height_m: 0.24, crest_deg: 90.0 };
    for seed in [1, 2, 3] {
        let cfg = SimConfig {
            alpha_deg: 0.975,
            terrain: Terrain::Flat,
            depth_m: 64.0,
            beams: 256,
            swath_deg: 140.0,
            ping_interval_s: 0.2,
            speed_m_s: 2.5,
            seed,
            features: mrualign::sim::Features { bedforms: Some(bedforms), ..Default::default() },
            ..Default::default()
        };
        let e = run(&simulate(&cfg).recorded);
        let error = e.alpha_deg - 0.975;
        println!("seed {seed}: α̂ = {} ± {}", e.alpha_deg, e.alpha_stderr_deg);
        assert!(error.abs() <= 0.005, "seed {seed}: α̂ = {}", e.alpha_deg);
        assert!(error.abs() <= 2.0 * e.alpha_stderr_deg, "seed {seed}: {error} against σ {}", e.alpha_stderr_deg);
    }
}
