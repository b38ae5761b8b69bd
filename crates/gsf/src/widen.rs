//! Scale factor groups as a stream meets them, and the offsets that must move.
//!
//! Where a corrected value no longer fits its field, `write::encode` moves the offset of the
//! scale factor entry that the value's group of pings shares (`write.rs`, `scale_groups`:
//! from a ping whose scale factors define the entry to the next such ping). The defining
//! ping may lie far before the value that does not fit, so a stream decides only at a
//! group's end: [`Tracker`] follows the groups ping by ping, with each group's range of
//! values and first value that did not fit, and says at the end which groups take which
//! offset ([`Widened`], for a second pass) or which error `encode` would give.

use super::ping::ArraySpec;
use super::write::{no_offset_error, widened_offset_for};
use super::{GsfError, ScaleFactor};
use std::ops::Range;

/// What one ping's array `spec` contributes to its group.
#[derive(Debug, Default)]
pub struct ArrayNote {
    /// The ping's scale factors define the entry: the byte position of its offset word.
    pub defines: Option<usize>,
    /// The array was decoded: its bytes per value and scale factor.
    pub member: Option<(Option<u8>, Option<ScaleFactor>)>,
    /// The smallest and largest value the array is to hold (`write::value_range`).
    pub range: Option<(f64, f64)>,
    /// The first new value that did not fit as stored (boxed: notes are many, failures rare).
    pub failure: Option<Box<GsfError>>,
}

/// A group whose offset moves: its pings, where its entry is, and the widened scale factor.
#[derive(Debug, Clone, PartialEq)]
pub struct Widened {
    pub pings: Range<usize>,
    pub defining_ping: usize,
    /// Byte position of the entry's offset word in the defining ping's framed record.
    pub offset_word_at: usize,
    pub scale: ScaleFactor,
}

/// The widened group holding `ping`, if any (`groups` sorted, disjoint).
pub fn find(groups: &[Widened], ping: usize) -> Option<&Widened> {
    let i = groups.partition_point(|g| g.pings.end <= ping);
    groups.get(i).filter(|g| g.pings.contains(&ping))
}

#[derive(Debug)]
struct Group {
    defined_at: Option<(usize, usize)>,
    first_ping: usize,
    encoding: Option<(Option<u8>, Option<ScaleFactor>)>,
    uniform: bool,
    range: (f64, f64),
    failure: Option<GsfError>,
}

/// The groups of one array (depth, across-track or along-track).
#[derive(Debug)]
pub struct Tracker {
    spec: ArraySpec,
    open: Option<Group>,
    widened: Vec<Widened>,
    refused: Option<GsfError>,
}

impl Tracker {
    pub fn new(spec: ArraySpec) -> Self {
        Tracker { spec, open: None, widened: Vec::new(), refused: None }
    }

    /// Ping `ping`'s array, pings in file order.
    pub fn note(&mut self, ping: usize, note: ArrayNote) {
        if let Some(pos) = note.defines {
            self.close(ping);
            self.open = Some(Group::new(Some((ping, pos)), ping));
        }
        let Some(encoding) = note.member else { return };
        let g = self.open.get_or_insert_with(|| Group::new(None, ping));
        match g.encoding {
            None => g.encoding = Some(encoding),
            Some(e) => g.uniform &= e == encoding,
        }
        if let Some((lo, hi)) = note.range {
            g.range = (g.range.0.min(lo), g.range.1.max(hi));
        }
        if g.failure.is_none() {
            g.failure = note.failure.map(|f| *f);
        }
    }

    /// Ends the open group before ping `end`; a group with a value that did not fit gets a
    /// widened offset where `encode` would find one, else its error is kept.
    fn close(&mut self, end: usize) {
        let Some(g) = self.open.take() else { return };
        let Some(failure) = g.failure else { return };
        let widened = match (g.defined_at, g.uniform, g.encoding, &failure) {
            (Some((ping, pos)), true, Some((Some(width), Some(sf))), GsfError::ValueOutOfRange { .. }) => {
                match widened_offset_for(g.range, width, self.spec.signed, &sf) {
                    Some(offset) => Ok(Widened {
                        pings: g.first_ping..end,
                        defining_ping: ping,
                        offset_word_at: pos,
                        scale: ScaleFactor { offset, ..sf },
                    }),
                    None => Err(no_offset_error(failure)),
                }
            }
            _ => Err(failure),
        };
        match widened {
            Ok(w) => self.widened.push(w),
            Err(e) => {
                self.refused.get_or_insert(e);
            }
        }
    }

    /// After the last of `pings` pings: the widened groups, or the error of the first group
    /// `encode` cannot widen.
    pub fn finish(mut self, pings: usize) -> Result<Vec<Widened>, GsfError> {
        self.close(pings);
        match self.refused {
            Some(e) => Err(e),
            None => Ok(self.widened),
        }
    }
}

impl Group {
    fn new(defined_at: Option<(usize, usize)>, first_ping: usize) -> Self {
        Group {
            defined_at,
            first_ping,
            encoding: None,
            uniform: true,
            range: (f64::INFINITY, f64::NEG_INFINITY),
            failure: None,
        }
    }
}
