//! Stage 1 (§2.3 step 2): every valid beam of a line back to its transducer-frame vector,
//! through the attitude, heave and lever arm the sonar applied, with what is impossible set
//! aside first (screen.rs); and how far each ping's beams reach where the sonar put them,
//! which fixes the line's swath frame for the detrending. Nothing here depends on the
//! candidate α: a line's geometry is made once, for the whole line or a window of its pings.

use super::config::EstimateError;
use super::footprint;
use crate::detrend::{Columns, PingExtent};
use crate::engine::BASIS;
use crate::geometry::{self, BeamPosition, PingCoefficients, RollPitch};
use crate::screen::Screened;
use crate::survey::Line;
use rayon::prelude::*;
use std::borrow::Cow;

/// The per-line data that does not depend on the candidate: each beam's transducer vector,
/// for the whole line or for a window of its pings (then ping and beam indices are the
/// window's own).
pub struct LineGeometry<'a> {
    pub line: &'a Line,
    /// The line's index of the first ping.
    pub first_ping: usize,
    /// Beams of ping `p` are `ping_offsets[p]..ping_offsets[p + 1]`, from 0.
    pub ping_offsets: Vec<usize>,
    pub measured: Vec<RollPitch>,
    /// Transducer-frame vectors of the valid beams (NaN for the others), one array per
    /// component ([`vectors`](Self::vectors)).
    xyz: [Cow<'a, [f64]>; 3],
    pub valid: Cow<'a, [bool]>,
    pub lever_arm_m: [f64; 3],
    pub ping_rate_hz: f64,
    /// What was set aside as impossible (screen.rs), its pings counted from this geometry's
    /// first; empty for a window of another geometry.
    pub screened: Screened,
    /// The ship's along-track advance per ping and its yaw off the track (footprint.rs);
    /// None without positions.
    pub track: Option<footprint::Track>,
}

impl<'a> LineGeometry<'a> {
    pub fn new(line: &'a Line, lever_arm_m: Option<[f64; 3]>) -> Result<Self, EstimateError> {
        let ping_rate_hz = line.ping_rate_hz().ok_or_else(|| EstimateError::BadLine {
            line: line.name.clone(),
            message: "fewer than two pings with increasing times".into(),
        })?;
        Self::with_rate(line, lever_arm_m, ping_rate_hz)
    }

    /// [`new`](Self::new) for a piece of a line, whose ping rate is the whole line's.
    pub fn with_rate(line: &'a Line, lever_arm_m: Option<[f64; 3]>, ping_rate_hz: f64) -> Result<Self, EstimateError> {
        Self::of_pings(line, 0..line.ping_count(), lever_arm_m, ping_rate_hz)
    }

    /// The geometry of pings `pings` of a line whose ping rate is `ping_rate_hz`.
    pub fn of_pings(
        line: &'a Line,
        pings: std::ops::Range<usize>,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
    ) -> Result<Self, EstimateError> {
        Ok(Self::build_from(line, pings, lever_arm_m, ping_rate_hz, false, Arrays::New)?.0)
    }

    /// [`of_pings`](Self::of_pings) in the arrays of a geometry done with
    /// ([`into_arrays`](Self::into_arrays)): the windows of a streamed line, one after the
    /// other, then map no fresh memory.
    pub fn of_pings_reusing(
        line: &'a Line,
        pings: std::ops::Range<usize>,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
        spare: GeometryArrays,
    ) -> Result<Self, EstimateError> {
        Ok(Self::build_from(line, pings, lever_arm_m, ping_rate_hz, false, Arrays::Reused(spare))?.0)
    }

    /// The arrays this geometry owns, for another ([`of_pings_reusing`](Self::of_pings_reusing));
    /// empty ones where it borrows them.
    pub fn into_arrays(self) -> GeometryArrays {
        let [x, y, z] = self.xyz.map(|a| match a {
            Cow::Owned(v) => v,
            Cow::Borrowed(_) => Vec::new(),
        });
        let valid = match self.valid {
            Cow::Owned(v) => v,
            Cow::Borrowed(_) => Vec::new(),
        };
        GeometryArrays { xyz: [x, y, z], valid }
    }

    /// [`with_rate`](Self::with_rate) and the [`extents`](Self::extents), in one pass over
    /// the beams (each beam's vector georeferenced as it is made, not read back).
    pub fn with_extents(
        line: &'a Line,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
    ) -> Result<(Self, Vec<PingExtent>), EstimateError> {
        Self::build_from(line, 0..line.ping_count(), lever_arm_m, ping_rate_hz, true, Arrays::New)
    }

