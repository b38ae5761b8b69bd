//! The seafloors the simulator draws, in the terrain's own frame: X along the line's course
//! (`SimConfig::course_deg`), Y to its starboard, metres from the line's start; depth
//! positive down. A reciprocal line (`SimConfig::reciprocal`) crosses the same ground the
//! other way.
//!
//! A preset (`--terrain`) and what is added to it ([`Features`]):
//!
//! - `flat`: the depth everywhere;
//! - `slope`: a plane dipping 2% across track (to starboard);
//! - `sandwaves` (the default): 0.5% across and 0.1% along, sand waves 0.6 m high of 140 m
//!   wavelength with crests 30° off the track's normal, and a longer swell of the bed;
//! - plane slopes along and across ([`Features::slope_along`], [`Features::slope_across`]);
//! - bedforms of a wavelength, height (crest to trough) and crest direction (degrees from
//!   the track: 90 puts the crests across it, so that a ship at v m/s crosses one every
//!   wavelength/v seconds, inside the motion band for 10–50 m bedforms at 2–5 m/s);
//! - a ridge running along the track: a Gaussian rise of a height and width centred at an
//!   across-track offset;
//! - rugged relief: 48 plane waves of random direction and phase, wavelengths spread
//!   log-uniformly over 20–500 m with amplitudes proportional to their wavelength (the same
//!   slope at every scale), scaled to an RMS height; drawn from its own seed, so that lines
//!   of one survey share it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Terrain {
    /// A gentle slope with sand waves (default).
    Sandwaves,
    /// A plane dipping 2% across track.
    Slope,
    /// A flat seafloor.
    Flat,
}

/// Bedforms: straight sinusoidal crests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bedforms {
    pub wavelength_m: f64,
    /// Crest to trough.
    pub height_m: f64,
    /// The crests' direction from the track's, degrees (90: across the track).
    pub crest_deg: f64,
}

/// What is added to a preset.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Features {
    /// Plane slopes, rise in depth per metre forward and to starboard (0.01 = 1%).
    pub slope_along: f64,
    pub slope_across: f64,
    pub bedforms: Option<Bedforms>,
    /// A ridge along the track: its height (it rises: the depth decreases), its width (1σ of
    /// the Gaussian) and its across-track offset, metres.
    pub ridge_height_m: f64,
    pub ridge_width_m: f64,
    pub ridge_offset_m: f64,
    /// RMS height of the rugged relief, metres, and the seed it is drawn from.
    pub rugged_m: f64,
    pub terrain_seed: u64,
}

/// A seafloor ready to be sampled.
#[derive(Debug, Clone)]
pub struct Seafloor {
    preset: Terrain,
    depth_m: f64,
    features: Features,
    /// (kx, ky, amplitude, phase) of the rugged relief's waves.
    waves: Vec<[f64; 4]>,
}

/// How many plane waves make the rugged relief.
const RUGGED_WAVES: usize = 48;

impl Seafloor {
    pub fn new(preset: Terrain, depth_m: f64, features: &Features) -> Seafloor {
        let mut waves = Vec::new();
        if features.rugged_m > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(features.terrain_seed);
            for _ in 0..RUGGED_WAVES {
                let wavelength = 20.0 * (500.0f64 / 20.0).powf(rng.gen::<f64>());
                let dir = 2.0 * PI * rng.gen::<f64>();
                let k = 2.0 * PI / wavelength;
                waves.push([k * dir.cos(), k * dir.sin(), wavelength, 2.0 * PI * rng.gen::<f64>()]);
            }
            // Amplitudes ∝ wavelength, scaled to the RMS asked for (each wave's RMS is a/√2).
            let sum_sq: f64 = waves.iter().map(|w| w[2] * w[2] / 2.0).sum();
            let scale = features.rugged_m / sum_sq.sqrt();
            for w in &mut waves {
                w[2] *= scale;
            }
        }
        Seafloor { preset, depth_m, features: features.clone(), waves }
    }

    /// Depth (positive down) at `x_m` along and `y_m` across the terrain's frame.
    pub fn depth_m(&self, x_m: f64, y_m: f64) -> f64 {
        let base = preset_depth_m(self.preset, self.depth_m, x_m, y_m);
        let f = &self.features;
        let mut d = base + f.slope_along * x_m + f.slope_across * y_m;
        if let Some(b) = f.bedforms {
            let k = 2.0 * PI / b.wavelength_m;
            let (s, c) = b.crest_deg.to_radians().sin_cos();
            d += 0.5 * b.height_m * (k * (s * x_m - c * y_m)).sin();
        }
        if f.ridge_height_m != 0.0 && f.ridge_width_m > 0.0 {
            let u = (y_m - f.ridge_offset_m) / f.ridge_width_m;
            d -= f.ridge_height_m * (-0.5 * u * u).exp();
        }
        for w in &self.waves {
            d += w[2] * (w[0] * x_m + w[1] * y_m + w[3]).sin();
        }
        d
    }
}

