//! The command line: argument types (clap) and what each subcommand does. `main.rs` only
//! parses and calls [`run`].

use crate::correct::{self, Correction};
use crate::engine::choice::{self, Backend, ChosenEngine};
use crate::engine::{cpu::CpuEngine, moments::MomentsEngine, Engine};
use crate::estimate::{self, Estimate, EstimateConfig, Metric};
use crate::io::{self, gsf};
use crate::pipeline;
use crate::report;
use crate::sim::{self, AttitudeSource, SimConfig, Terrain};
use crate::survey::Line;
use crate::wavelet::Wavelet;
use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Prints a line to stdout, returning the error (a closed pipe among them) instead of
/// panicking as `println!` does.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if !QUIET.load(std::sync::atomic::Ordering::Relaxed) {
            writeln!(std::io::stdout(), $($arg)*)?
        }
    }};
}

static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Keeps [`run`] from writing its results to standard output (they still go to the files
/// asked for; warnings still go to standard error): for callers that run commands in
/// process, as the test suite's fuzz harness runs thousands.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, std::sync::atomic::Ordering::Relaxed);
}

#[derive(Parser, Debug)]
#[command(
    name = "mrualign",
    version,
    about = "Find and remove the yaw misalignment of a multibeam's motion sensor (Yang et al. 2010)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Simulate a line recorded with a misaligned MRU (paper Fig. 3 defaults).
    Simulate(SimulateArgs),
    /// Estimate the misalignment α from one or more lines.
    Estimate(EstimateArgs),
    /// Re-georeference every beam of a line with α (and the lever arm).
    Correct(CorrectArgs),
    /// Turn a line's MRU by a known α: what the sonar would have recorded (a known answer).
    Inject(InjectArgs),
    /// The structure of a GSF file as JSON (as libgsf decodes it).
    Dump(DumpArgs),
    /// Depth differences of two versions of a line.
    Diff(DiffArgs),
    /// Beam-candidate evaluations per second of the engines.
    Bench(BenchArgs),
    /// Simulate, estimate, correct, and compare with the truth.
    Demo(DemoArgs),
    /// Write a report a hydrographer can look at: terrain, scatter plots, spectra, S-44.
    Report(ReportArgs),
    /// Combine partials written by `estimate --partial` into one estimate.
    Merge(MergeArgs),
}

/// Parses "a,b,c" into three numbers.
/// A finite number above zero.
fn positive_finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("{v} is not a finite number above zero"));
    }
    Ok(v)
}

fn parse_triplet(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> =
        s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|e| format!("`{s}`: {e}"))?;
    v.try_into().map_err(|_| format!("`{s}`: expected three numbers DX,DY,DZ"))
}

/// A lever arm "dx,dy,dz", metres: finite, each component within ±200 m (a ship's length).
fn parse_lever(s: &str) -> Result<[f64; 3], String> {
    let v = parse_triplet(s)?;
    if !v.iter().all(|x| x.is_finite() && x.abs() <= 200.0) {
        return Err(format!("`{s}`: each component must be a number within ±200 m"));
    }
    Ok(v)
}

/// A number within `[lo, hi]` (finite), for an option of that physical range.
fn bounded(s: &str, lo: f64, hi: f64, what: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !(v >= lo && v <= hi) {
        return Err(format!("{v}: {what} from {lo} to {hi}"));
    }
    Ok(v)
}

/// A misalignment to apply or inject: within the ±45° the candidates may span.
fn parse_alpha_deg(s: &str) -> Result<f64, String> {
    bounded(s, -45.0, 45.0, "a misalignment in degrees")
}

/// A roll scale error s (the vessel's roll is (1 + s) times the MRU's).
fn parse_roll_scale(s: &str) -> Result<f64, String> {
    bounded(s, -0.9, 10.0, "a roll scale")
}

/// A latency, seconds.
fn parse_latency_s(s: &str) -> Result<f64, String> {
    bounded(s, -10.0, 10.0, "a latency in seconds")
}

/// Parses "min:max:step" (degrees).
fn parse_range(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> =
        s.split(':').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|e| format!("`{s}`: {e}"))?;
    let r: [f64; 3] = v.try_into().map_err(|_| format!("`{s}`: expected MIN:MAX:STEP in degrees"))?;
    if !(r[2] > 0.0 && r[1] > r[0]) {
        return Err(format!("`{s}`: need MIN < MAX and STEP > 0"));
    }
    // A misalignment is a few degrees; a million candidates is already 64 MB a line.
    if !(r[0] >= -45.0 && r[1] <= 45.0) {
        return Err(format!("`{s}`: the candidates must lie within ±45°"));
    }
    if (r[1] - r[0]) / r[2] > 1e6 {
        return Err(format!("`{s}`: {:.0} candidates; at most 10⁶ (a larger STEP)", (r[1] - r[0]) / r[2]));
    }
    Ok(r)
}

/// A bootstrap's replicates: enough for a standard error, few enough to hold.
fn parse_replicates(s: &str) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|_| format!("`{s}` is not a whole number"))?;
    if !(10..=100_000).contains(&n) {
        return Err(format!("{n}: from 10 to 100000 replicates"));
    }
    Ok(n)
}

