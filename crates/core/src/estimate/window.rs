//! A long line in windows, so that memory is bounded by a window and not by the line.
//!
//! The trend of a position along track is a wavelet approximation (detrend.rs), a linear
//! filter whose output at a ping depends only on the pings around it. A window that starts
//! on a multiple of 2ⁿ pings (n the wavelet level) and reaches `margin` pings beyond its
//! interior on each side gives, in its interior, the whole line's approximation bit for bit
//! once the margin exceeds the filter's reach, (F − 1)·2ⁿ for F taps (measured: 6·2ⁿ for
//! db4, 12·2ⁿ for db7); the margin is twice that, or at low levels the reach and what the
//! footprints' along-track profile reads beyond the interior (footprint.rs). What the windows share is fixed from the
//! whole line first (`SwathFrame`: the grid, its usable columns, the outer beam angle), so
//! the only difference from detrending the line in one piece is a gap longer than the
//! margin across a window's edge, which is bridged from the window's side only.
//!
//! Sources hand the line over in pieces of pings, as often as asked: a line in memory, or a
//! file read again for every pass.

use crate::estimate::{footprint, EstimateError};
use crate::io::gsf::GsfLineStream;
use crate::survey::Line;
use crate::wavelet::Wavelet;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

/// Pings per piece of the first pass over a line (small enough that a piece's arrays come
/// from the heap and are used again).
pub const SCAN_PINGS: usize = 512;

/// A line's pings in order, piece by piece, as often as asked.
pub trait LineSource: Sync {
    /// The name used in messages and in the estimate.
    fn name(&self) -> String;
    /// Visits the line's pings in order in pieces of at most `max_pings` pings (at least one
    /// each), every piece a line of its own with the line's name and lever arm.
    fn visit(
        &self,
        max_pings: usize,
        f: &mut dyn FnMut(Line) -> Result<(), EstimateError>,
    ) -> Result<(), EstimateError>;
    /// The whole line, where it is in memory: windows are then read in place.
    fn in_memory(&self) -> Option<&Line> {
        None
    }
}

impl LineSource for Line {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn in_memory(&self) -> Option<&Line> {
        Some(self)
    }

    fn visit(
        &self,
        max_pings: usize,
        f: &mut dyn FnMut(Line) -> Result<(), EstimateError>,
    ) -> Result<(), EstimateError> {
        let n = self.ping_count();
        let step = max_pings.max(1);
        let mut a = 0;
        while a < n {
            let b = (a + step).min(n);
            f(self.ping_slice(a..b))?;
            a = b;
        }
        Ok(())
    }
}

/// A GSF file read again, piece by piece, for every pass (io/gsf/stream.rs): memory holds a
/// piece, never the file. The first read makes a full first pass over the file; where that
/// found every processing parameters record before the first ping, the later reads are
/// speculative streams, which read the file once instead of twice (an estimate of a 515 MB
/// line: 5.0–5.2 → 4.6–4.7 s).
pub struct GsfSource {
    pub path: PathBuf,
    /// The reader's findings of the first pass, until taken.
    warnings: Mutex<Option<Vec<String>>>,
    /// Whether the first read found the processing parameters all before the first ping.
    parameters_first: OnceLock<bool>,
}

impl GsfSource {
    pub fn new(path: PathBuf) -> GsfSource {
        GsfSource { path, warnings: Mutex::new(None), parameters_first: OnceLock::new() }
    }

    /// The findings of the first pass over the file (each once).
    pub fn take_warnings(&self) -> Vec<String> {
        self.warnings.lock().map(|mut w| w.take().unwrap_or_default()).unwrap_or_default()
    }
}

impl LineSource for GsfSource {
    fn name(&self) -> String {
        self.path.display().to_string()
    }

