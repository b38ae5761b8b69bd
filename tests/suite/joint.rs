//! The joint model on simulated lines: misalignment, roll scale, latency and lever arms
//! estimated together, with their significance, against the truth the simulator knows.

use mrualign::correct::{correct_line, diff_lines, Correction};
use mrualign::engine::{cpu::CpuEngine, Engine};
use mrualign::estimate::{estimate, Detrending, EstimateConfig, LineGeometry, StandardError};
use mrualign::joint::fit::JointLine;
use mrualign::joint::{estimate_joint, JointConfig, JointEstimate};
use mrualign::mounting::{AttitudeSeries, Params};
use mrualign::sim::{simulate, SimConfig};
use mrualign::survey::Line;

fn joint(lines: &[Line], grid_points: usize) -> JointEstimate {
    let cfg = JointConfig { grid_points, engine_grid: grid_points > 0, ..Default::default() };
    estimate_joint(lines, &cfg, &CpuEngine, &|_, _, _| {}).expect("joint estimate")
}

fn present(e: &JointEstimate) -> Vec<&str> {
    e.present.to_vec()
}

#[test]
fn alpha_roll_scale_and_latency_together_over_sand_waves() {
    for seed in [1, 2, 3] {
        let cfg = SimConfig { alpha_deg: 1.5, roll_scale: 0.02, latency_s: 0.05, seed, ..Default::default() };
        let e = joint(&[simulate(&cfg).recorded], if seed == 1 { 21 } else { 0 });
        println!(
            "seed {seed}: α {} ± {}, s {} ± {}, τ {} ± {}, present {:?}",
            e.alpha_deg,
            e.alpha_stderr_deg,
            e.roll_scale,
            e.roll_scale_stderr,
            e.latency_s,
            e.latency_stderr_s,
            e.present
        );
        assert!((e.alpha_deg - 1.5).abs() <= 0.03, "seed {seed}: α {}", e.alpha_deg);
        assert!((e.roll_scale - 0.02).abs() <= 0.003, "seed {seed}: s {}", e.roll_scale);
        assert!((e.latency_s - 0.05).abs() <= 0.005, "seed {seed}: τ {}", e.latency_s);
        for name in ["alpha_deg", "roll_scale", "latency_s"] {
            assert!(e.present.contains(&name), "seed {seed}: {name} not found: {:?}", e.present);
        }
        // The correlation matrix is a correlation matrix.
        for k in 0..6 {
            assert!((e.correlation[k][k] - 1.0).abs() < 1e-9);
        }
        // Each 95% interval is value ± t₀.₉₇₅(ν)·σ with ν the degrees of freedom of the error
        // kept: the segments' less one (eight of one line: 7) or the blocks' less one.
        for p in &e.parameters {
            let [lo, hi] = p.interval_95;
            let t = (hi - lo) / 2.0 / p.stderr;
            assert!(((lo + hi) / 2.0 - p.value).abs() <= 1e-12 * p.value.abs().max(1.0), "{}", p.name);
            assert!(p.stderr_dof >= 2.0, "{}: ν {}", p.name, p.stderr_dof);
            assert!((t - StandardError::t_95(p.stderr_dof)).abs() < 1e-9, "{}: ν {} t {t}", p.name, p.stderr_dof);
        }
        if let Some(g) = &e.grid {
            // The refinement grid's minimum is the Newton solution, within a grid step; the
            // engine's grid (every beam) finds its least variance within two standard errors.
            assert!(g.distance_steps <= 1.0, "grid minimum {:?} vs solution", g.minimum);
            println!(
                "engine grid on {}: {:?}, {} standard errors away",
                g.engine.as_deref().unwrap_or("no engine"),
                g.engine_minimum,
                g.engine_distance_stderr
            );
            assert!(g.engine_distance_stderr <= 2.0, "engine grid minimum {:?}", g.engine_minimum);
        }
    }
}

#[test]
fn nothing_is_reported_where_nothing_is_wrong() {
    for seed in [1, 2, 3] {
        let e = joint(&[simulate(&SimConfig { alpha_deg: 0.0, seed, ..Default::default() }).recorded], 0);
        let z: Vec<f64> = e.parameters.iter().map(|p| p.z).collect();
        println!("seed {seed}: z {z:?}, present {:?}", e.present);
        assert!(present(&e).is_empty(), "seed {seed}: {:?} reported present", e.present);
        assert!(!e.misalignment_significant);
    }
}

