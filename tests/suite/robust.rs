//! The robust metric two ways: as weighted moments on the factorised engine (estimate/robust.rs: the
//! Huber fit's weights at α̂, every candidate from weighted per-ping moments, until α̂
//! settles) and as the exact per-candidate Huber fit on the per-beam CPU engine, the
//! reference. On lines with 1% range spikes they agree to a small part of a standard error,
//! far closer than either is to least squares.

use mrualign::engine::cpu::CpuEngine;
use mrualign::engine::moments::MomentsEngine;
use mrualign::estimate::{estimate, EstimateConfig, Metric};
use mrualign::sim::{simulate, SimConfig};

fn spiky(seed: u64) -> mrualign::survey::Line {
    simulate(&SimConfig { alpha_deg: 1.5, pings: 300, beams: 48, spike_fraction: 0.01, seed, ..Default::default() })
        .recorded
}

#[test]
fn weighted_moments_agree_with_the_exact_huber_fit_on_spiky_lines() {
    let robust = EstimateConfig { metric: Metric::Robust, ..EstimateConfig::default() };
    let quiet = |_: &str, _: usize, _: usize| {};
    for seed in [1, 2] {
        let line = [spiky(seed)];
        let fast = estimate(&line, &robust, &MomentsEngine, &quiet).unwrap();
        let exact = estimate(&line, &robust, &CpuEngine, &quiet).unwrap();
        let ls = estimate(&line, &EstimateConfig::default(), &MomentsEngine, &quiet).unwrap();
        assert!(fast.alpha_deg.is_finite() && exact.alpha_deg.is_finite(), "seed {seed}");
        let sigma = exact.alpha_stderr_deg;
        eprintln!(
            "seed {seed}: weighted moments {:.5} ± {:.5}, exact {:.5} ± {sigma:.5}, least squares {:.5} ± {:.5}",
            fast.alpha_deg, fast.alpha_stderr_deg, exact.alpha_deg, ls.alpha_deg, ls.alpha_stderr_deg
        );
        // The same fixed point (estimate/robust.rs): well within a tenth of a standard error.
        assert!(
            (fast.alpha_deg - exact.alpha_deg).abs() < 0.1 * sigma,
            "seed {seed}: weighted moments {} ± {}, exact {} ± {sigma}",
            fast.alpha_deg,
            fast.alpha_stderr_deg,
            exact.alpha_deg
        );
        // The error bars differ only by the slope's gain near the crossing.
        assert!(
            (fast.alpha_stderr_deg / sigma - 1.0).abs() < 0.1,
            "seed {seed}: standard errors {} against {sigma}",
            fast.alpha_stderr_deg
        );
        // And the weights do something: the range spikes the screen leaves (screen.rs sets
        // isolated ones aside) still move least squares by far more than the two robust
        // paths differ.
        assert!(
            (fast.alpha_deg - ls.alpha_deg).abs() > 10.0 * (fast.alpha_deg - exact.alpha_deg).abs(),
            "seed {seed}: least squares {} against {} and {}",
            ls.alpha_deg,
            fast.alpha_deg,
            exact.alpha_deg
        );
    }
}