    /// [`with_extents`](Self::with_extents) of a line given up to its geometry: the
    /// vectors are made in the line's own along-track, across-track and depth arrays and the
    /// beams used in its flags, which are taken from it (its beam arrays are left empty; the
    /// geometry keeps its pings). No array of the size of the line is allocated: an estimate
    /// of a 9.5 M-beam line maps 228 MB fewer pages.
    pub fn with_extents_in_place(
        line: &'a mut Line,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
    ) -> Result<(Self, Vec<PingExtent>), EstimateError> {
        line.validate_shape().map_err(|source| EstimateError::Shape { line: line.name.clone(), source })?;
        let b = &mut line.beams;
        let arrays = [std::mem::take(&mut b.along_m), std::mem::take(&mut b.across_m), std::mem::take(&mut b.depth_m)];
        let valid = std::mem::take(&mut b.valid);
        (b.beam_angle_deg, b.travel_time_s) = (None, None);
        let line: &'a Line = line;
        let arrays = Arrays::InPlace(GeometryArrays { xyz: arrays, valid });
        Self::build_from(line, 0..line.ping_count(), lever_arm_m, ping_rate_hz, true, arrays)
    }

    /// The geometry of pings `pings`, in `arrays`: from the line's beams, or, in place, in
    /// the line's own arrays.
    pub(super) fn build_from(
        line: &'a Line,
        pings: std::ops::Range<usize>,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
        with_extents: bool,
        arrays: Arrays,
    ) -> Result<(Self, Vec<PingExtent>), EstimateError> {
        let from_line = !matches!(arrays, Arrays::InPlace(_));
        if from_line {
            line.validate_shape().map_err(|source| EstimateError::Shape { line: line.name.clone(), source })?;
        }
        let lever_arm_m = lever_arm_m.unwrap_or(line.lever_arm_m);
        let first_beam = line.ping_offsets[pings.start];
        let ping_offsets: Vec<usize> =
            line.ping_offsets[pings.start..=pings.end].iter().map(|o| o - first_beam).collect();
        // Pings with an impossible attitude (screen.rs) lose their beams, and take their
        // neighbour's attitude so that the spectra do not see the spike.
        let mut screened = Screened::default();
        let bad_ping: Vec<bool> = pings
            .clone()
            .enumerate()
            .map(|(p, i)| !screened.check_ping(p, line.pings.roll[i], line.pings.pitch[i], line.pings.heave_m[i]))
            .collect();
        let mut roll_pitch: Vec<(f64, f64)> =
            pings.clone().map(|i| (line.pings.roll[i], line.pings.pitch[i])).collect();
        if screened.pings_bad_attitude > 0 {
            crate::screen::bridge_bad_pings(&mut roll_pitch, &bad_ping);
        }
        let measured: Vec<RollPitch> = roll_pitch.iter().map(|&(r, p)| RollPitch::new(r, p)).collect();
        let beams = ping_offsets[ping_offsets.len() - 1];
        // New arrays are zeroed, so that the tasks below fault their own pages in; every
        // entry is written there: a vector for the beams used, NaN for the others.
        let GeometryArrays { xyz: [mut x, mut y, mut z], mut valid } = match arrays {
            Arrays::New => GeometryArrays {
                xyz: [vec![0.0; beams], vec![0.0; beams], vec![0.0; beams]],
                valid: vec![false; beams],
            },
            Arrays::Reused(mut a) => {
                a.xyz.iter_mut().for_each(|v| v.resize(beams, 0.0));
                a.valid.resize(beams, false);
                a
            }
            Arrays::InPlace(a) => a,
        };
        let b = &line.beams;
        let blocks = ping_blocks(&ping_offsets);
        let pieces: Vec<_> = split_beams(&mut x, &ping_offsets, &blocks)
            .into_iter()
            .zip(split_beams(&mut y, &ping_offsets, &blocks))
            .zip(split_beams(&mut z, &ping_offsets, &blocks))
            .zip(split_beams(&mut valid, &ping_offsets, &blocks))
            .zip(blocks.iter().cloned())
            .collect();
        let extents = pieces.into_par_iter().map(|((((x, y), z), ok), block)| {
            let b0 = ping_offsets[block.start];
            let mut extents = Vec::with_capacity(if with_extents { block.len() } else { 0 });
            let (mut across, mut vertical) = (Vec::new(), Vec::new());
            let mut screened = Screened::default();
            for p in block {
                let heave = line.pings.heave_m[pings.start + p];
                let back = geometry::PingFrame::new(measured[p], heave, line.lever_arm_m);
                let beams = ping_offsets[p] - b0..ping_offsets[p + 1] - b0;
                // The recorded beam: from the line, or where its vector goes.
                let recorded = |j: usize, x: &[f64], y: &[f64], z: &[f64], ok: &[bool]| {
                    if from_line {
                        let g = j + b0 + first_beam;
                        (
                            BeamPosition { along_m: b.along_m[g], across_m: b.across_m[g], depth_m: b.depth_m[g] },
                            b.valid[g],
                        )
                    } else {
                        (BeamPosition { along_m: x[j], across_m: y[j], depth_m: z[j] }, ok[j])
                    }
                };
                let median_depth = crate::screen::median_depth_m(
                    beams
                        .clone()
                        .map(|j| recorded(j, x, y, z, ok))
                        .filter(|(_, flag)| *flag)
                        .map(|(beam, _)| beam.depth_m),
                    &mut vertical,
                );
                // Range spikes among the beams the other checks would keep.
                let candidates: Vec<(usize, (f64, f64))> = beams
                    .clone()
                    .filter_map(|j| {
                        let (beam, flag) = recorded(j, x, y, z, ok);
                        let fine = flag
                            && !bad_ping[p]
                            && crate::screen::possible(beam.along_m, beam.across_m, beam.depth_m, median_depth);
                        fine.then_some((j, (beam.across_m, beam.depth_m)))
                    })
                    .collect();
                let depths: Vec<(f64, f64)> = candidates.iter().map(|c| c.1).collect();
                let mut spike = vec![None; beams.len()];
                for (c, s) in candidates.iter().zip(crate::screen::depth_spikes(&depths, median_depth)) {
                    spike[c.0 - beams.start] = s;
                }
                let first_in_ping = beams.start;
                for j in beams {
                    let (beam, flag) = recorded(j, x, y, z, ok);
                    (x[j], y[j], z[j], ok[j]) = (f64::NAN, f64::NAN, f64::NAN, false);
                    if !(flag && beam.depth_m.is_finite() && beam.across_m.is_finite() && beam.along_m.is_finite()) {
                        continue;
                    }
                    let in_ping = j - first_in_ping;
                    // (A spike was judged only among the beams of a sound ping.)
                    if let Some(m) = spike[in_ping] {
                        screened.spike(p, in_ping, beam.depth_m, m);
                        continue;
                    }
                    if bad_ping[p] {
                        screened.beams_of_bad_pings += 1;
                        continue;
                    }
                    if !screened.check_beam(p, in_ping, beam.along_m, beam.across_m, beam.depth_m, median_depth) {
                        continue;
                    }
                    let t = back.back_compute(beam);
                    if t.z > 0.0 {
                        (x[j], y[j], z[j], ok[j]) = (t.x, t.y, t.z, true);
                    }
                }
                if with_extents {
                    let beams = ping_offsets[p] - b0..ping_offsets[p + 1] - b0;
                    let coefs = ping_alpha_coefficients(measured[p], 0.0, lever_arm_m);
                    let v = Vectors { x: &x[beams.clone()], y: &y[beams.clone()], z: &z[beams.clone()] };
                    extents.push(ping_extent(&coefs, v, &ok[beams], heave, &mut across, &mut vertical));
                }
            }
            (extents, screened)
        });
        let (extents, pieces_screened): (Vec<Vec<PingExtent>>, Vec<Screened>) = extents.unzip();
        for s in &pieces_screened {
            screened.merge(s, 0);
        }
        let geometry = Self {
            line,
            first_ping: pings.start,
            ping_offsets,
            measured,
            xyz: [Cow::Owned(x), Cow::Owned(y), Cow::Owned(z)],
            valid: Cow::Owned(valid),
            lever_arm_m,
            ping_rate_hz,
            screened,
            track: footprint::Track::of(line, pings.clone()),
        };
        Ok((geometry, extents.concat()))
    }