#[test]
fn the_papers_field_case_joint_beats_one_at_a_time() {
    // Paper §3: a roll scale error (0.13) and a misalignment (2.1°) in the same data.
    let s = simulate(&SimConfig { alpha_deg: 2.1, roll_scale: 0.13, ..Default::default() });
    let e = joint(std::slice::from_ref(&s.recorded), 0);
    println!("joint: α {} s {} present {:?}", e.alpha_deg, e.roll_scale, e.present);
    assert!(e.present.contains(&"alpha_deg") && e.present.contains(&"roll_scale"));
    assert!((e.alpha_deg - 2.1).abs() < 0.03 && (e.roll_scale - 0.13).abs() < 0.003);
    let jointly = correct_line(
        &s.recorded,
        &Correction {
            alpha_deg: e.alpha_deg,
            roll_scale: e.roll_scale,
            latency_s: e.latency_s,
            lever_arm_m: Some(e.lever_arm_m),
        },
    )
    .unwrap();

    // One at a time, as the paper does: the roll scale first, then α on the scale-corrected line.
    let scale_only =
        JointConfig { free: [false, true, false, false, false, false], grid_points: 0, ..Default::default() };
    let s1 = estimate_joint(std::slice::from_ref(&s.recorded), &scale_only, &CpuEngine, &|_, _, _| {}).unwrap();
    let step1 = correct_line(&s.recorded, &Correction { roll_scale: s1.roll_scale, ..Default::default() }).unwrap();
    let a2 = estimate(std::slice::from_ref(&step1), &EstimateConfig::default(), &CpuEngine, &|_, _, _| {}).unwrap();
    let step2 = correct_line(&step1, &Correction::alpha(a2.alpha_deg)).unwrap();

    let (before, joint_rms, one_rms) = (
        diff_lines(&s.recorded, &s.truth).unwrap().rms_m,
        diff_lines(&jointly, &s.truth).unwrap().rms_m,
        diff_lines(&step2, &s.truth).unwrap().rms_m,
    );
    println!(
        "RMS against the truth: {before} m before, {one_rms} m one at a time (s {}, α {}), {joint_rms} m jointly",
        s1.roll_scale, a2.alpha_deg
    );
    assert!(joint_rms <= one_rms, "joint {joint_rms} m vs one at a time {one_rms} m");
    assert!(joint_rms < 0.1 * before);
}

#[test]
fn a_remounted_mru_is_found_and_each_group_corrected_with_its_own_alpha() {
    let sims: Vec<_> = [(1.0, 11), (1.0, 12), (2.5, 13), (2.5, 14)]
        .iter()
        .map(|&(alpha_deg, seed)| simulate(&SimConfig { alpha_deg, seed, pings: 1200, ..Default::default() }))
        .collect();
    let lines: Vec<Line> =
        sims.iter().enumerate().map(|(i, s)| Line { name: format!("line{i}"), ..s.recorded.clone() }).collect();
    let e = joint(&lines, 0);
    let g = &e.groups;
    println!("groups {:?}, χ² {} on {}", g.groups, g.chi2, g.dof);
    assert!(g.alpha_changed);
    assert_eq!(g.groups.len(), 2);
    assert_eq!(g.groups[0].lines, vec!["line0", "line1"]);
    assert_eq!(g.groups[1].lines, vec!["line2", "line3"]);
    for (grp, want) in g.groups.iter().zip([1.0, 2.5]) {
        assert!((grp.alpha_deg - want).abs() < 0.03, "group α {} vs {want}", grp.alpha_deg);
    }
    for (i, s) in sims.iter().enumerate() {
        let alpha = g.groups[i / 2].alpha_deg;
        let fixed = correct_line(&s.recorded, &Correction::alpha(alpha)).unwrap();
        let (b, a) = (diff_lines(&s.recorded, &s.truth).unwrap().rms_m, diff_lines(&fixed, &s.truth).unwrap().rms_m);
        assert!(a < 0.1 * b, "line {i}: {a} m after vs {b} m before");
    }
}