/// The presets' seafloor.
fn preset_depth_m(terrain: Terrain, depth_m: f64, along_m: f64, across_m: f64) -> f64 {
    match terrain {
        Terrain::Flat => depth_m,
        Terrain::Slope => depth_m + 0.02 * across_m,
        Terrain::Sandwaves => {
            // 0.5% across-track and 0.1% along-track slope, sand waves 0.6 m high with a
            // 140 m wavelength, crests oblique to the track, plus a longer swell of the bed.
            let k = 2.0 * PI / 140.0;
            let (s, c) = (30f64.to_radians().sin(), 30f64.to_radians().cos());
            let phase = k * (s * along_m + c * across_m);
            depth_m
                + 0.005 * across_m
                + 0.001 * along_m
                + 0.3 * (phase + 0.15 * (2.0 * PI * along_m / 900.0).sin()).sin()
                + 1.5 * (2.0 * PI * along_m / 2500.0).sin() * (2.0 * PI * across_m / 1800.0).cos()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_preset_without_features_is_the_preset() {
        let s = Seafloor::new(Terrain::Sandwaves, 75.0, &Features::default());
        assert_eq!(s.depth_m(120.0, -40.0), preset_depth_m(Terrain::Sandwaves, 75.0, 120.0, -40.0));
    }

    #[test]
    fn bedforms_with_crests_across_the_track_vary_along_it_only() {
        let b = Bedforms { wavelength_m: 17.0, height_m: 0.24, crest_deg: 90.0 };
        let s = Seafloor::new(Terrain::Flat, 64.0, &Features { bedforms: Some(b), ..Default::default() });
        assert!((s.depth_m(17.0 / 4.0, 0.0) - 64.12).abs() < 1e-9);
        assert!((s.depth_m(17.0 / 4.0, 55.0) - 64.12).abs() < 1e-9);
        let along = Seafloor::new(
            Terrain::Flat,
            64.0,
            &Features { bedforms: Some(Bedforms { crest_deg: 0.0, ..b }), ..Default::default() },
        );
        assert!((along.depth_m(3.0, 0.0) - 64.0).abs() < 1e-12 && (along.depth_m(90.0, 0.0) - 64.0).abs() < 1e-12);
        assert!((along.depth_m(0.0, -17.0 / 4.0) - 64.12).abs() < 1e-9);
    }

    #[test]
    fn rugged_relief_has_its_rms_and_its_seed() {
        let f = Features { rugged_m: 0.5, terrain_seed: 3, ..Default::default() };
        let s = Seafloor::new(Terrain::Flat, 50.0, &f);
        let n = 200;
        let mut sum_sq = 0.0;
        for i in 0..n {
            for j in 0..n {
                let d = s.depth_m(i as f64 * 37.0, j as f64 * 29.0) - 50.0;
                sum_sq += d * d;
            }
        }
        let rms = (sum_sq / (n * n) as f64).sqrt();
        assert!((rms - 0.5).abs() < 0.1, "{rms}");
        let again = Seafloor::new(Terrain::Flat, 50.0, &f);
        assert_eq!(s.depth_m(10.0, 20.0), again.depth_m(10.0, 20.0));
        let other = Seafloor::new(Terrain::Flat, 50.0, &Features { terrain_seed: 4, ..f });
        assert_ne!(s.depth_m(10.0, 20.0), other.depth_m(10.0, 20.0));
    }

    #[test]
    fn a_ridge_rises_under_its_crest() {
        let f = Features { ridge_height_m: 5.0, ridge_width_m: 30.0, ridge_offset_m: 20.0, ..Default::default() };
        let s = Seafloor::new(Terrain::Flat, 40.0, &f);
        assert!((s.depth_m(0.0, 20.0) - 35.0).abs() < 1e-12);
        assert!((s.depth_m(0.0, 20.0 + 300.0) - 40.0).abs() < 1e-6);
    }
}
