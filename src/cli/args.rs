//! The arguments of every subcommand (clap), and the parsers of their values, whose errors
//! are [`ValueError`]s: clap prints them after the option they belong to.

use super::*;
use clap::Args;

/// What is wrong with an option's value: the text given, and what the option takes.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValueError {
    #[error("`{text}` is not a number")]
    NotANumber { text: String },
    #[error("`{text}` is not a whole number")]
    NotAWholeNumber { text: String },
    #[error("{value} is not a finite number above zero")]
    NotPositive { value: f64 },
    #[error("`{text}`: {source}")]
    BadComponent {
        text: String,
        #[source]
        source: std::num::ParseFloatError,
    },
    #[error("`{text}`: expected {expected}")]
    Shape { text: String, expected: &'static str },
    #[error("`{text}`: each component must be a number within ±200 m")]
    Lever { text: String },
    #[error("{value}: {what} from {lo} to {hi}")]
    OutOfRange { value: f64, what: &'static str, lo: f64, hi: f64 },
    #[error("{value}: from 10 to 100000 replicates")]
    Replicates { value: usize },
    #[error("{value}: a wavelet level from 1 to 20")]
    Level { value: usize },
    #[error("`{text}`: need MIN < MAX and STEP > 0")]
    EmptyRange { text: String },
    #[error("`{text}`: the candidates must lie within ±45°")]
    RangeBeyond45 { text: String },
    #[error("`{text}`: {candidates:.0} candidates; at most 10⁶ (a larger STEP)")]
    TooManyCandidates { text: String, candidates: f64 },
}

fn number(s: &str) -> Result<f64, ValueError> {
    s.trim().parse().map_err(|_| ValueError::NotANumber { text: s.into() })
}

fn whole_number(s: &str) -> Result<usize, ValueError> {
    s.trim().parse().map_err(|_| ValueError::NotAWholeNumber { text: s.into() })
}

/// Numbers separated by `sep`, as many as `N`.
fn numbers<const N: usize>(s: &str, sep: char, expected: &'static str) -> Result<[f64; N], ValueError> {
    let v: Vec<f64> = s
        .split(sep)
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|source| ValueError::BadComponent { text: s.into(), source })?;
    v.try_into().map_err(|_| ValueError::Shape { text: s.into(), expected })
}

/// A finite number above zero.
pub(super) fn positive_finite(s: &str) -> Result<f64, ValueError> {
    let v = number(s)?;
    if !(v.is_finite() && v > 0.0) {
        return Err(ValueError::NotPositive { value: v });
    }
    Ok(v)
}

/// Parses "a,b,c" into three numbers.
pub(super) fn parse_triplet(s: &str) -> Result<[f64; 3], ValueError> {
    numbers(s, ',', "three numbers DX,DY,DZ")
}

/// A lever arm "dx,dy,dz", metres: finite, each component within ±200 m (a ship's length).
pub(super) fn parse_lever(s: &str) -> Result<[f64; 3], ValueError> {
    let v = parse_triplet(s)?;
    if !v.iter().all(|x| x.is_finite() && x.abs() <= 200.0) {
        return Err(ValueError::Lever { text: s.into() });
    }
    Ok(v)
}

/// A number within `[lo, hi]` (finite), for an option of that physical range.
pub(super) fn bounded(s: &str, lo: f64, hi: f64, what: &'static str) -> Result<f64, ValueError> {
    let v = number(s)?;
    if !(v >= lo && v <= hi) {
        return Err(ValueError::OutOfRange { value: v, what, lo, hi });
    }
    Ok(v)
}

/// A misalignment to apply or inject: within the ±45° the candidates may span.
pub(super) fn parse_alpha_deg(s: &str) -> Result<f64, ValueError> {
    bounded(s, -45.0, 45.0, "a misalignment in degrees")
}

/// A roll scale error s (the vessel's roll is (1 + s) times the MRU's).
pub(super) fn parse_roll_scale(s: &str) -> Result<f64, ValueError> {
    bounded(s, -0.9, 10.0, "a roll scale")
}