#[test]
fn both_engines_evaluate_joint_candidates_alike() {
    // Joint candidates given as per-ping coefficient differences: the per-beam engine, the
    // moment form of the engine trait, and the joint fit's own moments agree. (Σε·g_r is the
    // engines' alone: the α-only fit centres g_r on each ping, the joint model leaves its roll
    // scale signature, tanθ·sin r, as it is; joint/line.rs.)
    let s =
        simulate(&SimConfig { alpha_deg: 1.0, roll_scale: 0.01, latency_s: 0.03, pings: 600, ..Default::default() });
    let cfg = EstimateConfig::default();
    let geom = LineGeometry::new(&s.recorded, None).unwrap();
    let d = Detrending::choose(std::slice::from_ref(&geom), &cfg);
    let prepared = geom.prepare(0.0, &d.config);
    let jl = JointLine::prepare(&geom, &Params::default(), &d.config);
    let series = AttitudeSeries {
        time_s: s.recorded.pings.time_s.clone(),
        roll: s.recorded.pings.roll.clone(),
        pitch: s.recorded.pings.pitch.clone(),
        lever_arm_m: s.recorded.lever_arm_m,
    };
    let candidates = [
        Params { alpha_deg: 1.0, roll_scale: 0.01, latency_s: 0.03, lever_delta_m: [0.1, -0.05, 0.2] },
        Params { alpha_deg: -2.0, ..Default::default() },
        Params { latency_s: -0.1, ..Default::default() },
    ];
    let deltas: Vec<Vec<[f64; 6]>> = candidates
        .iter()
        .map(|c| {
            let coef = series.coefficients(c);
            coef.iter().zip(&prepared.input.base).map(|(a, b)| std::array::from_fn(|k| a[k] - b[k])).collect()
        })
        .collect();
    let per_beam = CpuEngine.sweep_deltas(&prepared.input, &deltas, usize::MAX).unwrap();
    let moments = mrualign::engine::moments::MomentsEngine.sweep_deltas(&prepared.input, &deltas, usize::MAX).unwrap();
    for (c, p) in candidates.iter().enumerate() {
        let js = jl.sums(p);
        for (name, a, b, j) in [
            ("Σε", per_beam[c].eps, moments[c].eps, Some(js.e)),
            ("Σε²", per_beam[c].eps2, moments[c].eps2, Some(js.ee)),
            ("Σε·g_p", per_beam[c].eps_gp, moments[c].eps_gp, Some(js.eg[0])),
            ("Σε·g_r", per_beam[c].eps_gr, moments[c].eps_gr, None),
        ] {
            let scale = a.abs().max(1e-9);
            let j = j.unwrap_or(a);
            assert!(
                (a - b).abs() <= 1e-9 * scale && (a - j).abs() <= 1e-9 * scale,
                "candidate {c} {name}: {a} / {b} / {j}"
            );
        }
    }
}

#[test]
fn a_parameter_run_to_its_bound_is_held_at_0_and_the_others_fitted_again() {
    // Lever arm corrections bounded to a micrometre: the fit runs every one to its bound, so
    // they are held at 0 and α, the roll scale and the latency are fitted without them.
    let line = simulate(&SimConfig { alpha_deg: 1.0, roll_scale: 0.02, pings: 1200, ..Default::default() }).recorded;
    let mut cfg = JointConfig { grid_points: 0, ..Default::default() };
    cfg.bounds.lever_m = 1e-6;
    let e = estimate_joint(std::slice::from_ref(&line), &cfg, &CpuEngine, &|_, _, _| {}).expect("joint estimate");
    let said = e.fallback.clone().unwrap_or_default();
    println!("{said}; α {} ± {}, s {} ± {}", e.alpha_deg, e.alpha_stderr_deg, e.roll_scale, e.roll_scale_stderr);
    assert!(said.contains("ran them to their bounds; held at 0"), "{said}");
    assert!(e.converged, "{:?}", e.not_converged_because);
    for p in &e.parameters[3..] {
        assert!(!p.identifiable && !p.present && p.value == 0.0, "{}: {p:?}", p.name);
        assert!(p.why.iter().any(|w| w.contains("did not converge") && w.contains("reached its bound")), "{:?}", p.why);
    }
    assert!(e.parameters[1].identifiable && e.parameters[1].present, "{:?}", e.parameters[1]);
    assert!((e.roll_scale - 0.02).abs() <= 3.0 * e.roll_scale_stderr, "s {} ± {}", e.roll_scale, e.roll_scale_stderr);
    // The sand waves of this seed put α 0.005° off on every model (README, Trust).
    assert!((e.alpha_deg - 1.0).abs() <= 0.01, "α {} ± {}", e.alpha_deg, e.alpha_stderr_deg);
}

