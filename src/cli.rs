//! The command line: argument types (clap) and what each subcommand does. `main.rs` only
//! parses and calls [`run`].

use crate::correct::{self, Correction};
use crate::engine::{cpu::CpuEngine, gpu::GpuEngine, Engine};
use crate::estimate::{self, Estimate, EstimateConfig, Metric};
use crate::io;
use crate::sim::{self, SimConfig, Terrain};
use crate::survey::Line;
use crate::wavelet::Wavelet;
use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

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
    /// Depth differences of two versions of a line.
    Diff(DiffArgs),
    /// Beam-candidate evaluations per second of the engines.
    Bench(BenchArgs),
    /// Simulate, estimate, correct, and compare with the truth.
    Demo(DemoArgs),
}

/// Parses "a,b,c" into three numbers.
fn parse_triplet(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> =
        s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|e| format!("`{s}`: {e}"))?;
    v.try_into().map_err(|_| format!("`{s}`: expected three numbers DX,DY,DZ"))
}

/// Parses "min:max:step" (degrees).
fn parse_range(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> =
        s.split(':').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|e| format!("`{s}`: {e}"))?;
    let r: [f64; 3] = v.try_into().map_err(|_| format!("`{s}`: expected MIN:MAX:STEP in degrees"))?;
    if !(r[2] > 0.0 && r[1] > r[0]) {
        return Err(format!("`{s}`: need MIN < MAX and STEP > 0"));
    }
    Ok(r)
}

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Output line (.csv).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the same line without the misalignment.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub alpha_deg: f64,
    /// Lever arm MRU → transducer, x forward, y starboard, z down (m).
    #[arg(long, default_value = "6,-3,4", value_parser = parse_triplet, allow_hyphen_values = true)]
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
}

impl SimulateArgs {
    fn config(&self) -> SimConfig {
        SimConfig {
            alpha_deg: self.alpha_deg,
            lever_arm_m: self.lever,
            pings: self.pings,
            beams: self.beams,
            depth_m: self.depth,
            terrain: self.terrain,
            seed: self.seed,
            ..Default::default()
        }
    }
}

#[derive(Args, Debug)]
pub struct EstimateArgs {
    /// Lines (.csv), or folders of them.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Lever arm to re-georeference with (default: what each line says its sonar applied).
    #[arg(long, value_parser = parse_triplet, allow_hyphen_values = true)]
    pub lever: Option<[f64; 3]>,
    /// Candidates, degrees.
    #[arg(long, default_value = "-5:5:0.01", value_parser = parse_range, allow_hyphen_values = true)]
    pub alpha_range: [f64; 3],
    /// Wavelet for the trend (db1…db8).
    #[arg(long, default_value = "db4")]
    pub wavelet: String,
    /// Wavelet level (default: from eq. 11–12 and the attitude spectra).
    #[arg(long)]
    pub level: Option<usize>,
    #[arg(long, default_value_t = 500)]
    pub bootstrap: usize,
    /// Write the estimate as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// How each candidate is judged: ls (least squares) or robust (Huber regression by
    /// iteratively reweighted least squares: spikes and multipath do not drag α).
    #[arg(long, value_enum, default_value_t = Metric::Ls)]
    pub metric: Metric,
    #[command(flatten)]
    pub backend: BackendArgs,
}

#[derive(Args, Debug, Clone)]
pub struct BackendArgs {
    /// Engine: auto (a GPU where there is one, else the CPU; a software adapter such as
    /// lavapipe only if WGPU_ADAPTER_NAME names it), cpu (the f64 reference) or gpu (WGSL
    /// through wgpu, any adapter; WGPU_BACKEND and WGPU_ADAPTER_NAME choose it).
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    Auto,
    Cpu,
    Gpu,
}

/// The engine a command runs on.
pub enum ChosenEngine {
    Cpu(CpuEngine),
    Gpu(GpuEngine),
}

impl ChosenEngine {
    pub fn engine(&self) -> &dyn Engine {
        match self {
            ChosenEngine::Cpu(e) => e,
            ChosenEngine::Gpu(e) => e,
        }
    }
}