    /// The transducer-frame vectors of the beams.
    pub fn vectors(&self) -> Vectors<'_> {
        let [x, y, z] = &self.xyz;
        Vectors { x, y, z }
    }

    /// The geometry of pings `pings` of this one, its beams borrowed.
    pub fn window(&self, pings: std::ops::Range<usize>) -> LineGeometry<'_> {
        let (b0, b1) = (self.ping_offsets[pings.start], self.ping_offsets[pings.end]);
        LineGeometry {
            line: self.line,
            first_ping: self.first_ping + pings.start,
            ping_offsets: self.ping_offsets[pings.start..=pings.end].iter().map(|o| o - b0).collect(),
            measured: self.measured[pings.clone()].to_vec(),
            xyz: std::array::from_fn(|k| Cow::Borrowed(&self.xyz[k][b0..b1])),
            valid: Cow::Borrowed(&self.valid[b0..b1]),
            lever_arm_m: self.lever_arm_m,
            ping_rate_hz: self.ping_rate_hz,
            screened: Screened::default(),
            track: self.track.as_ref().map(|t| t.slice(pings)),
        }
    }

    pub fn ping_count(&self) -> usize {
        self.measured.len()
    }

    /// The line's pings in blocks of [`BLOCK_PINGS`], the unit of its parallel work.
    pub fn ping_blocks(&self) -> Vec<std::ops::Range<usize>> {
        ping_blocks(&self.ping_offsets)
    }

    /// The beam indices of ping `p`.
    pub fn beam_range(&self, p: usize) -> std::ops::Range<usize> {
        self.ping_offsets[p]..self.ping_offsets[p + 1]
    }

    /// The heave the sonar applied at ping `p`.
    pub fn heave_m(&self, p: usize) -> f64 {
        self.line.pings.heave_m[self.first_ping + p]
    }

    /// How far each ping's valid beams reach where the sonar put them (α = 0 under the
    /// attitude it applied): what fixes the line's detrending frame.
    pub fn extents(&self) -> Vec<PingExtent> {
        let coefs = self.alpha_coefficients(0.0);
        (0..self.ping_count())
            .into_par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(across, vertical), p| {
                    let r = self.beam_range(p);
                    let v = self.vectors().range(r.clone());
                    ping_extent(&coefs[p], v, &self.valid[r], self.heave_m(p), across, vertical)
                },
            )
            .collect()
    }

    /// The base coefficients of candidate α (radians) for every ping.
    pub fn alpha_coefficients(&self, alpha: f64) -> Vec<[f64; BASIS]> {
        alpha_coefficients(&self.measured, alpha, self.lever_arm_m)
    }
}

