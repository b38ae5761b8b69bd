//! The roll scale's bias on a flat seafloor with no roll scale error, and where in the swath
//! it comes from (DESIGN.md, "Estimating α": what the error bars do not hold).
//!
//! Eight simulated truth lines (20 m, a ping every 0.1 s, 3000 pings, 300 beams over 150°,
//! no noise of any kind) get a range noise along each ray of 0.1% of the range, on every
//! beam, on the outer 14 beams of each side only, or on the inner beams only; the joint model
//! fits the roll scale alone. Prints each line's roll scale over its standard error and their
//! mean. Run: `cargo run --release -p mrualign-core --example roll_scale_at_the_swath_edge --
//! [all|outer|inner] [first seed]`.
//!
//! Written against the library rather than the command line because the noise is put on the
//! simulator's noiseless line here, beam by beam, which `simulate` has no option for.

use mrualign_core::engine::cpu::CpuEngine;
use mrualign_core::joint::{estimate_joint, JointConfig};
use mrualign_core::sim::{self, seafloor::Terrain, SimConfig};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

const NOISE_PER_RANGE: f64 = 0.001;
const OUTER_BEAMS: usize = 14;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map_or("all", |s| s.as_str()).to_string();
    let first: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut z = Vec::new();
    for seed in first..first + 8 {
        let c = SimConfig {
            terrain: Terrain::Flat,
            depth_m: 20.0,
            ping_interval_s: 0.1,
            pings: 3000,
            beams: 300,
            alpha_deg: 0.0,
            range_noise_m: 0.0,
            range_noise_fraction: 0.0,
            angle_noise_deg: 0.0,
            heave_amplitude_m: 0.0,
            lever_arm_m: [0.0; 3],
            rejected_fraction: 0.0,
            seed,
            ..Default::default()
        };
        let mut line = sim::simulate(&c).truth;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + 100);
        let b = &mut line.beams;
        for i in 0..b.depth_m.len() {
            let e: f64 = StandardNormal.sample(&mut rng);
            let k = i % c.beams;
            let outer = k < OUTER_BEAMS || k >= c.beams - OUTER_BEAMS;
            if (which == "outer" && !outer) || (which == "inner" && outer) {
                continue;
            }
            // Along the ray from the transducer (at the origin: no heave, no lever arm).
            // A range r + 0.001·r·e moves the footprint by that share of each coordinate.
            let scale = 1.0 + NOISE_PER_RANGE * e;
            (b.along_m[i], b.across_m[i], b.depth_m[i]) =
                (b.along_m[i] * scale, b.across_m[i] * scale, b.depth_m[i] * scale);
        }
        let cfg = JointConfig { free: [false, true, false, false, false, false], grid_points: 0, ..Default::default() };
        match estimate_joint(std::slice::from_ref(&line), &cfg, &CpuEngine, &|_, _, _| {}) {
            Ok(j) => {
                let p = &j.parameters[1];
                println!("seed {seed}: roll scale {:.3e} ± {:.3e} ({:+.2}σ)", p.value, p.stderr, p.value / p.stderr);
                z.push(p.value / p.stderr);
            }
            Err(e) => println!("seed {seed}: {e}"),
        }
    }
    println!("{which}: mean {:+.2}σ over {} lines", z.iter().sum::<f64>() / z.len().max(1) as f64, z.len());
}
