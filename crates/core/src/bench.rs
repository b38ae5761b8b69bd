//! Synthetic engine inputs of any size: for `mrualign bench` and the criterion benches, the
//! geometry of a NumPy grid search over candidates (beams over ±60° in 75 m of water, roll 10 s / 5°, pitch
//! 20 s / 5°, a ping every 0.5 s) turned into the engine's linear residual model; for the
//! tests, seeded random inputs of any shape.

use crate::engine::{candidate_coefficients, measured_sin_cos, BeamValues, EngineInput};
use crate::geometry::RollPitch;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn synthetic_input(pings: usize, beams: usize) -> EngineInput {
    let lever = [6.0, -3.0, 4.0];
    let mut input = EngineInput::new(lever);
    let depth = 75.0;
    for p in 0..pings {
        let t = p as f64 * 0.5;
        let m = RollPitch::from_deg(
            5.0 * (2.0 * std::f64::consts::PI * t / 10.0).sin(),
            5.0 * (2.0 * std::f64::consts::PI * t / 20.0).sin(),
        );
        for b in 0..beams {
            let theta = (-60.0 + 120.0 * b as f64 / (beams.max(2) - 1) as f64).to_radians();
            let l = depth / theta.cos();
            let inv = 1.0 / depth;
            let v = [0.0, l * theta.sin(), l * theta.cos()];
            let slope = 0.01;
            let u = [v[0] * inv, v[1] * inv, v[2] * inv, -slope * v[1] * inv, -slope * v[2] * inv, -inv];
            input.push_beam(BeamValues {
                eps0: 1e-3 * ((p * 31 + b * 17) % 13) as f64 / 13.0,
                u,
                g_pitch: theta.tan() * m.pitch.sin(),
                g_roll: theta.tan() * m.roll.sin(),
            });
        }
        input.end_ping(m, candidate_coefficients(measured_sin_cos(&[m])[0], 0.0, 1.0, lever));
    }
    input
}

/// A seeded random input with `beams[p]` beams in ping p (0 for an empty ping), values of the
/// sizes a line gives (residuals of 0.1% of depth with some spikes, swaths to ±70°, attitude
/// to ±10°), its base candidate at `base_alpha` (radians).
pub fn random_input(seed: u64, beams: &[usize], base_alpha: f64) -> EngineInput {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lever = [6.0, -3.0, 4.0];
    let mut input = EngineInput::new(lever);
    for &n in beams {
        let m = RollPitch::from_deg(rng.gen_range(-10.0..10.0), rng.gen_range(-10.0..10.0));
        let depth: f64 = rng.gen_range(20.0..500.0);
        let slope: f64 = rng.gen_range(-0.05..0.05);
        for _ in 0..n {
            let theta: f64 = rng.gen_range(-70f64..70.0).to_radians();
            let inv = 1.0 / depth;
            let l = depth / theta.cos();
            let v = [l * rng.gen_range(-0.02..0.02), l * theta.sin(), l * theta.cos()];
            let spike = if rng.gen_bool(0.02) { rng.gen_range(-0.05..0.05) } else { 0.0 };
            input.push_beam(BeamValues {
                eps0: rng.gen_range(-2e-3..2e-3) + spike,
                u: [v[0] * inv, v[1] * inv, v[2] * inv, -slope * v[1] * inv, -slope * v[2] * inv, -inv],
                g_pitch: theta.tan() * m.pitch.sin() + rng.gen_range(-0.01..0.01),
                g_roll: theta.tan() * m.roll.sin() + rng.gen_range(-0.01..0.01),
            });
        }
        let (sa, ca) = base_alpha.sin_cos();
        input.end_ping(m, candidate_coefficients(measured_sin_cos(&[m])[0], sa, ca, lever));
    }
    input
}
