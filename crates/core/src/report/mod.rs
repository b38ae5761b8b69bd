//! The report: what a hydrographer looks at to decide whether the MRU is misaligned and
//! whether the correction removed it (the paper's argument is visual, its Figs. 3–6).
//!
//! [`build`] computes everything from the lines and α (estimated here, given, or read from an
//! estimate): the residuals before (α = 0) and after (α = α̂) with the trend of each, the
//! slope sweep, the spectra, the IHO S-44 shares, the gridded terrain before and after the
//! correction and its hillshade, and the stripe measure. [`write`] draws the figures
//! ([`figures`]) and writes `index.html` ([`html`]), the PNG files, the grids as ESRI ASCII
//! grids and `summary.json`, each through the atomic writer.

pub mod asc;
pub mod figures;
pub mod grid;
pub mod hillshade;
pub mod html;
pub mod s44;
pub mod stripes;
pub mod utm;

use crate::correct::{self, Correction};
use crate::engine::Engine;
use crate::estimate::{self, Estimate, EstimateConfig, EstimateError, LineGeometry, PreparedLine, StandardError};
use crate::io;
use crate::spectrum::{self, Diagnosis, SpectralEvidence, Spectrum};
use crate::survey::Line;
use grid::{Frame, Grid};
use hillshade::Light;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Where α comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum AlphaChoice {
    /// Estimate it from the lines.
    Estimate,
    /// α given on the command line.
    Given { alpha_deg: f64 },
    /// α (and its standard error, where it has one) from an estimate written by `estimate --json`.
    FromFile { path: String, alpha_deg: f64, alpha_stderr: Option<StandardError> },
}

#[derive(Debug, Clone)]
pub struct ReportConfig {
    pub alpha: AlphaChoice,
    /// Candidates, wavelet, lever arm and bootstrap: as for `estimate`.
    pub estimate: EstimateConfig,
    /// Grid cell; None: from the sounding density.
    pub cell_m: Option<f64>,
    /// Speed over ground for lines without positions (along-track distance from ping times).
    pub speed_m_s: f64,
    /// Elevation of the light, degrees (it comes from straight ahead along track).
    pub sun_altitude_deg: f64,
    /// Vertical exaggeration of the hillshade.
    pub z_factor: f64,
    /// Most points drawn in each scatter panel (the fits use every beam).
    pub max_scatter_points: usize,
}

impl Default for ReportConfig {
    fn default() -> Self {
        Self {
            alpha: AlphaChoice::Estimate,
            estimate: EstimateConfig::default(),
            cell_m: None,
            speed_m_s: 4.0,
            sun_altitude_deg: 30.0,
            z_factor: 1.0,
            max_scatter_points: 40_000,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Estimate(#[from] EstimateError),
    #[error("no usable beams: {0}")]
    NoBeams(String),
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("drawing {figure}: {source}")]
    Figure {
        figure: String,
        #[source]
        source: figures::FigureError,
    },
    /// A line of the report cannot be corrected with the estimate.
    #[error("line {line}: cannot be corrected: {source}")]
    Correct {
        line: String,
        #[source]
        source: correct::CorrectError,
    },
}

/// One mid-outer beam's residual for the scatter plots (paper Figs. 3, 5, 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScatterPoint {
    pub sin_pitch: f64,
    pub sin_roll: f64,
    /// Depth error, % of depth.
    pub error_pct: f64,
    /// +1 starboard, −1 port.
    pub side: f64,
}

/// A straight line fitted by least squares: error (% of depth) = intercept + slope · x.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LineFit {
    pub slope: f64,
    pub intercept: f64,
    pub points: usize,
}

pub fn fit_line(points: impl Iterator<Item = (f64, f64)>) -> Option<LineFit> {
    let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0usize, 0.0, 0.0, 0.0, 0.0);
    for (x, y) in points {
        n += 1;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let k = n as f64;
    let den = k * sxx - sx * sx;
    if n < 3 || !(den.abs() > 0.0) {
        return None;
    }
    let slope = (k * sxy - sx * sy) / den;
    Some(LineFit { slope, intercept: (sy - slope * sx) / k, points: n })
}

