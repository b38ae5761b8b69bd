//! The detrending settings of a line, or of a set of lines from the longest: the attitude
//! spectra, the lowest attitude frequency f_a and the wavelet level of eq. 11–12 (the trend
//! keeps what lies below (f_s/2)/2ⁿ), whether the trend is taken at the beam's footprint,
//! and the bootstrap's block length (two wave periods).

use super::config::EstimateConfig;
use super::line_geometry::LineGeometry;
use crate::detrend::{self, DetrendConfig};
use crate::geometry::RollPitch;
use crate::spectrum;

/// The periodograms of sin r′ and sin p′ of pings of measured attitude `measured`.
pub fn attitude_spectra(measured: &[RollPitch], ping_rate_hz: f64) -> (spectrum::Spectrum, spectrum::Spectrum) {
    let roll: Vec<f64> = measured.iter().map(|m| m.roll.sin()).collect();
    let pitch: Vec<f64> = measured.iter().map(|m| m.pitch.sin()).collect();
    (spectrum::periodogram(&roll, ping_rate_hz), spectrum::periodogram(&pitch, ping_rate_hz))
}

/// The detrending settings of a set of lines, from the attitude spectra of the longest.
pub struct Detrending {
    /// Index of the longest line.
    pub main: usize,
    pub roll_spectrum: spectrum::Spectrum,
    pub pitch_spectrum: spectrum::Spectrum,
    /// f_a of eq. 12: the lower half-power frequency of the roll and pitch spectra.
    pub lowest_attitude_hz: f64,
    /// (f_s/2)/2ⁿ: the highest frequency the trend keeps.
    pub trend_max_hz: f64,
    pub config: DetrendConfig,
}

impl Detrending {
    pub fn choose(geoms: &[LineGeometry], cfg: &EstimateConfig) -> Detrending {
        let main = (0..geoms.len()).max_by_key(|&i| geoms[i].ping_count()).unwrap_or(0);
        let g = &geoms[main];
        Detrending { main, ..Self::for_line(&g.measured, g.ping_rate_hz, cfg) }
    }

    /// The settings from one line's measured attitude (its pings in order).
    pub fn for_line(measured: &[RollPitch], ping_rate_hz: f64, cfg: &EstimateConfig) -> Detrending {
        let (roll_spectrum, pitch_spectrum) = attitude_spectra(measured, ping_rate_hz);
        let (pmin, pmax) = spectrum::WAVE_PERIOD_RANGE_S;
        let f_a = [&roll_spectrum, &pitch_spectrum]
            .iter()
            .filter_map(|s| s.lower_half_power_hz(pmin, pmax))
            .fold(f64::INFINITY, f64::min);
        let lowest_attitude_hz = if f_a.is_finite() { f_a } else { 1.0 / pmax };
        let (auto_level, _) = detrend::wavelet_level(ping_rate_hz, lowest_attitude_hz, measured.len(), cfg.wavelet);
        // A level given is held to what the line's length allows, as eq. 11–12's is.
        let level =
            cfg.level.map_or(auto_level, |l| l.min(crate::wavelet::max_level(measured.len(), cfg.wavelet).max(1)));
        Detrending {
            main: 0,
            roll_spectrum,
            pitch_spectrum,
            lowest_attitude_hz,
            trend_max_hz: ping_rate_hz / 2.0 / 2f64.powi(level as i32),
            config: DetrendConfig {
                wavelet: cfg.wavelet,
                level,
                min_coverage: cfg.min_coverage,
                // The trend's along-track slope is terrain only where the trend lies below the
                // motion band: where the line's length caps the level eq. 11–12 ask for, the
                // trend keeps part of the motion (EM302_0059.gsf: 50 pings, level 2 of 3), and
                // its slope times the footprint's offset, which follows the pitch, would pose as
                // misalignment.
                footprint: level >= level_needed(cfg, ping_rate_hz, lowest_attitude_hz),
            },
        }
    }

    /// The bootstrap's block length in pings of a line: [`block_s`](Self::block_s) at its ping
    /// rate, at most a tenth of the line (so that there are blocks to resample), at least one.
    pub fn block_pings(&self, ping_rate_hz: f64, pings: usize) -> usize {
        ((self.block_s() * ping_rate_hz).ceil() as usize).min(pings / 10).max(1)
    }

    /// Twice the longest of the roll and pitch periods: the bootstrap's block length, seconds.
    pub fn block_s(&self) -> f64 {
        let (pmin, pmax) = spectrum::WAVE_PERIOD_RANGE_S;
        2.0 * [self.roll_spectrum.peak_period_s(pmin, pmax), self.pitch_spectrum.peak_period_s(pmin, pmax)]
            .into_iter()
            .flatten()
            .fold(0.0f64, f64::max)
            .max(pmin)
    }
}

/// The wavelet level eq. 11–12 ask for at a ping rate and lowest attitude frequency, before a
/// line's length caps it; where the level was given, that one.
pub(crate) fn level_needed(cfg: &EstimateConfig, ping_rate_hz: f64, lowest_attitude_hz: f64) -> usize {
    // The wave band ends at 60 s: a lower f_a is a spectrum with nothing in the band.
    let f_a = lowest_attitude_hz.max(1.0 / spectrum::WAVE_PERIOD_RANGE_S.1);
    cfg.level.unwrap_or_else(|| detrend::wavelet_level(ping_rate_hz, f_a, usize::MAX >> 1, cfg.wavelet).0)
}