/// A latency, seconds.
pub(super) fn parse_latency_s(s: &str) -> Result<f64, ValueError> {
    bounded(s, -10.0, 10.0, "a latency in seconds")
}

/// Parses "min:max:step" (degrees).
pub(super) fn parse_range(s: &str) -> Result<[f64; 3], ValueError> {
    let r: [f64; 3] = numbers(s, ':', "MIN:MAX:STEP in degrees")?;
    if !(r[2] > 0.0 && r[1] > r[0]) {
        return Err(ValueError::EmptyRange { text: s.into() });
    }
    // A misalignment is a few degrees; a million candidates is already 64 MB a line.
    if !(r[0] >= -45.0 && r[1] <= 45.0) {
        return Err(ValueError::RangeBeyond45 { text: s.into() });
    }
    if (r[1] - r[0]) / r[2] > 1e6 {
        return Err(ValueError::TooManyCandidates { text: s.into(), candidates: (r[1] - r[0]) / r[2] });
    }
    Ok(r)
}

/// A bootstrap's replicates: enough for a standard error, few enough to hold.
pub(super) fn parse_replicates(s: &str) -> Result<usize, ValueError> {
    let n = whole_number(s)?;
    if !(10..=100_000).contains(&n) {
        return Err(ValueError::Replicates { value: n });
    }
    Ok(n)
}

/// A wavelet level: 1 to 20 (a line of 2²⁰ pings and more).
pub(super) fn parse_level(s: &str) -> Result<usize, ValueError> {
    let n = whole_number(s)?;
    if !(1..=20).contains(&n) {
        return Err(ValueError::Level { value: n });
    }
    Ok(n)
}

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Output line (.csv, .gsf or .kmall).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the same line without the misalignment.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true, value_parser = parse_alpha_deg)]
    pub alpha_deg: f64,
    /// Roll scale error s of the MRU: the vessel's roll is (1 + s) times the reported one.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_roll_scale)]
    pub roll_scale: f64,
    /// Latency: the sonar applies the attitude of this many seconds earlier.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_latency_s)]
    pub latency_s: f64,
    /// Lever arm MRU → transducer, x forward, y starboard, z down (m).
    #[arg(long, default_value = "6,-3,4", value_parser = parse_lever, allow_hyphen_values = true)]
    pub lever: [f64; 3],
    #[arg(long, default_value_t = 2400)]
    pub pings: usize,
    #[arg(long, default_value_t = 126)]
    pub beams: usize,
    #[arg(long, default_value_t = 75.0)]
    pub depth: f64,
    #[arg(long, value_enum, default_value_t = Terrain::Sandwaves)]
    pub terrain: Terrain,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seconds between pings.
    #[arg(long, default_value_t = 0.5)]
    pub ping_interval: f64,
    /// Replay the vessel motion of this GSF file's attitude records (id 12) instead of a
    /// random sea; the line must not last longer than the record.
    #[arg(long)]
    pub attitude_from: Option<PathBuf>,
    /// Roll, pitch and heave (random or replayed) times this.
    #[arg(long, default_value_t = 1.0)]
    pub motion_gain: f64,
    /// Periods (s) and amplitudes (degrees) of the random sea.
    #[arg(long, default_value_t = 10.0)]
    pub roll_period_s: f64,
    #[arg(long, default_value_t = 20.0)]
    pub pitch_period_s: f64,
    #[arg(long, default_value_t = 5.0)]
    pub roll_amplitude_deg: f64,
    #[arg(long, default_value_t = 5.0)]
    pub pitch_amplitude_deg: f64,
    /// Ship speed, m/s.
    #[arg(long, default_value_t = 4.0)]
    pub speed_m_s: f64,
    /// Swath width, degrees.
    #[arg(long, default_value_t = 150.0)]
    pub swath_deg: f64,
    /// Plane slopes added to the terrain, along and across the track (0.01 = 1%).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub slope_along: f64,
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub slope_across: f64,
    /// Bedforms added to the terrain: wavelength (m), height crest to trough (m), and the
    /// crests' direction from the track (degrees; 90: across the track).
    #[arg(long)]
    pub bedform_wavelength_m: Option<f64>,
    #[arg(long, default_value_t = 0.5)]
    pub bedform_height_m: f64,
    #[arg(long, default_value_t = 90.0, allow_hyphen_values = true)]
    pub bedform_crest_deg: f64,
    /// A ridge along the track: height, width (1σ) and across-track offset (m).
    #[arg(long, default_value_t = 0.0)]
    pub ridge_height_m: f64,
    #[arg(long, default_value_t = 40.0)]
    pub ridge_width_m: f64,
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub ridge_offset_m: f64,
    /// Rugged relief added to the terrain, RMS height (m), and its seed (lines of one survey
    /// share it).
    #[arg(long, default_value_t = 0.0)]
    pub rugged_m: f64,
    #[arg(long, default_value_t = 7)]
    pub terrain_seed: u64,
    /// Run back over the same ground: the reciprocal of the line.
    #[arg(long)]
    pub reciprocal: bool,
    /// Share of beams with a range spike of 5–30%.
    #[arg(long, default_value_t = 0.0)]
    pub spike_fraction: f64,
    /// Pings whose recorded pitch holds 327.67° (a header spike).
    #[arg(long, default_value_t = 0)]
    pub fill_pings: usize,
    /// The true lever arm less the applied one (--lever), x forward, y starboard, z down (m):
    /// a lever arm error for the joint model to find.
    #[arg(long, default_value = "0,0,0", value_parser = parse_lever, allow_hyphen_values = true)]
    pub lever_error: [f64; 3],
}