    fn visit(
        &self,
        max_pings: usize,
        f: &mut dyn FnMut(Line) -> Result<(), EstimateError>,
    ) -> Result<(), EstimateError> {
        let speculative = self.parameters_first.get().copied().unwrap_or(false);
        let stream = match speculative {
            true => GsfLineStream::open_speculative(&self.path),
            false => GsfLineStream::open(&self.path),
        };
        let mut stream = stream?.positions_only();
        let _ = self.parameters_first.set(stream.parameters_precede_pings());
        while let Some(chunk) = stream.next_chunk(max_pings.max(1))? {
            let mut line = chunk.line;
            line.name = self.name();
            f(line)?;
        }
        if stream.restart_needed() {
            return Err(EstimateError::FileChanged { line: self.name() });
        }
        if let Ok(mut w) = self.warnings.lock() {
            if w.is_none() {
                *w = Some(stream.warnings().iter().chain(stream.reader_warnings()).cloned().collect());
            }
        }
        Ok(())
    }
}

/// How a line of `pings` pings is cut into windows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WindowPlan {
    pub pings: usize,
    /// Pings of each window's interior (a multiple of 2ⁿ; the last may be shorter).
    pub interior_pings: usize,
    /// Pings each window reaches beyond its interior on each side (a multiple of 2ⁿ).
    pub margin_pings: usize,
}

impl WindowPlan {
    /// Windows of about `window_beams` beams for a line of `pings` pings and `beams` beams,
    /// detrended at `level` with `wavelet`. The interior is at least four margins, so that
    /// the margins cost at most half again; a line that fits one window is one window.
    pub fn new(pings: usize, beams: usize, window_beams: usize, level: usize, wavelet: Wavelet) -> WindowPlan {
        let step = 1usize << level.min(30);
        let reach = (wavelet.filter_len().max(2) - 1) * step;
        // The footprints' profile reads the bins of pings up to twice its reach and more beyond
        // the interior (footprint.rs), which must have the whole line's trend.
        let profile = (reach + 2 * footprint::PROFILE_REACH_PINGS + 3).div_ceil(step) * step;
        let margin_pings = (2 * reach).max(profile);
        let per_ping = (beams as f64 / pings.max(1) as f64).max(1.0);
        let wanted = (window_beams as f64 / per_ping) as usize;
        let interior = wanted.max(4 * margin_pings).div_ceil(step) * step;
        let interior_pings = if interior + 2 * margin_pings >= pings { pings.max(1) } else { interior };
        WindowPlan { pings, interior_pings, margin_pings }
    }

    /// Each window: (its pings, its interior), as ping ranges of the line.
    pub fn windows(&self) -> Vec<(Range<usize>, Range<usize>)> {
        (0..self.pings)
            .step_by(self.interior_pings.max(1))
            .map(|a| {
                let b = (a + self.interior_pings).min(self.pings);
                (a.saturating_sub(self.margin_pings)..(b + self.margin_pings).min(self.pings), a..b)
            })
            .collect()
    }
}

/// What [`for_each_window`] calls: (line, window, interior, first_ping).
pub type WindowVisitor<'f> = &'f mut dyn FnMut(&Line, Range<usize>, Range<usize>, usize) -> Result<(), EstimateError>;