/// A wavelet level: 1 to 20 (a line of 2²⁰ pings and more).
fn parse_level(s: &str) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|_| format!("`{s}` is not a whole number"))?;
    if !(1..=20).contains(&n) {
        return Err(format!("{n}: a wavelet level from 1 to 20"));
    }
    Ok(n)
}

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Output line (.csv or .gsf).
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
    fn config(&self) -> Result<SimConfig> {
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
            if !(w >= 0.5 && w <= 100_000.0) {
                bail!("--bedform-wavelength-m {w}: must be a number from 0.5 to 100000");
            }
        }
        if !(self.ridge_width_m > 0.0 && self.ridge_width_m.is_finite()) || !self.ridge_offset_m.is_finite() {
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
    /// The line to treat as truth (.gsf or .csv).
    pub file: PathBuf,
    /// The MRU's turn about z to inject, degrees.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_alpha_deg)]
    pub alpha_deg: f64,
    /// Lever arm MRU → transducer that the sonar of the new line applies (default: the line's).
    #[arg(long, value_parser = parse_lever, allow_hyphen_values = true)]
    pub lever: Option<[f64; 3]>,
    /// Output line (.gsf from a .gsf input, or .csv).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct DumpArgs {
    /// The GSF file.
    pub file: PathBuf,
    /// Where to write the JSON (default: standard output).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

impl CorrectArgs {
    /// The correction of one input line: --from (its group's α where the estimate grouped
    /// the lines), then the flags.
    fn correction(&self, file: &Path) -> Result<Correction> {
        let mut c = Correction::default();
        let mut have_alpha = false;
        if let Some(path) = &self.from {
            let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
            let v: serde_json::Value =
                serde_json::from_str(&text).with_context(|| format!("{}: not an estimate JSON", path.display()))?;
            let num = |key: &str| v.get(key).and_then(|x| x.as_f64());
            refuse_unusable_estimate(&v, path)?;
            c.alpha_deg = num("alpha_deg").with_context(|| format!("{}: no `alpha_deg`", path.display()))?;
            have_alpha = true;
            c.roll_scale = num("roll_scale").unwrap_or(0.0);
            c.latency_s = num("latency_s").unwrap_or(0.0);
            if let Some(l) = v.get("lever_arm_m").and_then(|x| serde_json::from_value::<[f64; 3]>(x.clone()).ok()) {
                c.lever_arm_m = Some(l);
            }
            if let Some(a) = group_alpha(&v, file) {
                c.alpha_deg = a;
            }
        }
        if let Some(a) = self.alpha_deg {
            c.alpha_deg = a;
            have_alpha = true;
        }
        if !have_alpha {
            bail!("give --alpha-deg or --from ESTIMATE.json");
        }
        if let Some(s) = self.roll_scale {
            c.roll_scale = s;
        }
        if let Some(t) = self.latency_s {
            c.latency_s = t;
        }
        if self.lever.is_some() {
            c.lever_arm_m = self.lever;
        }
        Ok(c)
    }
}

/// An estimate `correct --from` must not apply: one that says the lines cannot tell α, a
/// joint fit that did not converge, or values beyond the bounds it was fitted within.
fn refuse_unusable_estimate(v: &serde_json::Value, path: &Path) -> Result<()> {
    let why = |key: &str| {
        v.get(key)
            .and_then(|w| w.as_array())
            .map(|w| w.iter().filter_map(|x| x.as_str()).collect::<Vec<_>>().join("; "))
            .unwrap_or_default()
    };
    if let Some(because) = v.get("not_converged_because").and_then(|x| x.as_str()) {
        bail!("{}: the fit did not converge ({because}): it is not an estimate to correct with", path.display());
    }
    if v.get("within_bounds").and_then(|x| x.as_bool()) == Some(false) {
        bail!("{}: the estimate's values lie beyond the bounds it was fitted within: not applied", path.display());
    }
    if v.get("identifiable").and_then(|x| x.as_bool()) == Some(false) {
        bail!(
            "{}: the estimate says these lines cannot tell α ({}); give --alpha-deg to apply a value of your own",
            path.display(),
            why("why")
        );
    }
    if v.get("converged").and_then(|x| x.as_bool()) == Some(false) {
        bail!("{}: the fit did not converge: it is not an estimate to correct with", path.display());
    }
    if !v.get("alpha_deg").and_then(|x| x.as_f64()).is_some_and(f64::is_finite) {
        bail!("{}: no finite `alpha_deg` (is it the output of estimate --json?)", path.display());
    }
    Ok(())
}

/// The α of the group an estimate put `file` in, where it grouped the lines.
fn group_alpha(estimate: &serde_json::Value, file: &Path) -> Option<f64> {
    let groups = estimate.get("groups")?.get("groups")?.as_array()?;
    let same = |name: &str| Path::new(name) == file || Path::new(name).file_name() == file.file_name();
    groups
        .iter()
        .find(|g| {
            g.get("lines").and_then(|l| l.as_array()).is_some_and(|l| l.iter().any(|n| n.as_str().is_some_and(same)))
        })
        .and_then(|g| g.get("alpha_deg")?.as_f64())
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

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(a) => simulate(&a),
        Command::Estimate(a) => estimate_cmd(&a),
        Command::Correct(a) => correct_cmd(&a),
        Command::Inject(a) => inject_cmd(&a),
        Command::Dump(a) => dump_cmd(&a),
        Command::Diff(a) => diff_cmd(&a),
        Command::Bench(a) => bench_cmd(&a),
        Command::Demo(a) => demo(&a),
        Command::Report(a) => report_cmd(&a),
        Command::Merge(a) => merge_cmd(&a),
    }
}

use crate::io::source::{self, Format};

fn format_or_bail(path: &Path) -> Result<Format> {
    Ok(source::format(path)?)
}

/// Prints a reader's findings on stderr.
fn warn_all(warnings: &[String]) {
    for w in warnings {
        eprintln!("mrualign: warning: {w}");
    }
}

/// A GSF file read as a line, its findings on stderr.
fn read_gsf_line(path: &Path) -> Result<(gsf::GsfFile, gsf::GsfLine)> {
    let (file, line, warnings) = source::read_gsf(path)?;
    warn_all(&warnings);
    Ok((file, line))
}

fn read_line(path: &Path) -> Result<Line> {
    let read = source::read_line(path)?;
    warn_all(&read.warnings);
    Ok(read.line)
}

