//! `simulate` and `demo`: a line from the simulator, and the whole method on one.

use super::*;

pub(super) fn simulate(a: &SimulateArgs) -> Result<()> {
    let mut outs = vec![("--out", a.out.as_path())];
    if let Some(t) = &a.truth {
        outs.push(("--truth", t.as_path()));
    }
    guard_outputs(&[], &outs)?;
    let s = sim::simulate(&a.config()?);
    write_simulated(&a.out, &s.recorded)?;
    if let Some(t) = &a.truth {
        write_simulated(t, &s.truth)?;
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

/// A simulated line written as its path says; as `.kmall` too (a new file the simulator
/// made, not a raw file written over).
fn write_simulated(path: &Path, line: &Line) -> Result<()> {
    if format_or_bail(path)? == Format::Kmall {
        let bytes = io::kongsberg::kmall_write::kmall_bytes(line)?;
        return write_bytes(path, &bytes);
    }
    write_line(path, line)
}

pub(super) fn demo(a: &DemoArgs) -> Result<()> {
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