#[test]
fn a_joint_fit_fallen_back_to_alpha_alone_gives_what_estimate_gives() {
    // One re-detrending allowed: the trend cannot settle, the joint fit falls back to α alone,
    // and α, its error bar and whether the line can tell it are those of `estimate`.
    let line = simulate(&SimConfig { alpha_deg: 1.0, roll_scale: 0.02, pings: 1200, ..Default::default() }).recorded;
    let cfg = JointConfig { grid_points: 0, max_iterations: 1, ..Default::default() };
    let e = estimate_joint(std::slice::from_ref(&line), &cfg, &CpuEngine, &|_, _, _| {}).expect("joint estimate");
    let a = estimate(std::slice::from_ref(&line), &cfg.estimate, &CpuEngine, &|_, _, _| {}).expect("estimate");
    let said = e.fallback.clone().unwrap_or_default();
    assert!(said.contains("α alone was fitted; α is what `estimate` gives"), "{said}");
    assert_eq!((e.alpha_deg, e.alpha_stderr_deg), (a.alpha_deg, a.alpha_stderr_deg));
    assert_eq!((e.parameters[0].value, e.parameters[0].stderr), (a.alpha_deg, a.alpha_stderr_deg));
    assert_eq!(e.identifiable, a.identifiable);
    // A fit that did not converge reports nothing as present.
    assert!(!e.converged && e.present.is_empty(), "{:?}", e.present);
    for p in &e.parameters[1..] {
        assert!(!p.identifiable && p.value == 0.0, "{}: {p:?}", p.name);
    }
}

/// The signatures detrended once, under the first base, and held while the depths are
/// detrended again under each solution, give what detrending them again each time gives:
/// every parameter within a tenth of its standard error (0.03 σ at most, measured), the same
/// error bars to 2% and the same verdicts, on the default line, on sand waves with a lever arm
/// error and on a 1% along-track slope. (The jackknife over eight segments moves most: 2.1% on
/// the slope's roll scale, the bootstrap 0.8%, the error they make 1.1%; an error of seven
/// degrees of freedom is itself uncertain by a quarter.)
#[test]
fn holding_the_signatures_trend_changes_no_parameter() {
    let lines = [
        SimConfig { alpha_deg: 1.5, roll_scale: 0.02, latency_s: 0.05, seed: 21, ..Default::default() },
        SimConfig { alpha_deg: -0.8, lever_error_m: [0.5, 0.0, 0.0], pings: 1200, seed: 3, ..Default::default() },
        SimConfig {
            alpha_deg: 2.0,
            terrain: mrualign::sim::Terrain::Flat,
            features: mrualign::sim::Features { slope_along: 0.01, ..Default::default() },
            depth_m: 60.0,
            pings: 1200,
            seed: 4,
            ..Default::default()
        },
    ];
    for (n, sim) in lines.iter().enumerate() {
        let line = simulate(sim).recorded;
        let run = |each: bool| {
            let cfg = JointConfig { grid_points: 0, signatures_each_time: each, ..Default::default() };
            estimate_joint(std::slice::from_ref(&line), &cfg, &CpuEngine, &|_, _, _| {}).expect("joint estimate")
        };
        let (held, each) = (run(false), run(true));
        for (h, e) in held.parameters.iter().zip(&each.parameters) {
            let moved = (h.value - e.value).abs() / e.stderr;
            println!("line {n} {}: {} held, {} each time: {moved:.2e} σ", h.name, h.value, e.value);
            assert!(moved < 0.1, "line {n} {}: {} held, {} each time ({moved} σ)", h.name, h.value, e.value);
            assert!(
                (h.stderr / e.stderr - 1.0).abs() < 0.02,
                "line {n} {}: σ {} against {}",
                h.name,
                h.stderr,
                e.stderr
            );
            assert_eq!(h.present, e.present, "line {n} {}", h.name);
        }
    }
}

#[test]
fn sand_waves_under_a_roll_in_the_trends_transition_band_widen_the_roll_scales_error() {
    // The sand-wave preset under a 13 s roll pinged every 0.35 s: the level-5 trend keeps up to
    // 0.045 Hz and the roll is at 0.076 Hz, inside the wavelet's transition band, where part of
    // the terrain stays in the residual and keeps step with the roll over the whole line. No
    // roll scale error was made; the block bootstrap and the segments' jackknife put the fit's
    // −0.00044 at −5.2 of their standard errors. The error taken from the residual's and the
    // motion's autocovariances apart (estimate/coherence.rs) sees it: twice as large, the fit
    // −2.6 of it away.
    let cfg = SimConfig {
        alpha_deg: 1.0,
        depth_m: 58.0,
        beams: 255,
        ping_interval_s: 0.35,
        pings: 1077,
        roll_period_s: 13.0,
        pitch_period_s: 6.0,
        swath_deg: 120.0,
        seed: 1,
        ..Default::default()
    };
    let e = joint(&[simulate(&cfg).recorded], 0);
    let s = &e.parameters[1];
    println!("roll scale {} ± {} (z {}, factor {})", s.value, s.stderr, s.z, s.coherence_factor);
    assert_eq!(s.name, "roll_scale");
    assert!(s.coherence_factor > 1.8, "{s:?}");
    assert!(s.value.abs() / (s.stderr / s.coherence_factor) > 5.0, "{s:?}");
    assert!(s.z.abs() < 3.0, "{s:?}");
}