impl SimulateArgs {
    pub(super) fn config(&self) -> Result<SimConfig> {
        if !(self.ping_interval > 0.0 && self.ping_interval.is_finite()) {
            bail!("--ping-interval must be a finite number above zero");
        }
        // α, roll scale, latency and the lever arms are bounded by their parsers.
        let checks: [(&str, f64, f64, f64); 14] = [
            ("--depth", self.depth, 0.5, 1e8),
            ("--motion-gain", self.motion_gain, 0.0, 10.0),
            ("--roll-period-s", self.roll_period_s, 1.0, 200.0),
            ("--pitch-period-s", self.pitch_period_s, 1.0, 200.0),
            ("--roll-amplitude-deg", self.roll_amplitude_deg, 0.0, 45.0),
            ("--pitch-amplitude-deg", self.pitch_amplitude_deg, 0.0, 45.0),
            ("--speed-m-s", self.speed_m_s, 0.0, 20.0),
            ("--swath-deg", self.swath_deg, 1.0, 170.0),
            ("--slope-along", self.slope_along, -1.0, 1.0),
            ("--slope-across", self.slope_across, -1.0, 1.0),
            ("--bedform-height-m", self.bedform_height_m, 0.0, 50.0),
            ("--ridge-height-m", self.ridge_height_m, -1000.0, 1000.0),
            ("--rugged-m", self.rugged_m, 0.0, 100.0),
            ("--spike-fraction", self.spike_fraction, 0.0, 1.0),
        ];
        for (name, v, lo, hi) in checks {
            if !(v >= lo && v <= hi) {
                bail!("{name} {v}: must be a number from {lo} to {hi}");
            }
        }
        if let Some(w) = self.bedform_wavelength_m {
            if !(0.5..=100_000.0).contains(&w) {
                bail!("--bedform-wavelength-m {w}: must be a number from 0.5 to 100000");
            }
        }
        if !(self.ridge_width_m > 0.0 && self.ridge_width_m.is_finite() && self.ridge_offset_m.is_finite()) {
            bail!("--ridge-width-m must be above zero and --ridge-offset-m finite");
        }
        // The recorded and the truth line are held in memory, some 80 bytes a beam.
        if self.pings < 2 || self.beams < 2 || self.beams > 4096 || self.pings.saturating_mul(self.beams) > 100_000_000
        {
            bail!("--pings must be at least 2, --beams from 2 to 4096, and pings × beams at most 10⁸ (8 GB in memory)");
        }
        let features = crate::sim::Features {
            slope_along: self.slope_along,
            slope_across: self.slope_across,
            bedforms: self.bedform_wavelength_m.map(|wavelength_m| crate::sim::Bedforms {
                wavelength_m,
                height_m: self.bedform_height_m,
                crest_deg: self.bedform_crest_deg,
            }),
            ridge_height_m: self.ridge_height_m,
            ridge_width_m: self.ridge_width_m,
            ridge_offset_m: self.ridge_offset_m,
            rugged_m: self.rugged_m,
            terrain_seed: self.terrain_seed,
        };
        let attitude = match &self.attitude_from {
            None => AttitudeSource::RandomSea,
            Some(path) => {
                let series = gsf::attitude_series(&gsf::read(path)?)?;
                let needed = self.pings.saturating_sub(1) as f64 * self.ping_interval;
                if needed > series.duration_s() {
                    bail!(
                        "{}: the attitude record lasts {:.1} s; {} pings {} s apart need {needed:.1} s \
                         (fewer pings or a shorter --ping-interval)",
                        path.display(),
                        series.duration_s(),
                        self.pings,
                        self.ping_interval
                    );
                }
                AttitudeSource::Replay(series)
            }
        };
        Ok(SimConfig {
            alpha_deg: self.alpha_deg,
            roll_scale: self.roll_scale,
            latency_s: self.latency_s,
            lever_arm_m: self.lever,
            pings: self.pings,
            beams: self.beams,
            depth_m: self.depth,
            terrain: self.terrain,
            seed: self.seed,
            ping_interval_s: self.ping_interval,
            attitude,
            features,
            motion_gain: self.motion_gain,
            roll_period_s: self.roll_period_s,
            pitch_period_s: self.pitch_period_s,
            roll_amplitude_deg: self.roll_amplitude_deg,
            pitch_amplitude_deg: self.pitch_amplitude_deg,
            speed_m_s: self.speed_m_s,
            swath_deg: self.swath_deg,
            reciprocal: self.reciprocal,
            spike_fraction: self.spike_fraction,
            fill_pings: self.fill_pings,
            lever_error_m: self.lever_error,
            ..Default::default()
        })
    }
}