impl BackendArgs {
    /// The engine asked for. `auto` says on stderr which adapter it took, or in one line
    /// why it fell back to the CPU; `gpu` without an adapter is an error.
    pub fn choose(&self) -> Result<ChosenEngine> {
        match self.backend {
            Backend::Cpu => Ok(ChosenEngine::Cpu(CpuEngine)),
            Backend::Gpu => Ok(ChosenEngine::Gpu(GpuEngine::new().context("--backend gpu")?)),
            Backend::Auto => match GpuEngine::new_hardware() {
                Ok(g) => {
                    eprintln!("mrualign: backend auto: {}", g.name());
                    Ok(ChosenEngine::Gpu(g))
                }
                Err(e) => {
                    eprintln!("mrualign: backend auto: {e}; using the CPU engine");
                    Ok(ChosenEngine::Cpu(CpuEngine))
                }
            },
        }
    }
}

#[derive(Args, Debug)]
pub struct CorrectArgs {
    /// The line to correct (.csv).
    pub file: PathBuf,
    #[arg(long, allow_hyphen_values = true)]
    pub alpha_deg: f64,
    /// Lever arm to re-georeference with (default: what the line says its sonar applied).
    #[arg(long, value_parser = parse_triplet, allow_hyphen_values = true)]
    pub lever: Option<[f64; 3]>,
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub backend: BackendArgs,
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
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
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
        Command::Diff(a) => diff_cmd(&a),
        Command::Bench(a) => bench_cmd(&a),
        Command::Demo(a) => demo(&a),
    }
}

fn read_line(path: &Path) -> Result<Line> {
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("csv") | Some("txt") => Ok(io::text::read_line(path)?),
        _ => bail!("{}: unknown format (expected .csv)", path.display()),
    }
}

fn write_line(path: &Path, line: &Line) -> Result<()> {
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("csv") | Some("txt") => Ok(io::text::write_line(path, line)?),
        _ => bail!("{}: unknown output format (expected .csv)", path.display()),
    }
}

/// Files, with folders expanded to the lines they hold (sorted by name).
fn expand_inputs(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("{}: cannot list the folder", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("csv")))
                .collect();
            found.sort();
            if found.is_empty() {
                bail!("{}: the folder holds no .csv line", p.display());
            }
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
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