/// What a line's detrending fixes once from all its pings, where the sonar put the beams, so
/// that every window of the line and every base candidate detrend in the same frame: the
/// columns of the trend surface, and the typical outermost beam angle (the diagnosis takes
/// the mid-outer beams, between half and nine tenths of it: paper §2.2, the inner beams
/// barely feel roll and the outermost are noisiest).
#[derive(Debug, Clone, PartialEq)]
pub struct SwathFrame {
    pub columns: Columns,
    /// Median over pings of the largest level-frame beam angle, radians.
    pub outer_theta_rad: f64,
}

impl SwathFrame {
    /// The mid-outer beams of the diagnosis: level angles between half and nine tenths of the
    /// line's typical outermost one, as a range of tangents.
    pub fn mid_outer_tan(&self) -> (f64, f64) {
        ((0.5 * self.outer_theta_rad).tan(), (0.9 * self.outer_theta_rad).tan())
    }

    /// None when the beams span no width.
    pub fn from_extents(extents: &[PingExtent], min_coverage: f64) -> Option<SwathFrame> {
        let columns = Columns::from_extents(extents, min_coverage)?;
        let mut outer: Vec<f64> = extents.iter().filter(|e| e.beams > 0).map(|e| e.outer_theta_rad).collect();
        outer.sort_by(f64::total_cmp);
        Some(SwathFrame { columns, outer_theta_rad: outer.get(outer.len() / 2).copied().unwrap_or(0.0) })
    }
}

/// The base coefficients of candidate α (radians) for pings of measured attitude `measured`.
pub fn alpha_coefficients(measured: &[RollPitch], alpha: f64, lever_arm_m: [f64; 3]) -> Vec<[f64; BASIS]> {
    measured.iter().map(|&m| ping_alpha_coefficients(m, alpha, lever_arm_m)).collect()
}

/// One ping's entry of [`alpha_coefficients`].
fn ping_alpha_coefficients(measured: RollPitch, alpha: f64, lever_arm_m: [f64; 3]) -> [f64; BASIS] {
    PingCoefficients::new(geometry::vessel_from_mru(measured, alpha), lever_arm_m).flatten()
}