#[derive(Args, Debug)]
pub struct EstimateArgs {
    /// Lines (.csv, .gsf), or folders of them: all are pooled into one α.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub options: EstimateOptions,
    /// Estimate misalignment, roll scale, latency and lever arm corrections jointly.
    #[arg(long)]
    pub joint: bool,
    /// With --joint: the parameters to estimate (the others stay 0), of alpha_deg, roll_scale,
    /// latency_s, lever_dx_m, lever_dy_m, lever_dz_m.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "alpha_deg,roll_scale,latency_s,lever_dx_m,lever_dy_m,lever_dz_m"
    )]
    pub free: Vec<String>,
    /// With --joint: the largest |α| the fit may reach, degrees.
    #[arg(long, default_value_t = 10.0, value_parser = positive_finite)]
    pub max_alpha_deg: f64,
    /// With --joint: the largest |roll scale error| the fit may reach.
    #[arg(long, default_value_t = 0.2, value_parser = positive_finite)]
    pub max_roll_scale: f64,
    /// With --joint: the largest |latency| the fit may reach, seconds.
    #[arg(long, default_value_t = 1.0, value_parser = positive_finite)]
    pub max_latency_s: f64,
    /// With --joint: the largest correction of each lever arm component, metres.
    #[arg(long, default_value_t = 5.0, value_parser = positive_finite)]
    pub max_lever_m: f64,
    /// With --joint: also evaluate the refinement grid on the engine, every beam under every
    /// grid point (the check of the moments; the GPU's kind of work).
    #[arg(long, requires = "joint")]
    pub engine_grid: bool,
    /// Write the estimate as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also write the lines' partial statistics, for `mrualign merge`.
    #[arg(long)]
    pub partial: Option<PathBuf>,
    /// About how many beams a window of a long line holds: the bound on memory
    /// (some 300 bytes a beam).
    #[arg(long, default_value_t = 1 << 20)]
    pub window_beams: usize,
    /// Read every GSF line from its file for each pass instead of once into memory (the
    /// default for files over 256 MiB).
    #[arg(long)]
    pub stream: bool,
    #[command(flatten)]
    pub backend: BackendArgs,
}

