//! A synthetic engine input of any size, for `mrualign bench` and the criterion benches: the
//! geometry of `numpy_grid.py` (beams over ±60° in 75 m of water, roll 10 s / 5°, pitch
//! 20 s / 5°, a ping every 0.5 s) turned into the engine's linear residual model.

use crate::engine::{candidate_coefficients, measured_sin_cos, BeamValues, EngineInput};
use crate::geometry::RollPitch;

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