/// Writes a line; as GSF, a new file holding it (`gsf::file_from_line`).
fn write_line(path: &Path, line: &Line) -> Result<()> {
    match format_or_bail(path)? {
        Format::Text => Ok(io::text::write_line(path, line)?),
        Format::Gsf => {
            let bytes = gsf::file_from_line(line, &path.display().to_string())?;
            io::write_atomic(path, &bytes).with_context(|| format!("{}: cannot write", path.display()))
        }
    }
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    io::write_atomic(path, bytes).with_context(|| format!("{}: cannot write", path.display()))
}

fn expand_inputs(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    Ok(source::expand(paths)?)
}

fn regular_file(path: &Path) -> Result<()> {
    Ok(source::regular_file(path)?)
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    io::write_atomic(path, text.as_bytes()).with_context(|| format!("{}: cannot write", path.display()))
}

/// A progress bar on stderr, hidden when stderr is not a terminal.
fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {pos}/{len} {elapsed}").unwrap().progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// [`progress_bar`] over bytes, with the throughput.
fn byte_progress_bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} [{bar:30}] {bytes}/{total_bytes} {binary_bytes_per_sec} {elapsed}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// A path as the file system will resolve it: canonical where it exists, else its folder's
/// canonical path joined with its name (an output not written yet).
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match (std::fs::canonicalize(parent), path.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => path.to_path_buf(),
    }
}

/// The one guard of every writer, before anything is read: no output may be an input (the
/// same file through links and relative paths), and no two outputs may be one file.
fn guard_outputs(inputs: &[&Path], outputs: &[(&str, &Path)]) -> Result<()> {
    let ins: Vec<PathBuf> = inputs.iter().map(|p| resolved(p)).collect();
    for (k, (what, out)) in outputs.iter().enumerate() {
        let o = resolved(out);
        if let Some(i) = ins.iter().position(|i| *i == o) {
            bail!("{}: {what} would replace the input {}; choose another path", out.display(), inputs[i].display());
        }
        if let Some((other, _)) = outputs[..k].iter().find(|(_, p)| resolved(p) == o) {
            bail!("{}: given as both {other} and {what}; one would be lost", out.display());
        }
    }
    Ok(())
}

fn simulate(a: &SimulateArgs) -> Result<()> {
    let mut outs = vec![("--out", a.out.as_path())];
    if let Some(t) = &a.truth {
        outs.push(("--truth", t.as_path()));
    }
    guard_outputs(&[], &outs)?;
    let s = sim::simulate(&a.config()?);
    write_line(&a.out, &s.recorded)?;
    if let Some(t) = &a.truth {
        write_line(t, &s.truth)?;
    }
    say!(
        "simulated {} pings × {} beams, α = {}°, lever arm {:?} m, terrain {:?}, seed {} → {}",
        a.pings,
        a.beams,
        a.alpha_deg,
        a.lever,
        a.terrain,
        a.seed,
        a.out.display()
    );
    Ok(())
}

fn estimate_config(a: &EstimateOptions) -> Result<EstimateConfig> {
    let wavelet =
        Wavelet::from_name(&a.wavelet).with_context(|| format!("unknown wavelet `{}` (db1…db8)", a.wavelet))?;
    Ok(EstimateConfig {
        alpha_min_deg: a.alpha_range[0],
        alpha_max_deg: a.alpha_range[1],
        alpha_step_deg: a.alpha_range[2],
        lever_arm_m: a.lever,
        wavelet,
        level: a.level,
        bootstrap_replicates: a.bootstrap,
        metric: a.metric,
        ..Default::default()
    })
}

fn run_estimate(lines: &[Line], cfg: &EstimateConfig, engine: &dyn Engine) -> Result<Estimate> {
    let pb = progress_bar(cfg.max_iterations as u64, "estimating");
    let progress = |what: &str, done: usize, _total: usize| {
        pb.set_message(what.to_string());
        pb.set_position(done as u64);
    };
    let e = estimate::estimate(lines, cfg, engine, &progress);
    pb.finish_and_clear();
    Ok(e?)
}

fn print_estimate(e: &Estimate) -> Result<()> {
    warn_all(&e.warnings);
    if e.alpha_deg.is_finite() {
        say!("α = {:.4}° ± {:.4}° (1σ: {}), z = {:.1}", e.alpha_deg, e.alpha_stderr_deg, stderr_source(e), e.alpha_z);
    }
    if !e.identifiable {
        say!("α cannot be told from these lines: {}.", e.why.join("; "));
    }
    say!(
        "misalignment {}; diagnosis: {}",
        if e.misalignment_significant { "significant" } else { "not significant" },
        e.diagnosis.as_str()
    );
    let per = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.1} s"));
    say!(
        "periods: residual {}, roll {}, pitch {}",
        per(e.residual_period_s),
        per(e.roll_period_s),
        per(e.pitch_period_s)
    );
    if !e.alpha_deg.is_finite() {
        say!(
            "slope on tanθ·sin p′: {:.5}; on tanθ·sin r′: {:.5}; residual RMS {:.3}% of depth (no α, so no after)",
            e.slope_pitch_before,
            e.slope_roll_before,
            e.residual_rms_before_pct
        );
    } else {
        say!(
            "slope on tanθ·sin p′: {:.5} → {:.5}; on tanθ·sin r′: {:.5} → {:.5}; residual RMS {:.3}% → {:.3}% of depth",
            e.slope_pitch_before,
            e.slope_pitch_after,
            e.slope_roll_before,
            e.slope_roll_after,
            e.residual_rms_before_pct,
            e.residual_rms_after_pct
        );
    }
    say!(
        "{} beams of {} pings, {} candidates, wavelet {} level {}, {} iterations, {} in {:.2} s",
        e.beams_used,
        e.pings,
        e.candidates,
        e.wavelet,
        e.wavelet_levels,
        e.iterations,
        e.backend,
        e.elapsed_s
    );
    if e.lines.len() > 1 {
        for l in &e.lines {
            let f = |x: Option<f64>| x.map_or("–".into(), |v| format!("{v:.4}"));
            let tell = if l.identifiability.identifiable {
                String::new()
            } else {
                format!(" (cannot tell: {})", l.identifiability.sentence())
            };
            say!("  {}: α = {}° ± {}°{tell}", l.file, f(l.alpha_deg), f(l.alpha_stderr_deg));
        }
        if let Some(b) = &e.between_lines {
            say!(
                "lines' agreement: χ² = {:.2} on {} degrees of freedom (p = {:.3}), Birge ratio {:.2}{}",
                b.chi2,
                b.dof,
                b.p_value,
                b.birge_ratio,
                if b.birge_ratio > 1.0 { ": the pooled error is scaled by it" } else { "" }
            );
        }
    }
    Ok(())
}