/// How α is estimated: shared by `estimate` and `report`.
#[derive(Args, Debug)]
pub struct EstimateOptions {
    /// Lever arm to re-georeference with (default: what each line says its sonar applied).
    #[arg(long, value_parser = parse_lever, allow_hyphen_values = true)]
    pub lever: Option<[f64; 3]>,
    /// Candidates, degrees.
    #[arg(long, default_value = "-5:5:0.01", value_parser = parse_range, allow_hyphen_values = true)]
    pub alpha_range: [f64; 3],
    /// Wavelet for the trend (db1…db8).
    #[arg(long, default_value = "db4")]
    pub wavelet: String,
    /// Wavelet level (default: from eq. 11–12 and the attitude spectra).
    #[arg(long, value_parser = parse_level)]
    pub level: Option<usize>,
    /// Bootstrap replicates (10–100000).
    #[arg(long, default_value_t = 500, value_parser = parse_replicates)]
    pub bootstrap: usize,
    /// How each candidate is judged: ls (least squares) or robust (Huber regression by
    /// iteratively reweighted least squares: spikes and multipath do not drag α).
    #[arg(long, value_enum, default_value_t = Metric::Ls)]
    pub metric: Metric,
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Partial files (`estimate --partial`), in survey order.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Write the estimate as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// Lines (.csv), or folders of them: one survey (the same MRU mounting).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Folder for index.html, the figures, the grids and summary.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Correct with this α instead of estimating it.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "from", value_parser = parse_alpha_deg)]
    pub alpha_deg: Option<f64>,
    /// Correct with the α of an estimate written by `estimate --json`.
    #[arg(long, value_name = "ESTIMATE.json")]
    pub from: Option<PathBuf>,
    #[command(flatten)]
    pub options: EstimateOptions,
    /// Grid cell of the terrain, metres (default: from the sounding density).
    #[arg(long)]
    pub cell_m: Option<f64>,
    /// Speed over ground for lines without positions, m/s (along-track distance from ping times).
    #[arg(long, default_value_t = 4.0)]
    pub speed_m_s: f64,
    /// Elevation of the light, degrees (it comes from straight ahead along track).
    #[arg(long, default_value_t = 30.0)]
    pub sun_altitude_deg: f64,
    /// Vertical exaggeration of the hillshade.
    #[arg(long, default_value_t = 1.0)]
    pub z_factor: f64,
    #[command(flatten)]
    pub backend: BackendArgs,
}

#[derive(Args, Debug, Clone)]
pub struct BackendArgs {
    /// Engine: auto (the factorised engine for least squares; for the robust metric and the
    /// joint model's every-beam grid a GPU where there is one, else the CPU; a software
    /// adapter such as lavapipe only if WGPU_ADAPTER_NAME names it), cpu (the f64 reference,
    /// every beam under every candidate), moments (f64, factorised per ping: the fast path
    /// for least squares) or gpu (WGSL through wgpu, any adapter; WGPU_BACKEND and
    /// WGPU_ADAPTER_NAME choose it).
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
}

impl BackendArgs {
    /// The engine asked for (`engine::choice`); what `auto` chose is said on stderr, and
    /// `gpu` without an adapter is an error.
    pub fn choose(&self, per_beam: bool) -> Result<ChosenEngine> {
        let (chosen, said) = choice::choose(self.backend, per_beam).context("--backend gpu")?;
        if let Some(said) = said {
            eprintln!("mrualign: {said}");
        }
        Ok(chosen)
    }
}