/// The extent of a ping's beams of transducer-frame vectors `vectors` under coefficients
/// `coefs` and applied heave `heave_m` (`across`, `vertical`: buffers).
fn ping_extent(
    coefs: &[f64; BASIS],
    vectors: Vectors,
    valid: &[bool],
    heave_m: f64,
    across: &mut Vec<f64>,
    vertical: &mut Vec<f64>,
) -> PingExtent {
    across.clear();
    vertical.clear();
    for (j, &ok) in valid.iter().enumerate() {
        let b = georeference_beam(coefs, vectors.at(j), heave_m);
        across.push(if ok { b.across_m } else { f64::NAN });
        vertical.push(if ok { b.vertical_m } else { f64::NAN });
    }
    PingExtent::of(across, vertical, valid)
}

/// A geometry's arrays: its vectors' components and its beams used.
#[derive(Debug, Default)]
pub struct GeometryArrays {
    xyz: [Vec<f64>; 3],
    valid: Vec<bool>,
}

/// Where a geometry's arrays come from.
pub(super) enum Arrays {
    New,
    /// Those of a geometry done with, whatever they hold.
    Reused(GeometryArrays),
    /// The line's own along-track, across-track and depth arrays and flags (all its pings),
    /// which hold its recorded beams.
    InPlace(GeometryArrays),
}

/// Transducer-frame vectors of beams, one slice per component.
#[derive(Debug, Clone, Copy)]
pub struct Vectors<'s> {
    pub x: &'s [f64],
    pub y: &'s [f64],
    pub z: &'s [f64],
}

impl<'s> Vectors<'s> {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Beam `j`'s vector.
    #[inline]
    pub fn at(&self, j: usize) -> [f64; 3] {
        [self.x[j], self.y[j], self.z[j]]
    }

    /// Beams `r`.
    pub fn range(&self, r: std::ops::Range<usize>) -> Vectors<'s> {
        Vectors { x: &self.x[r.clone()], y: &self.y[r.clone()], z: &self.z[r] }
    }
}

/// One beam re-georeferenced (eq. 5–7 with the per-ping coefficients).
#[derive(Debug, Clone, Copy)]
pub struct LevelBeam {
    /// Below the transducer.
    pub vertical_m: f64,
    pub depth_m: f64,
    pub across_m: f64,
}

impl LevelBeam {
    /// tanθ: across-track over vertical, θ from the vertical in the level frame.
    #[inline]
    pub fn tan_theta(&self) -> f64 {
        self.across_m / self.vertical_m
    }
}

/// Transducer-frame vector `v` of a ping with coefficients `c` ([`geometry::PingCoefficients`]
/// flattened: depth row, across row, induced heave) and applied heave `heave_m`.
#[inline]
pub fn georeference_beam(c: &[f64; BASIS], v: [f64; 3], heave_m: f64) -> LevelBeam {
    let z = c[0] * v[0] + c[1] * v[1] + c[2] * v[2];
    LevelBeam { vertical_m: z, depth_m: z - heave_m - c[5], across_m: c[3] * v[1] + c[4] * v[2] }
}

/// Pings per block of the parallel passes over a line's beams (fused.rs's too).
pub(super) const BLOCK_PINGS: usize = 256;

/// Blocks of consecutive pings of a line with `ping_offsets`.
pub(super) fn ping_blocks(ping_offsets: &[usize]) -> Vec<std::ops::Range<usize>> {
    blocks_of(0..ping_offsets.len().saturating_sub(1))
}

/// The pings `pings` in blocks of [`BLOCK_PINGS`].
pub(super) fn blocks_of(pings: std::ops::Range<usize>) -> Vec<std::ops::Range<usize>> {
    pings.clone().step_by(BLOCK_PINGS).map(|a| a..(a + BLOCK_PINGS).min(pings.end)).collect()
}

/// `v` (one value per beam) cut at the beam boundaries of ping blocks `blocks`.
pub(super) fn split_beams<'v, T>(
    v: &'v mut [T],
    ping_offsets: &[usize],
    blocks: &[std::ops::Range<usize>],
) -> Vec<&'v mut [T]> {
    let mut rest = v;
    let mut out = Vec::with_capacity(blocks.len());
    for b in blocks {
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(ping_offsets[b.end] - ping_offsets[b.start]);
        out.push(head);
        rest = tail;
    }
    out
}