/// Which of the error estimates set the standard error.
fn stderr_source(e: &Estimate) -> &'static str {
    let boot = e.alpha_stderr_bootstrap_deg.unwrap_or(0.0);
    let seg = e.alpha_stderr_segments_deg.unwrap_or(0.0);
    let scaled = e.between_lines.as_ref().is_some_and(|b| b.birge_ratio > 1.0);
    match (seg > boot, scaled) {
        (false, false) => "block bootstrap",
        (true, false) => "segments' jackknife",
        (false, true) => "block bootstrap × Birge ratio",
        (true, true) => "segments' jackknife × Birge ratio",
    }
}

fn print_joint(e: &crate::joint::JointEstimate) -> Result<()> {
    warn_all(&e.warnings);
    if let Some(f) = &e.fallback {
        say!("{f}.");
    }
    if !e.converged {
        say!(
            "the fit did not converge ({}): these values are not an estimate, and `correct --from` refuses them",
            e.not_converged_because.as_deref().unwrap_or("")
        );
    }
    say!("{:<12} {:>12} {:>12} {:>8} {:>10}  present", "parameter", "value", "stderr", "z", "effect %");
    for p in &e.parameters {
        let held = p.why.first().is_some_and(|w| w.starts_with("not estimated"));
        let present = if p.present {
            "yes".to_string()
        } else if held {
            "no: held at 0".to_string()
        } else if !p.identifiable {
            format!("no: cannot tell ({})", p.why.join("; "))
        } else {
            "no".to_string()
        };
        say!(
            "{:<12} {:>12.5} {:>12.5} {:>8.1} {:>10.4}  {present}",
            p.name,
            p.value,
            p.stderr,
            p.z,
            p.effect_pct_depth
        );
    }
    if e.converged {
        say!("lever arm to apply: {:.3}, {:.3}, {:.3} m", e.lever_arm_m[0], e.lever_arm_m[1], e.lever_arm_m[2]);
    }
    say!("{:<24} {:>10} {:>8} {:>10} {:>8}", "signature slope", "before", "t", "after", "t");
    for s in &e.slopes {
        say!("{:<24} {:>10.5} {:>8.1} {:>10.5} {:>8.1}", s.regressor, s.before, s.before_t, s.after, s.after_t);
    }
    let present = if e.present.is_empty() { "none".to_string() } else { e.present.join(", ") };
    say!("present: {present}; spectral diagnosis: {}", e.diagnosis.as_str());
    if let Some(g) = &e.grid {
        say!(
            "refinement grid {n}×{n}×{n}: minimum at α {:.4}°, s {:.5}, τ {:.5} s ({:.2} steps from the solution)",
            g.minimum[0],
            g.minimum[1],
            g.minimum[2],
            g.distance_steps,
            n = g.points_per_axis
        );
        say!(
            "  on {}: least variance at α {:.4}°, s {:.5}, τ {:.5} s ({:.2} standard errors from the solution)",
            g.engine,
            g.engine_minimum[0],
            g.engine_minimum[1],
            g.engine_minimum[2],
            g.engine_distance_stderr
        );
    }
    say!(
        "residual RMS {:.3}% → {:.3}% of depth; {} iterations, {} beams, {} in {:.2} s",
        e.residual_rms_before_pct,
        e.residual_rms_after_pct,
        e.iterations,
        e.beams_used,
        e.backend,
        e.elapsed_s
    );
    Ok(())
}

fn estimate_cmd(a: &EstimateArgs) -> Result<()> {
    {
        let inputs = expand_inputs(&a.files)?;
        let mut outs: Vec<(&str, &Path)> = Vec::new();
        if let Some(j) = &a.json {
            outs.push(("--json", j));
        }
        if let Some(p) = &a.partial {
            outs.push(("--partial", p));
        }
        guard_outputs(&inputs.iter().map(|f| f.as_path()).collect::<Vec<_>>(), &outs)?;
    }
    let cfg = EstimateConfig { window_beams: a.window_beams, ..estimate_config(&a.options)? };
    let chosen = a.backend.choose(a.joint || cfg.metric == Metric::Robust)?;
    let model = if a.joint { pipeline::Model::Joint(joint_config(a, cfg)?) } else { pipeline::Model::Alpha(cfg) };
    let survey = pipeline::SurveyConfig { model, stream: a.stream, partial: a.partial.clone() };
    let watch = BarWatch::new();
    let e = pipeline::estimate_survey(&a.files, &survey, chosen.engine(), &watch);
    watch.bar.finish_and_clear();
    match e? {
        pipeline::SurveyEstimate::Alpha(e) => report_estimate(&e, a.json.as_deref()),
        pipeline::SurveyEstimate::Joint(e) => {
            if let Some(j) = &a.json {
                write_json(j, &e)?;
            }
            print_joint(&e)
        }
        pipeline::SurveyEstimate::JointCannotTell { why } => {
            // An answer: written as such, exit 0; `correct --from` refuses it.
            if let Some(j) = &a.json {
                write_json(
                    j,
                    &serde_json::json!({ "identifiable": false, "converged": false, "why": why, "present": [] }),
                )?;
            }
            say!("the joint model cannot be fitted to these lines: {}.", why.join("; "));
            Ok(())
        }
    }
}

