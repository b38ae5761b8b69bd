//! Unit tests of the stages: the geometry made with its extents or in the line's own arrays,
//! the zero crossing, the regression, and the candidate grid.

use super::*;
use crate::detrend::PingExtent;
use crate::engine::{CandidateSums, RegressorSums};

/// The first pass's extents, made with the vectors, are those read back from them.
#[test]
fn extents_made_with_the_geometry_are_its_extents() {
    use crate::sim::{simulate, SimConfig, Terrain};
    let mut line =
        simulate(&SimConfig { pings: 700, beams: 31, terrain: Terrain::Sandwaves, ..Default::default() }).recorded;
    for j in (0..line.beams.valid.len()).filter(|j| j % 17 == 0 || (310..341).contains(j)) {
        line.beams.valid[j] = false;
    }
    let rate = line.ping_rate_hz().unwrap();
    let (g, extents) = LineGeometry::with_extents(&line, Some([0.4, -0.2, 1.1]), rate).unwrap();
    let read_back = g.extents();
    assert_eq!(extents.len(), 700);
    assert_eq!(extents[20].beams, 31 - (20 * 31..21 * 31).filter(|j| j % 17 == 0).count());
    assert!(extents[20].outer_theta_rad > 0.5);
    // Ping 10 has no beams, and a NaN angle: compare the bits.
    assert_eq!(extents[10].beams, 0);
    assert!(extents[10].outer_theta_rad.is_nan());
    let bits = |e: &[PingExtent]| -> Vec<([u64; 3], usize)> {
        e.iter().map(|x| ([x.lo_m.to_bits(), x.hi_m.to_bits(), x.outer_theta_rad.to_bits()], x.beams)).collect()
    };
    assert_eq!(bits(&extents), bits(&read_back));
}

/// A line given up to its geometry gives what the line lent to it gives: the same
/// vectors, flags and extents bit for bit, and the same partial.
#[test]
fn the_geometry_made_in_the_line_is_the_one_made_from_it() {
    use crate::sim::{simulate, SimConfig, Terrain};
    let mut line = simulate(&SimConfig {
        pings: 1500,
        beams: 31,
        alpha_deg: 1.1,
        terrain: Terrain::Sandwaves,
        ..Default::default()
    })
    .recorded;
    for j in (0..line.beams.valid.len()).filter(|j| j % 17 == 0 || (310..341).contains(j)) {
        line.beams.valid[j] = false;
    }
    // Valid beams without a finite position, and one above the transducer.
    (line.beams.depth_m[400], line.beams.across_m[401], line.beams.along_m[402]) = (f64::NAN, f64::INFINITY, f64::NAN);
    line.beams.depth_m[403] = -50.0;
    let rate = line.ping_rate_hz().unwrap();
    let lever = Some([0.4, -0.2, 1.1]);
    let (g, extents) = LineGeometry::with_extents(&line, lever, rate).unwrap();
    let mut given = line.clone();
    let (h, in_place) = LineGeometry::with_extents_in_place(&mut given, lever, rate).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (a, b) = (g.vectors(), h.vectors());
    for (u, w) in [(a.x, b.x), (a.y, b.y), (a.z, b.z)] {
        assert!(bits(u) == bits(w), "the vectors differ");
    }
    assert!(a.x[400].is_nan() && a.x[403].is_nan() && !g.valid[401] && g.valid[404]);
    assert!(g.valid == h.valid, "the flags differ");
    assert!((&g.ping_offsets, &g.measured) == (&h.ping_offsets, &h.measured), "the pings differ");
    let ext =
        |e: &[PingExtent]| e.iter().map(|x| (bits(&[x.lo_m, x.hi_m, x.outer_theta_rad]), x.beams)).collect::<Vec<_>>();
    assert!(ext(&extents) == ext(&in_place), "the extents differ");
    drop(h);
    assert!(given.beams.depth_m.is_empty() && given.beams.valid.is_empty(), "the line's beams went to the geometry");
    let cfg = EstimateConfig::default();
    let engine = crate::engine::moments::MomentsEngine;
    let lent = line_partial(&line, &cfg, &engine, &|_, _, _| {}).unwrap();
    let mut given = line.clone();
    let own = line_partial_in_place(&mut given, &cfg, &engine, &|_, _, _| {}).unwrap();
    assert!(lent.beams_used > 30_000 && lent.alpha_history_deg.len() >= 2);
    assert_eq!(lent.alpha_history_deg, own.alpha_history_deg);
    assert!((lent.moments, lent.regressors, lent.side) == (own.moments, own.regressors, own.side), "the sums differ");
}

#[test]
fn zero_crossing_interpolates_the_falling_crossing() {
    let a = [-2.0, -1.0, 0.0, 1.0, 2.0];
    let s: Vec<f64> = a.iter().map(|x: &f64| (0.3f64 - x).to_radians().sin()).collect();
    let z = zero_crossing(&a, &s).unwrap();
    assert!((z - 0.3).abs() < 1e-4, "{z}");
    // A rising crossing is not a solution.
    let rising: Vec<f64> = s.iter().map(|v| -v).collect();
    assert!(zero_crossing(&a, &rising).is_none());
}

#[test]
fn regression_recovers_known_slopes() {
    let mut r = RegressorSums::default();
    let mut s = CandidateSums::default();
    for i in 0..1000 {
        let gp = ((i * 37) % 101) as f64 / 100.0 - 0.5;
        let gr = ((i * 53) % 97) as f64 / 97.0 - 0.5;
        let e = 0.01 + 0.03 * gp - 0.02 * gr;
        r += RegressorSums { n: 1.0, gp, gr, gp2: gp * gp, gr2: gr * gr, gpgr: gp * gr };
        s += CandidateSums { eps: e, eps2: e * e, eps_gp: e * gp, eps_gr: e * gr };
    }
    let f = regress(&r, &s).unwrap();
    assert!(
        (f.slope_pitch - 0.03).abs() < 1e-12
            && (f.slope_roll + 0.02).abs() < 1e-12
            && (f.intercept - 0.01).abs() < 1e-12
    );
    assert!(f.residual_rms < 1e-9);
}

#[test]
fn candidate_grid_includes_both_ends() {
    let c = EstimateConfig::default().candidates_deg();
    assert_eq!(c.len(), 1001);
    assert!((c[0] + 5.0).abs() < 1e-12 && (c[1000] - 5.0).abs() < 1e-9 && c[500].abs() < 1e-9);
}
