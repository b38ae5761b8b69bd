//! The GPU engine held to the CPU engine (f64) on whatever adapter wgpu finds, lavapipe on a
//! machine without a GPU: sums to a relative 1e-4 (relative to the Cauchy–Schwarz bound of
//! each sum, see `engine::compare`), α̂ of a whole estimate to 0.002°, corrected depths to
//! 1 mm. Every test says which adapter ran it. Without an adapter they pass with a notice,
//! unless MRUALIGN_REQUIRE_GPU=1, when they fail.

use mrualign::bench::random_input;
use mrualign::engine::compare::{assert_none, ls_mismatches, weighted_mismatches};
use mrualign::engine::gpu::GpuEngine;
use mrualign::engine::{cpu::CpuEngine, regressor_sums, Engine, EngineInput, HuberEngine, HuberFit, RegressorSums};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use std::sync::OnceLock;

const REL: f64 = 1e-4;

fn gpu() -> Option<&'static GpuEngine> {
    static GPU: OnceLock<Option<GpuEngine>> = OnceLock::new();
    let g = GPU.get_or_init(|| match GpuEngine::new() {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("MRUALIGN_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("MRUALIGN_REQUIRE_GPU=1 and no GPU engine: {e}");
            }
            None
        }
    });
    match g {
        Some(g) => {
            let i = g.adapter_info();
            eprintln!(
                "GPU test on adapter: {} ({:?}, {:?}, driver {})",
                i.name, i.backend, i.device_type, i.driver_info
            );
        }
        None => eprintln!("NOTICE: no GPU adapter; skipping (set MRUALIGN_REQUIRE_GPU=1 to fail instead)"),
    }
    g.as_ref()
}

fn alphas_deg(n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n).map(|i| (lo + (hi - lo) * i as f64 / (n.max(2) - 1) as f64).to_radians()).collect()
}

/// Regressor sums of each entry of a sweep's result (candidate-major).
fn per_entry(input: &EngineInput, candidates: usize, block_pings: usize) -> Vec<RegressorSums> {
    let r = regressor_sums(input, block_pings);
    (0..candidates).flat_map(|_| r.iter().copied()).collect()
}

fn check_ls(gpu: &dyn Engine, input: &EngineInput, alphas: &[f64], block_pings: usize, what: &str) {
    let want = CpuEngine.sweep(input, alphas, block_pings).unwrap();
    let got = gpu.sweep(input, alphas, block_pings).unwrap();
    assert_none(what, &ls_mismatches(&want, &got, &per_entry(input, alphas.len(), block_pings), REL));
}

fn fits_for(alphas: &[f64]) -> Vec<HuberFit> {
    (0..alphas.len())
        .map(|c| HuberFit { intercept: 2e-4, slope_pitch: alphas[c] * 0.5, slope_roll: -1e-3, clip: 1.5e-3 })
        .collect()
}

fn check_huber(gpu: &dyn HuberEngine, input: &EngineInput, alphas: &[f64], block_pings: usize, what: &str) {
    let fits = fits_for(alphas);
    let want = CpuEngine.sweep_huber(input, alphas, &fits, block_pings).unwrap();
    let got = gpu.sweep_huber(input, alphas, &fits, block_pings).unwrap();
    assert_none(what, &weighted_mismatches(&want, &got, REL));
}

#[test]
fn one_beam_one_ping_and_empty_pings() {
    let Some(g) = gpu() else { return };
    let a = alphas_deg(9, -5.0, 5.0);
    for (name, beams) in [("one beam", vec![1]), ("one ping", vec![126]), ("empty pings", vec![0, 5, 0, 0, 126, 0])] {
        let input = random_input(1, &beams, 0.0);
        check_ls(g, &input, &a, 2, name);
        check_huber(g, &input, &a, 2, name);
    }
    // No pings at all, no candidates.
    let empty = random_input(1, &[], 0.0);
    assert!(g.sweep(&empty, &a, 4).unwrap().is_empty());
    assert!(g.sweep(&random_input(1, &[3], 0.0), &[], 4).unwrap().is_empty());
}