/// The joint model's settings from the command line.
fn joint_config(a: &EstimateArgs, estimate: EstimateConfig) -> Result<crate::joint::JointConfig> {
    let mut free = [false; crate::mounting::PARAMS];
    for name in &a.free {
        let k = crate::mounting::NAMES.iter().position(|n| n == name).with_context(|| {
            format!("--free: unknown parameter `{name}` (one of {})", crate::mounting::NAMES.join(", "))
        })?;
        free[k] = true;
    }
    let bounds = crate::joint::fit::Bounds {
        alpha_deg: a.max_alpha_deg,
        roll_scale: a.max_roll_scale,
        latency_s: a.max_latency_s,
        lever_m: a.max_lever_m,
    };
    Ok(crate::joint::JointConfig { estimate, free, bounds, ..Default::default() })
}

/// A survey's progress on a bar (hidden when stderr is not a terminal), its warnings on
/// stderr.
struct BarWatch {
    bar: ProgressBar,
}

impl BarWatch {
    fn new() -> BarWatch {
        BarWatch { bar: progress_bar(0, "estimating") }
    }
}

impl pipeline::Watch for BarWatch {
    fn progress(&self, what: &str, done: usize, total: usize) {
        self.bar.set_length(total as u64);
        self.bar.set_message(what.to_string());
        self.bar.set_position(done as u64);
    }

    fn warn(&self, message: &str) {
        self.bar.suspend(|| eprintln!("mrualign: warning: {message}"));
    }
}

/// The JSON first (a closed stdout must not lose it), then the terminal.
fn report_estimate(e: &Estimate, json: Option<&Path>) -> Result<()> {
    if let Some(j) = json {
        write_json(j, e)?;
    }
    print_estimate(e)
}

fn merge_cmd(a: &MergeArgs) -> Result<()> {
    if let Some(j) = &a.json {
        guard_outputs(&a.files.iter().map(|f| f.as_path()).collect::<Vec<_>>(), &[("--json", j)])?;
    }
    let start = std::time::Instant::now();
    let files = a
        .files
        .iter()
        .map(|f| regular_file(f).and_then(|()| Ok(crate::partial::read(f)?)))
        .collect::<Result<Vec<_>>>()?;
    let names: Vec<String> = a.files.iter().map(|f| f.display().to_string()).collect();
    let (cfg, lines) = crate::partial::gather(&files, &names)?;
    let e =
        estimate::combine(&lines, &cfg, "merge of partials", start).with_context(|| pipeline::these_lines(&a.files))?;
    report_estimate(&e, a.json.as_deref())
}

fn correct_cmd(a: &CorrectArgs) -> Result<()> {
    let inputs = expand_inputs(&a.files)?;
    let to_folder = a.files.len() > 1 || a.files.iter().any(|p| p.is_dir()) || a.out.is_dir();
    let outputs: Vec<PathBuf> = inputs
        .iter()
        .map(|input| match (to_folder, input.file_name()) {
            (true, Some(name)) => a.out.join(name),
            _ => a.out.clone(),
        })
        .collect();
    // Before anything is read: no output is an input, and no two inputs land on one output.
    let names: Vec<String> = inputs.iter().map(|i| format!("the output of {}", i.display())).collect();
    let outs: Vec<(&str, &Path)> = names.iter().map(|n| n.as_str()).zip(outputs.iter().map(|o| o.as_path())).collect();
    guard_outputs(&inputs.iter().map(|f| f.as_path()).collect::<Vec<_>>(), &outs)?;
    if to_folder {
        std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    }
    for (input, out) in inputs.iter().zip(&outputs) {
        let c = a.correction(input)?;
        correct_one(input, out, &c, a.force_reapply)?;
    }
    Ok(())
}

/// Corrects one line. A GSF input is corrected in its own file (only the beam arrays and
/// APPLIED_MRU_HEADING change): streamed into a GSF output (`gsf::correct_file`, memory
/// bounded whatever the file's size), in memory for a .csv output, which holds the line.
fn correct_one(input: &Path, out: &Path, c: &Correction, force_reapply: bool) -> Result<()> {
    let (in_fmt, out_fmt) = (format_or_bail(input)?, format_or_bail(out)?);
    let gsf_note = |applied: f64, total: f64| {
        format!("α = {applied:+.2}° (rounded to the 0.01° of APPLIED_MRU_HEADING, which now says {total:+.2}°)")
    };
    let (valid_beams, pings, note) = if (in_fmt, out_fmt) == (Format::Gsf, Format::Gsf) {
        let size = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
        let pb = byte_progress_bar(size, "correcting");
        let r = gsf::correct_file(input, out, c, force_reapply, &|done, total| {
            pb.set_length(total);
            pb.set_position(done);
        });
        pb.finish_and_clear();
        let r = r?;
        warn_all(&r.reader_warnings);
        warn_all(&r.warnings);
        (r.valid_beams, r.pings, gsf_note(r.alpha_applied_deg, r.alpha_total_deg))
    } else if in_fmt == Format::Gsf {
        let (file, _) = read_gsf_line(input)?;
        let r = gsf::correct(&file, c, force_reapply)?;
        // The text output carries what was applied, so that the guard holds through it.
        let line = Line { applied_alpha_deg: r.alpha_total_deg, ..r.line };
        write_line(out, &line)?;
        let r = gsf::CorrectedFile { line, ..r };
        (r.line.valid_beam_count(), r.line.ping_count(), gsf_note(r.alpha_applied_deg, r.alpha_total_deg))
    } else {
        let line = read_line(input)?;
        if line.applied_alpha_deg != 0.0 && !force_reapply {
            bail!(
                "{}: applied_mru_heading_deg {}: an MRU heading offset has already been applied to this line's beams; \
                 applying {}° as well needs --force-reapply (the line then records the sum)",
                input.display(),
                line.applied_alpha_deg,
                c.alpha_deg
            );
        }
        let applied = line.applied_alpha_deg + c.alpha_deg;
        let fixed = correct::correct_line(&line, c).with_context(|| input.display().to_string())?;
        let fixed = Line { applied_alpha_deg: applied, ..fixed };
        write_line(out, &fixed)?;
        (fixed.valid_beam_count(), fixed.ping_count(), format!("α = {}°", c.alpha_deg))
    };
    let note = if c.roll_scale != 0.0 || c.latency_s != 0.0 {
        format!("{note}, roll scale {}, latency {} s", c.roll_scale, c.latency_s)
    } else {
        note
    };
    say!("corrected {valid_beams} beams of {pings} pings of {} with {note} → {}", input.display(), out.display());
    Ok(())
}