/// Calls `f(line, window, interior, first_ping)` for every window of `plan` in order:
/// `window` the range of the window's pings in `line`, `interior` the range of its own pings
/// (also in `line`), `first_ping` the line's index of the window's first ping. A line in
/// memory is read in place; any other source is read piece by piece into a buffer that holds
/// at most a window and a piece.
pub fn for_each_window(source: &dyn LineSource, plan: &WindowPlan, f: WindowVisitor) -> Result<(), EstimateError> {
    let windows = plan.windows();
    if let Some(line) = source.in_memory() {
        for (w, interior) in windows {
            f(line, w.clone(), interior, w.start)?;
        }
        return Ok(());
    }
    let mut next = 0;
    // The buffer holds pings [start, start + buffer.ping_count()) of the line.
    let mut buffer: Option<Line> = None;
    let mut start = 0usize;
    // Pieces small enough that their arrays come from the heap and are used again (at most
    // 512 pings: 516 KB an array for 126 beams), and a buffer that drops pings from its
    // front in place: a pass mapped 550 k fresh pages of a 515 MB line when pieces were half
    // a window and the buffer was copied after each window.
    let piece_pings = plan.interior_pings.div_ceil(2).clamp(1, 512);
    let mut emit = |buffer: &mut Option<Line>, start: &mut usize, next: &mut usize, at_end: bool| {
        while *next < windows.len() {
            let Some(buf) = buffer.as_mut() else { return Ok(()) };
            let (w, interior) = &windows[*next];
            let end = *start + buf.ping_count();
            if w.end > end && !at_end {
                return Ok(());
            }
            if w.end > end || w.start < *start {
                return Err(EstimateError::BadLine {
                    line: buf.name.clone(),
                    message: format!(
                        "the line's pings changed between passes: window of pings {}..{} outside the {} read",
                        w.start, w.end, end
                    ),
                });
            }
            let s = *start;
            f(buf, w.start - s..w.end - s, interior.start - s..interior.end - s, w.start)?;
            *next += 1;
            // Let go of the pings no later window reaches.
            if let Some((nw, _)) = windows.get(*next) {
                if nw.start > *start {
                    let drop = (nw.start - *start).min(buf.ping_count());
                    buf.drop_first_pings(drop);
                    *start += drop;
                }
            }
        }
        Ok(())
    };
    source.visit(piece_pings, &mut |piece: Line| {
        match buffer.as_mut() {
            Some(b) => b.append(&piece),
            None => buffer = Some(piece),
        }
        emit(&mut buffer, &mut start, &mut next, false)
    })?;
    emit(&mut buffer, &mut start, &mut next, true)?;
    if next < windows.len() {
        return Err(EstimateError::BadLine {
            line: source.name(),
            message: format!("the line's pings changed between passes: {} of {} windows read", next, windows.len()),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{simulate, SimConfig};

    #[test]
    fn windows_tile_the_line_on_multiples_of_the_level() {
        let plan = WindowPlan::new(10_000, 1_260_000, 126 * 1000, 5, Wavelet::Db4);
        assert_eq!(plan.margin_pings, 2 * 7 * 32);
        // At level 2 the wavelet's reach (28 pings) and what the footprints' profile reads
        // beyond the interior (67) ask for more than twice the reach: 95, on a multiple of 4.
        let low = WindowPlan::new(100_000, 100_000 * 126, 1 << 20, 2, Wavelet::Db4);
        assert_eq!(low.margin_pings, 96);
        assert_eq!(plan.interior_pings % 32, 0);
        let w = plan.windows();
        assert!(w.len() > 2);
        let mut covered = 0;
        for (win, interior) in &w {
            assert_eq!(interior.start, covered);
            assert_eq!(win.start % 32, 0);
            assert!(win.start <= interior.start && interior.end <= win.end);
            covered = interior.end;
        }
        assert_eq!(covered, 10_000);
        // A line that fits one window is one window.
        assert_eq!(WindowPlan::new(2400, 302_400, 1 << 20, 5, Wavelet::Db4).windows(), vec![(0..2400, 0..2400)]);
    }

    #[test]
    fn windows_are_the_line_sliced() {
        let line = simulate(&SimConfig { pings: 3000, beams: 11, ..Default::default() }).recorded;
        let plan = WindowPlan::new(3000, 33_000, 11 * 500, 3, Wavelet::Db4);
        let expected = plan.windows();
        // In place, and through the buffer of a source that is not in memory.
        struct Streamed<'a>(&'a Line);
        impl LineSource for Streamed<'_> {
            fn name(&self) -> String {
                self.0.name()
            }
            fn visit(
                &self,
                n: usize,
                f: &mut dyn FnMut(Line) -> Result<(), EstimateError>,
            ) -> Result<(), EstimateError> {
                self.0.visit(n, f)
            }
        }
        for source in [&line as &dyn LineSource, &Streamed(&line)] {
            let mut seen = 0;
            for_each_window(source, &plan, &mut |l, w, interior, first| {
                let (range, own) = &expected[seen];
                assert_eq!(first, range.start);
                assert_eq!(l.ping_slice(w.clone()), line.ping_slice(range.clone()));
                assert_eq!(
                    interior.start - w.start..interior.end - w.start,
                    own.start - range.start..own.end - range.start
                );
                seen += 1;
                Ok(())
            })
            .unwrap();
            assert_eq!(seen, expected.len());
            assert!(seen >= 4);
        }
    }
}
