//! The stripes of a misaligned MRU are measurable in the sun-illuminated terrain, and the
//! correction removes them: on the default simulated survey the along-track power of the
//! hillshade at the pitch wavenumber drops at least tenfold.

use mrualign::engine::cpu::CpuEngine;
use mrualign::estimate::EstimateConfig;
use mrualign::report::{build, AlphaChoice, Report, ReportConfig};
use mrualign::sim::{simulate, SimConfig};
use mrualign::survey::Line;

fn report(line: &Line, alpha: AlphaChoice) -> Report {
    let cfg = ReportConfig {
        alpha,
        estimate: EstimateConfig { bootstrap_replicates: 100, ..Default::default() },
        ..Default::default()
    };
    build(std::slice::from_ref(line), &cfg, &CpuEngine, &|_, _, _| {}).expect("report")
}

#[test]
fn the_correction_removes_the_stripes_of_the_default_survey() {
    let s = simulate(&SimConfig::default());
    let r = report(&s.recorded, AlphaChoice::Estimate);
    let st = r.summary.stripes.expect("a stripe measure");
    println!(
        "pitch wavenumber {:.5} cycles/m over {} columns: power {:.3} before, {:.3} after, ratio {:.1}; α̂ = {:.4}°",
        st.pitch_wavenumber_per_m, st.columns, st.power_before, st.power_after, st.ratio, r.summary.alpha_deg
    );
    assert!(st.ratio >= 10.0, "the stripes dropped only {:.2}×", st.ratio);
    // 20 s pitch at 4 m/s: stripes 80 m apart.
    assert!((1.0 / st.pitch_wavenumber_per_m - 80.0).abs() < 8.0, "{}", st.pitch_wavenumber_per_m);
    assert!(st.columns >= 20);
    // The rest of the report agrees: the misalignment is seen, and gone after.
    assert_eq!(r.summary.diagnosis_before.as_str(), "misalignment");
    assert!(r.summary.slope_pitch_before > 0.03 && r.summary.slope_pitch_after.abs() < 1e-4);
    let special = &r.summary.s44[1];
    assert!(special.share_after > special.share_before, "{special:?}");
    let fits = &r.summary.scatter_fits_before;
    let (port, stbd) = (fits.port_sin_pitch.unwrap().slope, fits.starboard_sin_pitch.unwrap().slope);
    assert!(port < -1.0 && stbd > 1.0, "the two sides tilt opposite ways: {port} {stbd}");
    assert!(r.summary.scatter_fits_after.starboard_sin_pitch.unwrap().slope.abs() < 0.2 * stbd);
}

#[test]
fn the_measure_sees_no_stripes_where_there_are_none() {
    // The same sea with an aligned MRU: the "before" terrain has no stripes to speak of.
    let aligned = simulate(&SimConfig { alpha_deg: 0.0, pings: 1200, ..Default::default() });
    let misaligned = simulate(&SimConfig { pings: 1200, ..Default::default() });
    let none = report(&aligned.recorded, AlphaChoice::Given { alpha_deg: 0.0 }).summary.stripes.unwrap();
    let some = report(&misaligned.recorded, AlphaChoice::Given { alpha_deg: 0.0 }).summary.stripes.unwrap();
    println!("power at the pitch wavenumber: aligned {:.3}, misaligned {:.3}", none.power_before, some.power_before);
    // Correcting with α = 0 changes nothing.
    assert!((none.ratio - 1.0).abs() < 1e-12 && (some.ratio - 1.0).abs() < 1e-12);
    assert!(some.power_before > 10.0 * none.power_before);
}