/// Reads the lines of files and folders, each named by its path.
fn read_lines(paths: &[PathBuf]) -> Result<Vec<Line>> {
    let watch = BarWatch::new();
    let lines = pipeline::read_lines(paths, &watch);
    watch.bar.finish_and_clear();
    Ok(lines?)
}

/// The α (and standard error) of an estimate written by `estimate --json`, and the lever arm
/// it used.
fn read_estimate_json(path: &Path) -> Result<(f64, Option<f64>, Option<[f64; 3]>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let alpha = v
        .get("alpha_deg")
        .and_then(|x| x.as_f64())
        .with_context(|| format!("{}: no number `alpha_deg` (is it the output of estimate --json?)", path.display()))?;
    let se = v.get("alpha_stderr_deg").and_then(|x| x.as_f64()).filter(|x| x.is_finite());
    let lever = v.get("lever_arm_m").and_then(|x| serde_json::from_value::<[f64; 3]>(x.clone()).ok());
    Ok((alpha, se, lever))
}

fn report_cmd(a: &ReportArgs) -> Result<()> {
    let mut est = estimate_config(&a.options)?;
    let alpha = match (&a.alpha_deg, &a.from) {
        (Some(alpha_deg), _) => report::AlphaChoice::Given { alpha_deg: *alpha_deg },
        (None, Some(path)) => {
            let (alpha_deg, alpha_stderr_deg, lever) = read_estimate_json(path)?;
            est.lever_arm_m = est.lever_arm_m.or(lever);
            report::AlphaChoice::FromFile { path: path.display().to_string(), alpha_deg, alpha_stderr_deg }
        }
        (None, None) => report::AlphaChoice::Estimate,
    };
    if let Some(c) = a.cell_m {
        if !(c > 0.0) {
            bail!("--cell-m must be positive");
        }
    }
    let cfg = report::ReportConfig {
        alpha,
        estimate: est,
        cell_m: a.cell_m,
        speed_m_s: a.speed_m_s,
        sun_altitude_deg: a.sun_altitude_deg,
        z_factor: a.z_factor,
        ..Default::default()
    };
    let chosen = a.backend.choose(a.options.metric == Metric::Robust)?;
    let engine = chosen.engine();
    let lines = read_lines(&a.files)?;
    let pb = progress_bar((report::BUILD_STEPS + report::WRITE_STEPS) as u64, "report");
    // Steps last seconds: keep the spinner turning between them.
    pb.enable_steady_tick(std::time::Duration::from_millis(150));
    let build_progress = |what: &str, done: usize, _total: usize| {
        pb.set_message(what.to_string());
        pb.set_position(done as u64);
    };
    let built = report::build(&lines, &cfg, engine, &build_progress);
    let written = built.and_then(|mut r| {
        let write_progress = |what: &str, done: usize, _total: usize| {
            pb.set_message(what.to_string());
            pb.set_position((report::BUILD_STEPS + done) as u64);
        };
        report::write(&mut r, &a.out, &write_progress).map(|w| (r, w))
    });
    pb.finish_and_clear();
    let (r, written) = written?;
    let s = &r.summary;
    match s.alpha_stderr_deg {
        Some(se) => say!(
            "α = {:.4}° ± {:.4}° ({}); diagnosis: {}",
            s.alpha_deg,
            se,
            s.alpha_source,
            s.diagnosis_before.as_str()
        ),
        None => say!("α = {:.4}° ({}); diagnosis: {}", s.alpha_deg, s.alpha_source, s.diagnosis_before.as_str()),
    }
    if let Some(st) = &s.stripes {
        say!(
            "stripes: hillshade power at the pitch wavenumber {:.3} → {:.3} ({:.1}× less)",
            st.power_before,
            st.power_after,
            st.ratio
        );
    }
    if !s.lines_without_positions.is_empty() {
        say!("lines without positions: {}", s.lines_without_positions.join(", "));
    }
    say!("{} files in {}; open {}", written.len(), a.out.display(), a.out.join("index.html").display());
    Ok(())
}

fn inject_cmd(a: &InjectArgs) -> Result<()> {
    guard_outputs(&[&a.file], &[("--out", &a.out)])?;
    let (in_fmt, out_fmt) = (format_or_bail(&a.file)?, format_or_bail(&a.out)?);
    let line = if in_fmt == Format::Gsf {
        let (file, _) = read_gsf_line(&a.file)?;
        let (bytes, line) = gsf::inject(&file, a.alpha_deg, a.lever)?;
        if out_fmt == Format::Gsf {
            write_bytes(&a.out, &bytes)?;
        } else {
            write_line(&a.out, &line)?;
        }
        line
    } else {
        if out_fmt == Format::Gsf {
            bail!("{}: a GSF output needs a GSF input (simulate writes new GSF lines)", a.out.display());
        }
        let line = read_line(&a.file)?;
        let turned = sim::inject_line(&line, a.alpha_deg, a.lever).with_context(|| a.file.display().to_string())?;
        write_line(&a.out, &turned)?;
        turned
    };
    say!(
        "injected α = {}° into {} beams of {} pings of {} (lever arm {:?} m) → {}",
        a.alpha_deg,
        line.valid_beam_count(),
        line.ping_count(),
        a.file.display(),
        line.lever_arm_m,
        a.out.display()
    );
    Ok(())
}