/// The fits of one state (before or after) of the scatter plots.
#[derive(Debug, Clone, Serialize)]
pub struct ScatterFits {
    pub port_sin_pitch: Option<LineFit>,
    pub starboard_sin_pitch: Option<LineFit>,
    pub port_sin_roll: Option<LineFit>,
    pub starboard_sin_roll: Option<LineFit>,
}

impl ScatterFits {
    fn of(points: &[ScatterPoint]) -> ScatterFits {
        let f = |side: f64, pitch: bool| {
            fit_line(
                points
                    .iter()
                    .filter(|p| p.side == side)
                    .map(|p| (if pitch { p.sin_pitch } else { p.sin_roll }, p.error_pct)),
            )
        };
        ScatterFits {
            port_sin_pitch: f(-1.0, true),
            starboard_sin_pitch: f(1.0, true),
            port_sin_roll: f(-1.0, false),
            starboard_sin_roll: f(1.0, false),
        }
    }
}

/// The scatter of mid-outer beams' depth errors, before and after (drawn: a subsample).
#[derive(Debug, Clone)]
pub struct Scatter {
    pub before: Vec<ScatterPoint>,
    pub after: Vec<ScatterPoint>,
    pub fits_before: ScatterFits,
    pub fits_after: ScatterFits,
}

/// The partial slopes against the candidate α (paper §2.3 step 2, done as a sweep).
#[derive(Debug, Clone)]
pub struct SlopeCurve {
    pub alphas_deg: Vec<f64>,
    /// Partial slopes of ε (fraction of depth) on tanθ·sin p′ and tanθ·sin r′.
    pub slope_pitch: Vec<f64>,
    pub slope_roll: Vec<f64>,
    /// Where the slope on tanθ·sin p′ crosses zero (None: it does not within the range).
    pub zero_crossing_deg: Option<f64>,
    /// The α the correction uses, and its 95 % interval where it has a standard error.
    pub alpha_deg: f64,
    pub interval_deg: Option<[f64; 2]>,
}

/// Spectra of the residuals (mid-outer beams, starboard minus port, % of depth) and of the
/// attitude (sin r′, sin p′), with the diagnosis of paper §2.2.
#[derive(Debug, Clone)]
pub struct Spectra {
    pub roll: Spectrum,
    pub pitch: Spectrum,
    pub residual_before: Spectrum,
    pub residual_after: Spectrum,
    pub diagnosis_before: (Diagnosis, SpectralEvidence),
    pub diagnosis_after: (Diagnosis, SpectralEvidence),
    /// The line the spectra are of.
    pub line: String,
}