#[derive(Args, Debug)]
pub struct CorrectArgs {
    /// Lines to correct (.csv, .gsf), or folders of them.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// The misalignment to remove, degrees (or from --from; for GSF rounded to the 0.01°
    /// that APPLIED_MRU_HEADING records).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_alpha_deg)]
    pub alpha_deg: Option<f64>,
    /// Roll scale s to remove: the vessel's roll is (1 + s) times the MRU's.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_roll_scale)]
    pub roll_scale: Option<f64>,
    /// Latency to remove: each ping takes the MRU's attitude of this many seconds later.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_latency_s)]
    pub latency_s: Option<f64>,
    /// Lever arm to re-georeference with (default: what the line says its sonar applied).
    #[arg(long, value_parser = parse_lever, allow_hyphen_values = true)]
    pub lever: Option<[f64; 3]>,
    /// Take the parameters from an `estimate --json` file (plain or --joint); where it groups
    /// the lines, each line's group gives its α. Flags given as well take precedence.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Output file for one line; a folder (created if need be) for several lines or a folder
    /// of them, which gets each line under its own file name.
    #[arg(long)]
    pub out: PathBuf,
    /// Correct a GSF file whose APPLIED_MRU_HEADING is already non-zero: the new α is applied
    /// on top and the file records the sum.
    #[arg(long)]
    pub force_reapply: bool,
    #[command(flatten)]
    pub backend: BackendArgs,
}

#[derive(Args, Debug)]
pub struct InjectArgs {
    /// The line to treat as truth (.gsf, .csv, .kmall or .all).
    pub file: PathBuf,
    /// The MRU's turn about z to inject, degrees.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_alpha_deg)]
    pub alpha_deg: f64,
    /// Lever arm MRU → transducer that the sonar of the new line applies (default: the line's).
    #[arg(long, value_parser = parse_lever, allow_hyphen_values = true)]
    pub lever: Option<[f64; 3]>,
    /// Output line (.gsf from a .gsf, .kmall or .all input, or .csv).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct DumpArgs {
    /// The GSF, .kmall or .all file.
    pub file: PathBuf,
    /// Where to write the JSON (default: standard output).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct DiffArgs {
    pub file_a: PathBuf,
    pub file_b: PathBuf,
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[arg(long, default_value_t = 8000)]
    pub pings: usize,
    #[arg(long, default_value_t = 126)]
    pub beams: usize,
    #[arg(long, default_value_t = 1001)]
    pub candidates: usize,
    /// Timed repetitions; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// The coverage benchmark instead (coverage.rs): do the 95% intervals hold the truth on
    /// simulated lines drawn over what surveys meet?
    #[arg(long)]
    pub coverage: bool,
    /// With --coverage: how many lines (default 200; 20 with --quick).
    #[arg(long)]
    pub lines: Option<usize>,
    /// With --coverage: short lines of few beams.
    #[arg(long)]
    pub quick: bool,
    /// With --coverage: the joint model too.
    #[arg(long)]
    pub joint: bool,
    /// The estimates instead: least squares, the joint model and the robust metric (as
    /// weighted moments) timed on the default simulated line (α 1.5°, roll scale 0.02, latency
    /// 0.05 s, seed 21); the exact per-candidate Huber fit on a per-beam engine and least
    /// squares on a line of 600 pings.
    #[arg(long, conflicts_with = "coverage")]
    pub estimates: bool,
    /// With --coverage: the draws' seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// With --coverage: only these draws (comma-separated indices), to look at one again.
    #[arg(long, value_delimiter = ',', requires = "coverage")]
    pub only: Vec<usize>,
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub backend: BackendArgs,
}

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Folder for the simulated, truth and corrected lines and the estimate.
    #[arg(long, default_value = "mrualign-demo")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true, value_parser = parse_alpha_deg)]
    pub alpha_deg: f64,
    #[arg(long, value_enum, default_value_t = Terrain::Sandwaves)]
    pub terrain: Terrain,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}