fn dump_cmd(a: &DumpArgs) -> Result<()> {
    regular_file(&a.file)?;
    if let Some(j) = &a.json {
        guard_outputs(&[&a.file], &[("--json", j)])?;
    }
    let file = gsf::read(&a.file)?;
    warn_all(&file.warnings);
    let value = gsf::dump_json(&file);
    match &a.json {
        Some(path) => write_json(path, &value),
        None => {
            use std::io::Write as _;
            let mut out = std::io::stdout().lock();
            serde_json::to_writer(&mut out, &value)?;
            writeln!(out)?;
            Ok(())
        }
    }
}

fn diff_cmd(a: &DiffArgs) -> Result<()> {
    if let Some(j) = &a.json {
        guard_outputs(&[&a.file_a, &a.file_b], &[("--json", j)])?;
    }
    let (x, y) = (read_line(&a.file_a)?, read_line(&a.file_b)?);
    let d = correct::diff_lines(&x, &y).with_context(|| format!("{} vs {}", a.file_a.display(), a.file_b.display()))?;
    say!(
        "{} beams compared: RMS {:.4} m, max {:.4} m, RMS {:.4}% of depth",
        d.beams_compared,
        d.rms_m,
        d.max_abs_m,
        d.rms_pct_depth
    );
    if let Some(j) = &a.json {
        write_json(j, &d)?;
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct BenchRow {
    backend: String,
    beam_candidate_evals_per_s: f64,
    pings: usize,
    beams: usize,
    candidates: usize,
    /// Median time of one sweep (for the GPU: with beams and deltas on the device).
    seconds: f64,
    /// GPU only: putting the beams on the device, and computing (f64) and putting the
    /// candidates' coefficient differences there.
    upload_beams_s: Option<f64>,
    upload_candidates_s: Option<f64>,
}

/// The median of `repeat` timings of `f`.
/// `bench --estimates`: the three estimates a careful user runs, timed in one run (the
/// median of `--repeat`), each with the ratio to least squares on the same line.
fn bench_estimates(a: &BenchArgs) -> Result<()> {
    let sim = |pings: usize| {
        crate::sim::simulate(&crate::sim::SimConfig {
            alpha_deg: 1.5,
            roll_scale: 0.02,
            latency_s: 0.05,
            pings,
            seed: 21,
            ..Default::default()
        })
        .recorded
    };
    let long = [sim(2400)];
    let short = [sim(600)];
    let moments = crate::engine::moments::MomentsEngine::default();
    let chosen = a.backend.choose(true)?;
    let ls = EstimateConfig::default();
    let robust = EstimateConfig { metric: Metric::Robust, ..EstimateConfig::default() };
    let quiet = |_: &str, _: usize, _: usize| {};
    let t_ls = median_time(a.repeat, || Ok(estimate::estimate(&long, &ls, &moments, &quiet)?))?;
    let jcfg = crate::joint::JointConfig::default();
    let t_joint = median_time(a.repeat, || Ok(crate::joint::estimate_joint(&long, &jcfg, chosen.engine(), &quiet)?))?;
    let t_robust = median_time(a.repeat, || Ok(estimate::estimate(&long, &robust, &moments, &quiet)?))?;
    let t_ls_short = median_time(a.repeat, || Ok(estimate::estimate(&short, &ls, &moments, &quiet)?))?;
    // The exact per-candidate Huber fit: every beam under every candidate, on a per-beam engine.
    let per_beam: &dyn crate::engine::Engine = match &chosen {
        ChosenEngine::Moments(_) => &crate::engine::cpu::CpuEngine,
        other => other.engine(),
    };
    let t_exact = median_time(a.repeat, || Ok(estimate::estimate(&short, &robust, per_beam, &quiet)?))?;
    let beams = |l: &[Line]| l.iter().map(|l| l.beams.depth_m.len()).sum::<usize>();
    say!("least squares, {} pings ({} beams): {t_ls:.3} s", long[0].ping_count(), beams(&long));
    say!("joint model, same line, {}: {t_joint:.3} s ({:.1}× least squares)", chosen.engine().name(), t_joint / t_ls);
    say!("robust metric as weighted moments, same line: {t_robust:.3} s ({:.1}× least squares)", t_robust / t_ls);
    say!("least squares, {} pings: {t_ls_short:.3} s", short[0].ping_count());
    say!(
        "robust metric, exact per-candidate Huber fit on {}, same 600 pings: {t_exact:.3} s ({:.0}× least squares)",
        per_beam.name(),
        t_exact / t_ls_short
    );
    if let Some(j) = &a.json {
        write_json(
            j,
            &serde_json::json!({
                "least_squares_s": t_ls, "joint_s": t_joint, "joint_ratio": t_joint / t_ls,
                "robust_s": t_robust, "robust_ratio": t_robust / t_ls,
                "least_squares_600_pings_s": t_ls_short, "robust_exact_600_pings_s": t_exact,
                "robust_exact_ratio": t_exact / t_ls_short, "per_beam_engine": per_beam.name(),
                "engine": chosen.engine().name(),
                "pings": long[0].ping_count(), "repeat": a.repeat,
            }),
        )?;
    }
    Ok(())
}

fn median_time<T>(repeat: usize, mut f: impl FnMut() -> Result<T>) -> Result<f64> {
    let pb = progress_bar(repeat as u64, "benchmarking");
    let mut times = Vec::new();
    for _ in 0..repeat.max(1) {
        let t = std::time::Instant::now();
        std::hint::black_box(f()?);
        times.push(t.elapsed().as_secs_f64());
        pb.inc(1);
    }
    pb.finish_and_clear();
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

fn coverage_cmd(a: &BenchArgs) -> Result<()> {
    // The recorded motion of a real line, where the shared data are at hand.
    let replay = ["../shared/data/EM302_0059.gsf", "shared/data/EM302_0059.gsf"]
        .iter()
        .map(Path::new)
        .find(|p| p.is_file())
        .and_then(|p| gsf::read(p).ok())
        .and_then(|f| gsf::attitude_series(&f).ok());
    let lines = a.lines.unwrap_or(if a.quick { 20 } else { 200 });
    if lines == 0 || lines > 100_000 {
        bail!("--lines {lines}: from 1 to 100000");
    }
    let cfg = crate::coverage::CoverageConfig {
        lines,
        seed: a.seed,
        quick: a.quick,
        joint: a.joint,
        replay,
        ..Default::default()
    };
    let pb = progress_bar(lines as u64, "coverage");
    let report = crate::coverage::run(&cfg, &MomentsEngine, &|_| pb.inc(1));
    pb.finish_and_clear();
    if let Some(j) = &a.json {
        write_json(j, &report)?;
    }
    say!(
        "{:<18} {:<12} {:>6} {:>8} {:>10} {:>10} {:>12} {:>12}",
        "estimate",
        "parameter",
        "lines",
        "ident.",
        "in 95%",
        "RMS z",
        "median |e|",
        "worst |e|"
    );
    for s in &report.summary {
        say!(
            "{:<18} {:<12} {:>6} {:>8} {:>9.1}% {:>10.3} {:>12.5} {:>12.5}",
            s.estimate,
            s.parameter,
            s.lines,
            s.identifiable,
            100.0 * s.coverage_95,
            s.rms_error_over_stderr,
            s.median_abs_error,
            s.worst_abs_error
        );
    }
    let failed = report.lines.iter().filter(|l| l.error.is_some()).count();
    say!("{} lines in {:.1} s (seed {}); {failed} estimates failed", report.lines.len(), report.elapsed_s, report.seed);
    Ok(())
}

fn bench_cmd(a: &BenchArgs) -> Result<()> {
    if a.coverage {
        return coverage_cmd(a);
    }
    if a.estimates {
        return bench_estimates(a);
    }
    let chosen = a.backend.choose(true)?;
    let input = crate::bench::synthetic_input(a.pings, a.beams);
    let alphas: Vec<f64> =
        (0..a.candidates).map(|i| (-5.0 + 10.0 * i as f64 / (a.candidates.max(2) - 1) as f64).to_radians()).collect();
    let (secs, uploads) = match &chosen {
        ChosenEngine::Cpu(e) => (median_time(a.repeat, || Ok(e.sweep(&input, &alphas, usize::MAX)?))?, None),
        ChosenEngine::Moments(e) => (median_time(a.repeat, || Ok(e.sweep(&input, &alphas, usize::MAX)?))?, None),
        ChosenEngine::Gpu(g) => {
            let t = std::time::Instant::now();
            let resident = g.upload(&input)?;
            let t_beams = t.elapsed().as_secs_f64();
            let t = std::time::Instant::now();
            let cands = g.upload_candidates(&resident, &input, &alphas)?;
            let t_cands = t.elapsed().as_secs_f64();
            let secs = median_time(a.repeat, || Ok(g.sweep_resident(&resident, &cands, usize::MAX)?))?;
            (secs, Some((t_beams, t_cands)))
        }
    };
    let engine = chosen.engine();
    let beams = input.beam_count();
    let evals = (beams * a.candidates) as f64 / secs;
    say!(
        "{}: {:.4e} beam-candidate evaluations/s ({}×{} beams, {} candidates, {:.3} s, median of {})",
        engine.name(),
        evals,
        a.pings,
        a.beams,
        a.candidates,
        secs,
        a.repeat.max(1)
    );
    if let Some((b, c)) = uploads {
        say!("  upload: beams {b:.3} s, candidates' coefficient differences {c:.3} s (f64 on the host, then f32 to the device)");
    }
    if let Some(j) = &a.json {
        write_json(
            j,
            &vec![BenchRow {
                backend: engine.name(),
                beam_candidate_evals_per_s: evals,
                pings: a.pings,
                beams: a.beams,
                candidates: a.candidates,
                seconds: secs,
                upload_beams_s: uploads.map(|u| u.0),
                upload_candidates_s: uploads.map(|u| u.1),
            }],
        )?;
    }
    Ok(())
}

fn demo(a: &DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let cfg = SimConfig { alpha_deg: a.alpha_deg, terrain: a.terrain, seed: a.seed, ..Default::default() };
    say!(
        "simulating {} pings × {} beams, {} m deep, α = {}°, lever arm {:?} m, terrain {:?} …",
        cfg.pings,
        cfg.beams,
        cfg.depth_m,
        cfg.alpha_deg,
        cfg.lever_arm_m,
        cfg.terrain
    );
    let s = sim::simulate(&cfg);
    let (rec_path, truth_path, fixed_path) =
        (a.out.join("recorded.csv"), a.out.join("truth.csv"), a.out.join("corrected.csv"));
    write_line(&rec_path, &s.recorded)?;
    write_line(&truth_path, &s.truth)?;
    let est_cfg = EstimateConfig::default();
    let e = run_estimate(std::slice::from_ref(&s.recorded), &est_cfg, &CpuEngine)?;
    print_estimate(&e)?;
    write_json(&a.out.join("estimate.json"), &e)?;
    let fixed = correct::correct_line(&s.recorded, &Correction::alpha(e.alpha_deg))?;
    write_line(&fixed_path, &fixed)?;
    let before = correct::diff_lines(&s.recorded, &s.truth)?;
    let after = correct::diff_lines(&fixed, &s.truth)?;
    say!(
        "against the truth: RMS depth error {:.4} m ({:.3}% of depth) before, {:.4} m ({:.3}%) after: {:.1}% lower",
        before.rms_m,
        before.rms_pct_depth,
        after.rms_m,
        after.rms_pct_depth,
        100.0 * (1.0 - after.rms_m / before.rms_m)
    );
    say!(
        "true α {}°, estimated {:.4}° (error {:+.4}°); files in {}",
        a.alpha_deg,
        e.alpha_deg,
        e.alpha_deg - a.alpha_deg,
        a.out.display()
    );
    Ok(())
}