#[test]
fn chunks_of_pings_and_candidates() {
    let Some(g) = gpu() else { return };
    // 40 KiB bindings: chunks of 26 pings, candidates in chunks of 64, so 100 pings straddle
    // chunk boundaries and 130 candidates straddle candidate chunks.
    let small = GpuEngine::new().unwrap().with_max_binding_bytes(40 << 10);
    let beams: Vec<usize> = (0..100).map(|p| [126, 17, 0, 64][p % 4]).collect();
    let input = random_input(2, &beams, 0.02);
    for k in [1, 7, 9, 65, 130] {
        let a = alphas_deg(k, -4.0, 3.0);
        check_ls(&small, &input, &a, 13, &format!("{k} candidates, chunked"));
    }
    check_huber(&small, &input, &alphas_deg(70, -4.0, 3.0), 13, "huber, chunked");
    let _ = g;
}

proptest! {
    #![proptest_config(Config { cases: 12, rng_seed: RngSeed::Fixed(20100601), failure_persistence: None, ..Config::default() })]

    #[test]
    fn random_inputs_agree(
        seed in 0u64..1000,
        beams in prop::collection::vec(0usize..140, 1..30),
        candidates in 1usize..80,
        block_pings in 1usize..40,
        base_deg in -3.0f64..3.0,
    ) {
        let Some(g) = gpu() else { return Ok(()) };
        let input = random_input(seed, &beams, base_deg.to_radians());
        let a = alphas_deg(candidates, -5.0, 5.0);
        check_ls(g, &input, &a, block_pings, "random input");
        check_huber(g, &input, &a, block_pings, "random input, huber");
    }
}

#[test]
fn a_million_beams() {
    let Some(g) = gpu() else { return };
    let input = mrualign::bench::synthetic_input(8000, 126);
    assert!(input.beam_count() > 1_000_000);
    let a = alphas_deg(17, -5.0, 5.0);
    check_ls(g, &input, &a, 500, "10⁶ beams");
}