fn simulate(a: &SimulateArgs) -> Result<()> {
    let s = sim::simulate(&a.config());
    write_line(&a.out, &s.recorded)?;
    if let Some(t) = &a.truth {
        write_line(t, &s.truth)?;
    }
    println!(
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

fn estimate_config(a: &EstimateArgs) -> Result<EstimateConfig> {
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

fn print_estimate(e: &Estimate) {
    println!("α = {:.4}° ± {:.4}° (1σ, block bootstrap), z = {:.1}", e.alpha_deg, e.alpha_stderr_deg, e.alpha_z);
    println!(
        "misalignment {}; diagnosis: {}",
        if e.misalignment_significant { "significant" } else { "not significant" },
        e.diagnosis.as_str()
    );
    let per = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.1} s"));
    println!(
        "periods: residual {}, roll {}, pitch {}",
        per(e.residual_period_s),
        per(e.roll_period_s),
        per(e.pitch_period_s)
    );
    println!(
        "slope on tanθ·sin p′: {:.5} → {:.5}; on tanθ·sin r′: {:.5} → {:.5}; residual RMS {:.3}% → {:.3}% of depth",
        e.slope_pitch_before,
        e.slope_pitch_after,
        e.slope_roll_before,
        e.slope_roll_after,
        e.residual_rms_before_pct,
        e.residual_rms_after_pct
    );
    println!(
        "{} beams of {} pings, {} candidates, wavelet {} level {}, {} iterations, {} in {:.2} s",
        e.beams_used, e.pings, e.candidates, e.wavelet, e.wavelet_levels, e.iterations, e.backend, e.elapsed_s
    );
    if e.lines.len() > 1 {
        for l in &e.lines {
            let f = |x: Option<f64>| x.map_or("–".into(), |v| format!("{v:.4}"));
            println!("  {}: α = {}° ± {}°", l.file, f(l.alpha_deg), f(l.alpha_stderr_deg));
        }
    }
}

fn estimate_cmd(a: &EstimateArgs) -> Result<()> {
    let cfg = estimate_config(a)?;
    let chosen = a.backend.choose()?;
    let engine = chosen.engine();
    let files = expand_inputs(&a.files)?;
    let lines = files
        .iter()
        .map(|f| {
            let mut l = read_line(f)?;
            l.name = f.display().to_string();
            Ok(l)
        })
        .collect::<Result<Vec<_>>>()?;
    let e = run_estimate(&lines, &cfg, engine)?;
    print_estimate(&e);
    if let Some(j) = &a.json {
        write_json(j, &e)?;
    }
    Ok(())
}

fn correct_cmd(a: &CorrectArgs) -> Result<()> {
    let line = read_line(&a.file)?;
    let c = Correction { alpha_deg: a.alpha_deg, lever_arm_m: a.lever };
    let fixed = match a.backend.choose()? {
        ChosenEngine::Cpu(_) => {
            correct::correct_line(&line, &c).map_err(|m| anyhow::anyhow!("{}: {m}", a.file.display()))?
        }
        ChosenEngine::Gpu(g) => g.correct_line(&line, &c).with_context(|| format!("{}", a.file.display()))?,
    };
    write_line(&a.out, &fixed)?;
    println!(
        "corrected {} beams of {} pings with α = {}° → {}",
        line.valid_beam_count(),
        line.ping_count(),
        a.alpha_deg,
        a.out.display()
    );
    Ok(())
}

fn diff_cmd(a: &DiffArgs) -> Result<()> {
    let (x, y) = (read_line(&a.file_a)?, read_line(&a.file_b)?);
    let d = correct::diff_lines(&x, &y)
        .map_err(|m| anyhow::anyhow!("{} vs {}: {m}", a.file_a.display(), a.file_b.display()))?;
    println!(
        "{} beams compared: RMS {:.4} m, max {:.4} m, RMS {:.4}% of depth",
        d.beams_compared, d.rms_m, d.max_abs_m, d.rms_pct_depth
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

fn bench_cmd(a: &BenchArgs) -> Result<()> {
    let chosen = a.backend.choose()?;
    let input = crate::bench::synthetic_input(a.pings, a.beams);
    let alphas: Vec<f64> =
        (0..a.candidates).map(|i| (-5.0 + 10.0 * i as f64 / (a.candidates.max(2) - 1) as f64).to_radians()).collect();
    let (secs, uploads) = match &chosen {
        ChosenEngine::Cpu(e) => (median_time(a.repeat, || Ok(e.sweep(&input, &alphas, usize::MAX)?))?, None),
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
    println!(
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
        println!("  upload: beams {b:.3} s, candidates' coefficient differences {c:.3} s (f64 on the host, then f32 to the device)");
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
    println!(
        "simulating {} pings × {} beams, {} m deep, α = {}°, lever arm {:?} m, terrain {:?} …",
        cfg.pings, cfg.beams, cfg.depth_m, cfg.alpha_deg, cfg.lever_arm_m, cfg.terrain
    );
    let s = sim::simulate(&cfg);
    let (rec_path, truth_path, fixed_path) =
        (a.out.join("recorded.csv"), a.out.join("truth.csv"), a.out.join("corrected.csv"));
    write_line(&rec_path, &s.recorded)?;
    write_line(&truth_path, &s.truth)?;
    let est_cfg = EstimateConfig::default();
    let e = run_estimate(std::slice::from_ref(&s.recorded), &est_cfg, &CpuEngine)?;
    print_estimate(&e);
    write_json(&a.out.join("estimate.json"), &e)?;
    let fixed = correct::correct_line(&s.recorded, &Correction { alpha_deg: e.alpha_deg, lever_arm_m: None })
        .map_err(anyhow::Error::msg)?;
    write_line(&fixed_path, &fixed)?;
    let before = correct::diff_lines(&s.recorded, &s.truth).map_err(anyhow::Error::msg)?;
    let after = correct::diff_lines(&fixed, &s.truth).map_err(anyhow::Error::msg)?;
    println!(
        "against the truth: RMS depth error {:.4} m ({:.3}% of depth) before, {:.4} m ({:.3}%) after: {:.1}% lower",
        before.rms_m,
        before.rms_pct_depth,
        after.rms_m,
        after.rms_pct_depth,
        100.0 * (1.0 - after.rms_m / before.rms_m)
    );
    println!(
        "true α {}°, estimated {:.4}° (error {:+.4}°); files in {}",
        a.alpha_deg,
        e.alpha_deg,
        e.alpha_deg - a.alpha_deg,
        a.out.display()
    );
    Ok(())
}