/// Gridded terrain before and after, with its hillshade.
#[derive(Debug, Clone)]
pub struct Terrain {
    /// Depth (positive down), NaN where empty.
    pub before: Grid,
    pub after: Grid,
    pub hillshade_before: Vec<u8>,
    pub hillshade_after: Vec<u8>,
    pub light: Light,
    pub frame: TerrainFrame,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TerrainFrame {
    /// Across-track (x) and along-track (y) distance of one line, metres.
    Track { line: String, along_from: String },
    /// UTM eastings and northings.
    Map { zone: utm::Zone },
}

/// Everything the report shows.
pub struct Report {
    pub summary: Summary,
    pub scatter: Scatter,
    pub curve: SlopeCurve,
    pub spectra: Spectra,
    pub compliance: Vec<s44::Compliance>,
    pub compliance_by_angle: s44::AngleShares,
    /// The view shown: one line in track coordinates, or the survey on the map.
    pub terrain: Terrain,
    /// The longest line in track coordinates, where the stripes are measured (the same as
    /// `terrain` for a one-line survey).
    pub track: Option<Terrain>,
}

#[derive(Debug, Clone, Serialize)]
pub struct LineSummary {
    pub name: String,
    pub pings: usize,
    pub beams: usize,
    pub has_positions: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct GridSummary {
    pub frame: TerrainFrame,
    pub cell_m: f64,
    pub columns: usize,
    pub rows: usize,
    pub x_min: f64,
    pub y_min: f64,
    pub light: Light,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub alpha_deg: f64,
    pub alpha_stderr_deg: Option<f64>,
    /// "estimated", "given", or "from FILE".
    pub alpha_source: String,
    pub alpha_interval_95_deg: Option<[f64; 2]>,
    pub lever_arm_m: Option<[f64; 3]>,
    pub lines: Vec<LineSummary>,
    pub lines_without_positions: Vec<String>,
    pub diagnosis_before: Diagnosis,
    pub diagnosis_after: Diagnosis,
    pub diagnosis_text: String,
    pub roll_period_s: Option<f64>,
    pub pitch_period_s: Option<f64>,
    pub residual_period_before_s: Option<f64>,
    pub residual_period_after_s: Option<f64>,
    /// Partial slopes of ε on tanθ·sin p′ and tanθ·sin r′ at α = 0 and at α.
    pub slope_pitch_before: f64,
    pub slope_pitch_after: f64,
    pub slope_roll_before: f64,
    pub slope_roll_after: f64,
    pub zero_crossing_deg: Option<f64>,
    pub residual_rms_before_pct: f64,
    pub residual_rms_after_pct: f64,
    pub scatter_fits_before: ScatterFits,
    pub scatter_fits_after: ScatterFits,
    pub s44: Vec<s44::Compliance>,
    pub stripes: Option<stripes::StripeMeasure>,
    pub grid: GridSummary,
    pub estimate: Option<Estimate>,
    pub files: Vec<String>,
}

/// Progress callback: (step, done, total).
pub type Progress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);

/// Steps [`build`] reports, then [`write`].
pub const BUILD_STEPS: usize = 6;
pub const WRITE_STEPS: usize = 2;

/// Computes the report of `lines` (one survey: the same MRU mounting).
pub fn build(
    lines: &[Line],
    cfg: &ReportConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<Report, ReportError> {
    if lines.is_empty() {
        return Err(ReportError::NoBeams("no lines".into()));
    }
    let mut step = 0;
    let mut next = |what: &str| {
        progress(what, step, BUILD_STEPS);
        step += 1;
    };
    next("estimating α");
    let (alpha_deg, alpha_stderr, alpha_source, est) = match &cfg.alpha {
        AlphaChoice::Estimate => {
            let inner = |what: &str, _: usize, _: usize| progress(&format!("estimating α: {what}"), 0, BUILD_STEPS);
            let e = estimate::estimate(lines, &cfg.estimate, engine, &inner)?;
            let se = StandardError { value: e.alpha_stderr_deg, dof: e.alpha_stderr_dof };
            (e.alpha_deg, Some(se).filter(|s| s.value.is_finite()), "estimated".to_string(), Some(e))
        }
        AlphaChoice::Given { alpha_deg } => (*alpha_deg, None, "given".to_string(), None),
        AlphaChoice::FromFile { path, alpha_deg, alpha_stderr } => {
            (*alpha_deg, *alpha_stderr, format!("from {path}"), None)
        }
    };
    let alpha = alpha_deg.to_radians();

    next("detrending before and after");
    let geoms: Vec<LineGeometry> =
        lines.iter().map(|l| LineGeometry::new(l, cfg.estimate.lever_arm_m)).collect::<Result<_, _>>()?;
    let setup = estimate::Detrending::choose(&geoms, &cfg.estimate);
    let (before, after): (Vec<PreparedLine>, Vec<PreparedLine>) =
        rayon::join(|| prep_all(&geoms, 0.0, &setup.config), || prep_all(&geoms, alpha, &setup.config));
    if before.iter().map(|p| p.input.beam_count()).sum::<usize>() < 10 {
        return Err(ReportError::NoBeams("fewer than ten beams have a trend".into()));
    }

    next("sweeping candidates");
    let mut alphas_deg = cfg.estimate.candidates_deg();
    if alpha_deg < alphas_deg[0] || alpha_deg > alphas_deg[alphas_deg.len() - 1] {
        let step = cfg.estimate.alpha.step_deg;
        let lo = alphas_deg[0].min(alpha_deg - 1.0);
        let hi = alphas_deg[alphas_deg.len() - 1].max(alpha_deg + 1.0);
        alphas_deg = (0..=((hi - lo) / step).round() as usize).map(|i| lo + i as f64 * step).collect();
    }
    let alphas: Vec<f64> = alphas_deg.iter().map(|a| a.to_radians()).collect();
    let regs = estimate::sweep_regressions(&after, &alphas, engine).map_err(EstimateError::from)?;
    let slope_pitch: Vec<f64> = regs.iter().map(|r| r.map_or(f64::NAN, |r| r.slope_pitch)).collect();
    let slope_roll: Vec<f64> = regs.iter().map(|r| r.map_or(f64::NAN, |r| r.slope_roll)).collect();
    let zero_crossing_deg = estimate::zero_crossing(&alphas_deg, &slope_pitch);
    // α ± t₀.₉₇₅(ν)·σ (estimate/interval.rs); ±1.96σ from a file that gives no ν.
    let interval = alpha_stderr.map(|s| s.interval_95(alpha_deg)).filter(|[lo, hi]| lo.is_finite() && hi.is_finite());
    let alpha_stderr_deg = alpha_stderr.map(|s| s.value);
    let at = |prepared: &[PreparedLine], a: f64| -> Result<Option<estimate::Regression>, ReportError> {
        Ok(estimate::sweep_regressions(prepared, &[a], engine).map_err(EstimateError::from)?[0])
    };
    let (reg_before, reg_after) = (at(&before, 0.0)?, at(&after, alpha)?);
    let curve =
        SlopeCurve { alphas_deg, slope_pitch, slope_roll, zero_crossing_deg, alpha_deg, interval_deg: interval };

    // Residuals: the scatter of the mid-outer beams and every beam for S-44.
    let collect = |prepared: &[PreparedLine]| {
        let mut scatter = Vec::new();
        let mut tvu = Vec::new();
        for p in prepared {
            for_each_residual(p, |pt, residual_m, depth_m, angle_deg| {
                if pt.side != 0.0 {
                    scatter.push(pt);
                }
                tvu.push((residual_m, depth_m, angle_deg));
            });
        }
        (scatter, tvu)
    };
    let ((scatter_before, tvu_before), (scatter_after, tvu_after)) = (collect(&before), collect(&after));
    let pairs = |v: &[(f64, f64, f64)]| -> Vec<(f64, f64)> { v.iter().map(|t| (t.0, t.1)).collect() };
    let compliance = s44::compliance(&pairs(&tvu_before), &pairs(&tvu_after));
    let by_angle = s44::by_angle(&tvu_before, &tvu_after, 5.0, 100);
    let scatter = Scatter {
        fits_before: ScatterFits::of(&scatter_before),
        fits_after: ScatterFits::of(&scatter_after),
        before: thin(scatter_before, cfg.max_scatter_points),
        after: thin(scatter_after, cfg.max_scatter_points),
    };

    // Spectra of the longest line.
    let main = setup.main;
    let rate = geoms[main].ping_rate_hz;
    let pct = |x: Vec<f64>| -> Vec<f64> { x.into_iter().map(|v| 100.0 * v).collect() };
    let residual_before = spectrum::periodogram(&pct(estimate::side_series(&before[main], 0.0)), rate);
    let residual_after = spectrum::periodogram(&pct(estimate::side_series(&after[main], alpha)), rate);
    let diagnosis_before = spectrum::diagnose(&residual_before, &setup.roll_spectrum, &setup.pitch_spectrum, 1.0);
    let diagnosis_after = spectrum::diagnose(&residual_after, &setup.roll_spectrum, &setup.pitch_spectrum, 1.0);
    let spectra = Spectra {
        roll: setup.roll_spectrum.clone(),
        pitch: setup.pitch_spectrum.clone(),
        residual_before,
        residual_after,
        diagnosis_before,
        diagnosis_after,
        line: lines[main].name.clone(),
    };
    drop((before, after));

    next("correcting the lines");
    let correction = Correction { alpha_deg, lever_arm_m: cfg.estimate.lever_arm_m, ..Default::default() };
    let corrected: Vec<Line> = lines
        .iter()
        .map(|l| {
            correct::correct_line(l, &correction)
                .map_err(|source| ReportError::Correct { line: l.name.clone(), source })
        })
        .collect::<Result<_, _>>()?;

    next("gridding the terrain");
    let zone = grid::survey_zone(lines);
    let with_positions: Vec<usize> = (0..lines.len()).filter(|&i| grid::has_positions(&lines[i])).collect();
    let pitch_period_s = spectra.diagnosis_before.1.pitch_period_s;
    let track_frame = Frame::Track { zone, speed_m_s: cfg.speed_m_s };
    let along_from = if grid::has_positions(&lines[main]) {
        "positions".to_string()
    } else {
        format!("ping times at {} m/s (the line has no positions)", cfg.speed_m_s)
    };
    let light_track =
        Light { azimuth_deg: 0.0, altitude_deg: cfg.sun_altitude_deg, z_factor: cfg.z_factor, scale: 1.0 };
    let track = terrain_of(
        &[&lines[main]],
        &[&corrected[main]],
        track_frame,
        cfg.cell_m,
        light_track,
        TerrainFrame::Track { line: lines[main].name.clone(), along_from },
    );
    let map = match zone {
        Some(zone) if lines.len() > 1 => {
            // Light from straight ahead of the longest line with positions.
            let lead = *with_positions.iter().max_by_key(|&&i| lines[i].ping_count()).unwrap();
            let course = grid::course_made_good(&lines[lead], zone).unwrap_or(0.0).to_degrees().rem_euclid(360.0);
            let light = Light { azimuth_deg: course, ..light_track };
            let (b, a): (Vec<&Line>, Vec<&Line>) = with_positions.iter().map(|&i| (&lines[i], &corrected[i])).unzip();
            terrain_of(&b, &a, Frame::Map { zone }, cfg.cell_m, light, TerrainFrame::Map { zone })
        }
        _ => None,
    };
    next("measuring the stripes");
    let stripes = match (&track, pitch_period_s) {
        (Some(t), Some(period)) => {
            let speed = along_track_speed(&lines[main], track_frame);
            stripes::measure(t, 1.0 / (period * speed))
        }
        _ => None,
    };
    let (terrain, track) = match map {
        Some(m) => (m, track),
        None => (track.ok_or_else(|| ReportError::NoBeams("the beams could not be gridded".into()))?, None),
    };

    let diagnosis_text = diagnosis_words(&spectra);
    let summary = Summary {
        alpha_deg,
        alpha_stderr_deg,
        alpha_source,
        alpha_interval_95_deg: interval,
        lever_arm_m: cfg.estimate.lever_arm_m,
        lines: lines
            .iter()
            .map(|l| LineSummary {
                name: l.name.clone(),
                pings: l.ping_count(),
                beams: l.beam_count(),
                has_positions: grid::has_positions(l),
            })
            .collect(),
        lines_without_positions: lines.iter().filter(|l| !grid::has_positions(l)).map(|l| l.name.clone()).collect(),
        diagnosis_before: spectra.diagnosis_before.0,
        diagnosis_after: spectra.diagnosis_after.0,
        diagnosis_text,
        roll_period_s: spectra.diagnosis_before.1.roll_period_s,
        pitch_period_s,
        residual_period_before_s: spectra.diagnosis_before.1.residual_period_s,
        residual_period_after_s: spectra.diagnosis_after.1.residual_period_s,
        slope_pitch_before: reg_before.map_or(f64::NAN, |r| r.slope_pitch),
        slope_pitch_after: reg_after.map_or(f64::NAN, |r| r.slope_pitch),
        slope_roll_before: reg_before.map_or(f64::NAN, |r| r.slope_roll),
        slope_roll_after: reg_after.map_or(f64::NAN, |r| r.slope_roll),
        zero_crossing_deg,
        residual_rms_before_pct: reg_before.map_or(f64::NAN, |r| 100.0 * r.residual_rms),
        residual_rms_after_pct: reg_after.map_or(f64::NAN, |r| 100.0 * r.residual_rms),
        scatter_fits_before: scatter.fits_before.clone(),
        scatter_fits_after: scatter.fits_after.clone(),
        s44: compliance.clone(),
        stripes,
        grid: GridSummary {
            frame: terrain.frame.clone(),
            cell_m: terrain.before.cell_m,
            columns: terrain.before.columns,
            rows: terrain.before.rows,
            x_min: terrain.before.x_min,
            y_min: terrain.before.y_min,
            light: terrain.light,
        },
        estimate: est,
        files: vec![],
    };
    next("done");
    Ok(Report { summary, scatter, curve, spectra, compliance, compliance_by_angle: by_angle, terrain, track })
}

fn prep_all(geoms: &[LineGeometry], alpha: f64, cfg: &crate::detrend::DetrendConfig) -> Vec<PreparedLine> {
    geoms.iter().map(|g| g.prepare(alpha, cfg)).collect()
}

/// Calls `f` with every used beam of a prepared line: its scatter point (side 0 for beams
/// that are not mid-outer), its residual in metres, the trend depth and the beam's angle
/// from the vertical (degrees, starboard positive) under the prepared candidate.
fn for_each_residual(p: &PreparedLine, mut f: impl FnMut(ScatterPoint, f64, f64, f64)) {
    let inp = &p.input;
    for i in 0..inp.ping_count() {
        let (sin_pitch, sin_roll) = (inp.measured[i].pitch.sin(), inp.measured[i].roll.sin());
        let c = inp.base[i];
        for b in 0..inp.beams_in_ping(i) {
            let v = inp.beam(i, b);
            // u = (v/T0, −S·vy/T0, −S·vz/T0, −1/T0) (engine module comment): T0 the trend depth.
            let depth_m = -1.0 / v.u[5];
            let vertical = c[0] * v.u[0] + c[1] * v.u[1] + c[2] * v.u[2];
            let across = c[3] * v.u[1] + c[4] * v.u[2];
            let angle_deg = across.atan2(vertical).to_degrees();
            let side = p.diagnosis_side[inp.ping_offsets[i] + b];
            let point = ScatterPoint { sin_pitch, sin_roll, error_pct: 100.0 * v.eps0, side };
            f(point, v.eps0 * depth_m, depth_m, angle_deg);
        }
    }
}

/// Every k-th point, so that at most `max` remain.
fn thin<T>(v: Vec<T>, max: usize) -> Vec<T> {
    let k = v.len().div_ceil(max.max(1)).max(1);
    v.into_iter().step_by(k).collect()
}

/// Grids and hillshades lines before and after on the same grid.
fn terrain_of(
    before: &[&Line],
    after: &[&Line],
    frame: Frame,
    cell_m: Option<f64>,
    light: Light,
    kind: TerrainFrame,
) -> Option<Terrain> {
    let pos_before: Vec<_> = before.iter().map(|l| grid::beam_positions(l, frame)).collect();
    let pos_after: Vec<_> = after.iter().map(|l| grid::beam_positions(l, frame)).collect();
    let cell = cell_m.unwrap_or_else(|| grid::suggested_cell_m(before, &pos_before));
    let g_before = grid::grid_lines(before, &pos_before, cell)?;
    let g_after = grid::grid_like(after, &pos_after, &g_before);
    let elevation = |g: &Grid| g.map(|d| -d);
    let (hillshade_before, hillshade_after) = rayon::join(
        || hillshade::hillshade(&elevation(&g_before), &light),
        || hillshade::hillshade(&elevation(&g_after), &light),
    );
    Some(Terrain { before: g_before, after: g_after, hillshade_before, hillshade_after, light, frame: kind })
}

/// Along-track distance per second of a line in a track frame.
fn along_track_speed(line: &Line, frame: Frame) -> f64 {
    let n = line.ping_count();
    let Frame::Track { zone, speed_m_s } = frame else { return 1.0 };
    match zone {
        Some(zone) if grid::has_positions(line) && n >= 2 => {
            let (lat, lon) = (line.pings.latitude_deg.as_ref().unwrap(), line.pings.longitude_deg.as_ref().unwrap());
            let (e0, n0) = zone.project(lat[0], lon[0]);
            let (e1, n1) = zone.project(lat[n - 1], lon[n - 1]);
            let dt = line.pings.time_s[n - 1] - line.pings.time_s[0];
            if dt > 0.0 {
                (e1 - e0).hypot(n1 - n0) / dt
            } else {
                speed_m_s
            }
        }
        _ => speed_m_s,
    }
}

/// The diagnosis of paper §2.2 in words.
pub fn diagnosis_words(s: &Spectra) -> String {
    let (d, ev) = &s.diagnosis_before;
    let per = |t: Option<f64>| t.map_or("unknown".to_string(), |t| format!("{t:.1} s"));
    let peak = format!(
        "The residual of the mid-outer beams (starboard minus port) peaks at {}; the roll period is {} and the pitch period {} \
         (band power over the wave band's median: {:.0}× at the pitch period, {:.0}× at the roll period).",
        per(ev.residual_period_s),
        per(ev.roll_period_s),
        per(ev.pitch_period_s),
        ev.pitch_band_to_floor,
        ev.roll_band_to_floor
    );
    let verdict = match d {
        Diagnosis::Misalignment => {
            "The depth error follows the pitch: the signature of an MRU turned about its vertical axis (misalignment)."
        }
        Diagnosis::RollScaleOrLatency => {
            "The depth error follows the roll: a roll scale error or a latency, not a misalignment."
        }
        Diagnosis::Both => {
            "The depth error follows both the pitch and the roll: a misalignment and a roll scale error or latency."
        }
        Diagnosis::None => "No attitude-driven depth error stands out of the noise.",
    };
    let drop = pitch_power_drop(s);
    let after = match s.diagnosis_after.0 {
        Diagnosis::None => {
            format!("After the correction the power at the pitch period is {drop:.0} times lower and no peak remains.")
        }
        d => format!(
            "After the correction the power at the pitch period is {drop:.0} times lower; what is left still reads as \
             \"{}\" by the same rule ({:.0}× the floor at the pitch period, {:.0}× at the roll period).",
            d.as_str().replace('_', " "),
            s.diagnosis_after.1.pitch_band_to_floor,
            s.diagnosis_after.1.roll_band_to_floor
        ),
    };
    format!("{peak} {verdict} {after}")
}

/// Residual band power at the pitch period before over after the correction.
pub fn pitch_power_drop(s: &Spectra) -> f64 {
    match s.diagnosis_before.1.pitch_period_s {
        Some(t) => s.residual_before.band_power(1.0 / t) / s.residual_after.band_power(1.0 / t),
        None => f64::NAN,
    }
}

/// Writes the report into `folder` (created if needed): `index.html`, the figures as PNG,
/// the grids as ESRI ASCII grids (elevation, m, positive up), and `summary.json`.
pub fn write(report: &mut Report, folder: &Path, progress: Progress) -> Result<Vec<PathBuf>, ReportError> {
    let io_err = |path: &Path| {
        let p = path.display().to_string();
        move |source| ReportError::Io { path: p, source }
    };
    std::fs::create_dir_all(folder).map_err(io_err(folder))?;
    progress("drawing the figures", 0, WRITE_STEPS);
    let figures = figures::draw_all(report)?;
    progress("writing the files", 1, WRITE_STEPS);
    let mut written = Vec::new();
    let put = |written: &mut Vec<PathBuf>, name: &str, bytes: &[u8]| -> Result<(), ReportError> {
        let path = folder.join(name);
        io::write_atomic(&path, bytes).map_err(io_err(&path))?;
        written.push(path);
        Ok(())
    };
    for f in &figures {
        put(&mut written, &f.file, &f.png)?;
    }
    let mut grids = vec![("terrain", &report.terrain)];
    if let Some(t) = &report.track {
        grids.push(("track", t));
    }
    for (stem, t) in grids {
        for (state, g) in [("before", &t.before), ("after", &t.after)] {
            let path = folder.join(format!("{stem}_{state}.asc"));
            asc::write_grid(&path, &g.map(|d| -d), 3).map_err(io_err(&path))?;
            written.push(path);
            if let TerrainFrame::Map { zone } = &t.frame {
                put(&mut written, &format!("{stem}_{state}.prj"), zone.esri_wkt().as_bytes())?;
            }
        }
    }
    let mut names: Vec<String> =
        written.iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
    names.push("summary.json".into());
    names.push("index.html".into());
    report.summary.files = names;
    let page = html::page(report, &figures);
    let json = serde_json::to_string_pretty(&report.summary).expect("the summary serialises") + "\n";
    put(&mut written, "summary.json", json.as_bytes())?;
    put(&mut written, "index.html", page.as_bytes())?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_fit_and_thinning() {
        let f = fit_line((0..10).map(|i| (i as f64, 2.0 + 0.5 * i as f64))).unwrap();
        assert!((f.slope - 0.5).abs() < 1e-12 && (f.intercept - 2.0).abs() < 1e-12 && f.points == 10);
        assert!(fit_line([(1.0, 1.0), (1.0, 2.0), (1.0, 3.0)].into_iter()).is_none());
        assert_eq!(thin((0..10).collect(), 4), vec![0, 3, 6, 9]);
        assert_eq!(thin((0..3).collect(), 4), vec![0, 1, 2]);
    }
}