#[test]
fn estimate_and_correct_agree_on_a_simulated_line() {
    use mrualign::correct::{correct_line, diff_lines, Correction};
    use mrualign::estimate::{estimate, EstimateConfig, Metric};
    let Some(g) = gpu() else { return };
    let s = mrualign::sim::simulate(&mrualign::sim::SimConfig { pings: 1200, ..Default::default() });
    for metric in [Metric::Ls, Metric::Robust] {
        let cfg =
            EstimateConfig { alpha: [-3.0, 3.0, 0.05].into(), bootstrap_replicates: 50, metric, ..Default::default() };
        let lines = std::slice::from_ref(&s.recorded);
        let cpu = estimate(lines, &cfg, &CpuEngine, &|_, _, _| {}).unwrap();
        let gpu_e = estimate(lines, &cfg, g, &|_, _, _| {}).unwrap();
        eprintln!("{metric:?}: α̂ cpu {:.5}°, gpu {:.5}° ({})", cpu.alpha_deg, gpu_e.alpha_deg, gpu_e.backend);
        assert!(
            (cpu.alpha_deg - gpu_e.alpha_deg).abs() < 0.002,
            "{metric:?}: {} vs {}",
            cpu.alpha_deg,
            gpu_e.alpha_deg
        );
        assert!((cpu.alpha_deg - 2.0).abs() < 0.1, "{metric:?} finds the injected α: {}", cpu.alpha_deg);
        assert!(gpu_e.backend.starts_with("gpu: "));
    }
    let c = Correction { alpha_deg: 2.0, lever_arm_m: Some([5.0, -2.0, 3.0]), ..Default::default() };
    let want = correct_line(&s.recorded, &c).unwrap();
    let got = g.correct_line(&s.recorded, &c).unwrap();
    let d = diff_lines(&got, &want).unwrap();
    assert!(d.max_abs_m < 1e-3, "corrected depths: {d:?}");
    let worst = (0..want.beam_count())
        .filter(|&j| want.beams.valid[j])
        .map(|j| {
            (got.beams.across_m[j] - want.beams.across_m[j])
                .abs()
                .max((got.beams.along_m[j] - want.beams.along_m[j]).abs())
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-3, "corrected positions differ by {worst} m");
    assert_eq!(got.pings.roll, want.pings.roll);
    assert_eq!(got.lever_arm_m, want.lever_arm_m);
}

#[test]
fn joint_model_candidates_on_the_gpu_agree_with_the_cpu() {
    // A 3×3×3 grid over α, roll scale and latency, as the joint refinement evaluates it:
    // candidates given as per-ping coefficient differences (mounting.rs).
    let Some(g) = gpu() else { return };
    use mrualign::estimate::{Detrending, EstimateConfig, LineGeometry};
    use mrualign::mounting::{AttitudeSeries, Params};
    use mrualign::sim::{simulate, SimConfig};
    let s =
        simulate(&SimConfig { alpha_deg: 1.5, roll_scale: 0.02, latency_s: 0.05, pings: 300, ..Default::default() });
    let geom = LineGeometry::new(&s.recorded, None).unwrap();
    let d = Detrending::choose(std::slice::from_ref(&geom), &EstimateConfig::default());
    let prepared = geom.prepare(0.0, &d.config);
    let series = AttitudeSeries {
        time_s: s.recorded.pings.time_s.clone(),
        roll: s.recorded.pings.roll.clone(),
        pitch: s.recorded.pings.pitch.clone(),
        lever_arm_m: s.recorded.lever_arm_m,
    };
    let mut deltas = Vec::new();
    for a in [1.4, 1.5, 1.6] {
        for sc in [0.015, 0.02, 0.025] {
            for t in [0.04, 0.05, 0.06] {
                let p = Params { alpha_deg: a, roll_scale: sc, latency_s: t, lever_delta_m: [0.0; 3] };
                let coef = series.coefficients(&p);
                deltas.push(
                    coef.iter()
                        .zip(&prepared.input.base)
                        .map(|(c, b)| std::array::from_fn(|k| c[k] - b[k]))
                        .collect::<Vec<[f64; 6]>>(),
                );
            }
        }
    }
    for block in [usize::MAX, 37] {
        let cpu = CpuEngine.sweep_deltas(&prepared.input, &deltas, block).unwrap();
        let gpu = g.sweep_deltas(&prepared.input, &deltas, block).unwrap();
        assert_eq!(cpu.len(), gpu.len());
        let reg = per_entry(&prepared.input, deltas.len(), block);
        assert_none("joint candidates", &ls_mismatches(&cpu, &gpu, &reg, REL));
    }
}

#[test]
fn the_joint_refinement_grid_finds_the_same_point_on_the_gpu() {
    let Some(g) = gpu() else { return };
    use mrualign::joint::{estimate_joint, JointConfig};
    use mrualign::sim::{simulate, SimConfig};
    let s =
        simulate(&SimConfig { alpha_deg: 1.5, roll_scale: 0.02, latency_s: 0.05, pings: 600, ..Default::default() });
    let cfg = JointConfig { grid_points: 9, engine_grid: true, ..Default::default() };
    let lines = std::slice::from_ref(&s.recorded);
    let on_cpu = estimate_joint(lines, &cfg, &CpuEngine, &|_, _, _| {}).unwrap().grid.unwrap();
    let on_gpu = estimate_joint(lines, &cfg, g, &|_, _, _| {}).unwrap().grid.unwrap();
    eprintln!("grid minimum: cpu {:?}, gpu {:?}", on_cpu.engine_minimum, on_gpu.engine_minimum);
    let name = on_gpu.engine.clone().unwrap_or_default();
    assert!(name.starts_with("gpu"), "{name}");
    assert_eq!(on_cpu.engine_minimum, on_gpu.engine_minimum, "the engines' grids disagree");
    assert!(on_gpu.engine_distance_stderr <= 2.0);
}
