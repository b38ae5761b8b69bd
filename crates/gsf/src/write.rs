//! Writing a parsed file back with edited beam positions and processing parameters.

use super::ping::{encode_value, encode_values, put_value, raw_range, ArraySpec, ACROSS, ALONG, DEPTH};
use super::records::frame_record;
use super::{
    fill, is_fill, record_id, subrecord_id, GsfError, GsfFile, Ping, ProcessingParameterRecord, RawRecord, ScaleFactor,
};
use std::collections::{BTreeMap, BTreeSet};

/// New beam positions for one ping, in physical units (metres; depth positive down, across
/// track positive to starboard, along track positive forward).  `None` leaves that array as it
/// is; a `Some` vector must hold one value per beam of the ping.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PingEdit {
    /// Index into [`GsfFile::pings`].
    pub ping: usize,
    pub depth_m: Option<Vec<f64>>,
    pub across_m: Option<Vec<f64>>,
    pub along_m: Option<Vec<f64>>,
}

/// New roll and pitch for one ping's header, degrees (GSF's signs: roll positive starboard
/// down, pitch positive bow up), stored at the header's 0.01° resolution.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PingAttitudeEdit {
    /// Index into [`GsfFile::pings`].
    pub ping: usize,
    pub roll_deg: f64,
    pub pitch_deg: f64,
}

/// New roll and pitch for the samples of one attitude record (id 12), degrees, stored at
/// 0.01°.  `None` leaves a sample as it is (fill samples, say).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AttitudeEdit {
    /// Index into [`GsfFile::attitude`].
    pub record: usize,
    /// One entry per sample of the record: (roll, pitch).
    pub roll_pitch_deg: Vec<Option<(f64, f64)>>,
}

/// Everything [`encode`] may change in a file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Edits {
    pub pings: Vec<PingEdit>,
    pub ping_attitude: Vec<PingAttitudeEdit>,
    pub attitude: Vec<AttitudeEdit>,
    /// Processing parameters to set, as (key, value).
    pub params: Vec<(String, String)>,
    /// A key of `params` that no processing parameters record holds is appended to the last
    /// such record (or to a new one after the header record, where the file has none)
    /// instead of being an error.
    pub add_missing_params: bool,
    /// Where new beam values fall outside what their field holds, shift the offset of the
    /// scale factor they are stored with (see [`encode`]) instead of failing.
    pub widen_offsets: bool,
}

/// Formats an angle for a processing parameter the way libgsf writes them, e.g. `+00.00`,
/// `-01.48`, `+359.88` (sign, at least two integer digits, two decimals).
pub fn format_angle_param(degrees: f64) -> String {
    format!("{degrees:+06.2}")
}

fn edit_err(file: &GsfFile, detail: String) -> GsfError {
    GsfError::Edit { file: file.name(), detail }
}

/// Re-encodes one array of one ping in place in `bytes` (the framed record), with the scale
/// factor it was decoded with or `scale` in its place.
fn apply_array(
    file: &GsfFile,
    ping_index: usize,
    rec: &RawRecord,
    bytes: &mut [u8],
    spec: &ArraySpec,
    values: &[f64],
    scale: Option<ScaleFactor>,
) -> Result<(), GsfError> {
    let ping = file.pings.get(ping_index).ok_or_else(|| edit_err(file, format!("ping {ping_index} does not exist")))?;
    let at = RecordAt { file: &file.name(), record: rec.index, header_len: rec.header_len() };
    encode_array(&at, ping, ping_index, bytes, spec, values, scale)
}

/// Where a ping record is, for [`encode_array`].
pub struct RecordAt<'a> {
    pub file: &'a str,
    pub record: usize,
    /// 8, or 12 with a checksum word.
    pub header_len: usize,
}

/// [`apply_array`] for a decoded ping and its framed record `bytes`.
pub fn encode_array(
    at: &RecordAt,
    ping: &Ping,
    ping_index: usize,
    bytes: &mut [u8],
    spec: &ArraySpec,
    values: &[f64],
    scale: Option<ScaleFactor>,
) -> Result<(), GsfError> {
    let err = |detail: String| GsfError::Edit { file: at.file.to_string(), detail };
    let n = usize::from(ping.number_beams);
    if values.len() != n {
        return Err(err(format!(
            "ping {ping_index}: {} {} values given, the ping has {n} beams",
            values.len(),
            spec.name
        )));
    }
    // The last subrecord with this id is the one whose values were decoded.
    let sub = ping
        .subrecords
        .iter()
        .rev()
        .find(|s| s.id == spec.id)
        .ok_or_else(|| err(format!("ping {ping_index} has no {} subrecord", spec.name)))?;
    let (Some(width), Some(sf)) = (sub.bytes_per_value, scale.or(sub.scale)) else {
        return Err(err(format!("ping {ping_index}: {} was not decoded", spec.name)));
    };
    let w = usize::from(width);
    let start = at.header_len + sub.content_offset;
    // Every value at once where all fit (the usual case), else one by one for the error.
    let region = bytes.get_mut(start..start + values.len() * w);
    if region.is_some_and(|r| encode_values(values, width, spec.signed, &sf, r)) {
        return Ok(());
    }
    for (beam, &v) in values.iter().enumerate() {
        let raw = encode_value(v, width, spec.signed, &sf).map_err(|reason| GsfError::ValueOutOfRange {
            file: at.file.to_string(),
            ping: ping_index,
            record: at.record,
            beam,
            field: spec.name.to_string(),
            reason,
            no_offset_holds: false,
        })?;
        let pos = start + beam * w;
        let slot = bytes
            .get_mut(pos..pos + w)
            .ok_or_else(|| err(format!("ping {ping_index}: {} beam {beam} lies outside the record", spec.name)))?;
        put_value(slot, raw, width);
    }
    Ok(())
}

/// Recomputes the checksum word of a framed record in place, when it has one.
pub fn refresh_checksum(has_checksum: bool, bytes: &mut [u8]) {
    if has_checksum {
        let sum = super::checksum(bytes.get(12..).unwrap_or(&[]));
        if let Some(slot) = bytes.get_mut(8..12) {
            slot.copy_from_slice(&sum.to_be_bytes());
        }
    }
}

/// Re-frames a processing parameters record with some values replaced and `append` added at
/// its end; None where that changes nothing.
fn rebuild_parameters(
    file: &GsfFile,
    rec: &RawRecord,
    replace: &BTreeMap<&str, &str>,
    append: &[(&str, &str)],
    found: &mut BTreeSet<String>,
) -> Result<Option<Vec<u8>>, GsfError> {
    let Some(pr) = file.processing_parameter_records.iter().find(|p| p.record == rec.index) else {
        return Ok(None);
    };
    rebuild_parameter_record(&file.name(), pr, rec.id_word, replace, append, found)
}

/// [`rebuild_parameters`] for a decoded record `pr` whose identifier word is `id_word`.
pub fn rebuild_parameter_record(
    file: &str,
    pr: &ProcessingParameterRecord,
    id_word: u32,
    replace: &BTreeMap<&str, &str>,
    append: &[(&str, &str)],
    found: &mut BTreeSet<String>,
) -> Result<Option<Vec<u8>>, GsfError> {
    let mut changed = !append.is_empty();
    for p in &pr.params {
        if let Some(v) = replace.get(p.key.as_str()) {
            found.insert(p.key.clone());
            changed |= p.value != *v;
        }
    }
    if !changed {
        return Ok(None);
    }
    let texts = pr
        .params
        .iter()
        .map(|p| match replace.get(p.key.as_str()) {
            Some(v) if p.value != *v => format!("{}={v}\0", p.key).into_bytes(),
            _ => p.raw.clone(),
        })
        .chain(append.iter().map(|(k, v)| format!("{k}={v}\0").into_bytes()));
    let body = parameter_body(file, pr.time_sec, pr.time_nsec, texts)?;
    Ok(Some(frame_record(id_word, &body, id_word & 0x8000_0000 != 0)))
}

/// A processing parameters record's data (table 4-7): time, count, then each text with its size.
pub fn parameter_body(
    file: &str,
    time_sec: u32,
    time_nsec: u32,
    texts: impl Iterator<Item = Vec<u8>>,
) -> Result<Vec<u8>, GsfError> {
    let edit_err = |detail: &str| GsfError::Edit { file: file.to_string(), detail: detail.to_string() };
    let texts: Vec<Vec<u8>> = texts.collect();
    let count = u16::try_from(texts.len()).map_err(|_| edit_err("more than 65535 processing parameters"))?;
    let mut body = Vec::new();
    body.extend_from_slice(&time_sec.to_be_bytes());
    body.extend_from_slice(&time_nsec.to_be_bytes());
    body.extend_from_slice(&count.to_be_bytes());
    for text in texts {
        let len =
            u16::try_from(text.len()).map_err(|_| edit_err("a processing parameter is longer than 65535 bytes"))?;
        body.extend_from_slice(&len.to_be_bytes());
        body.extend_from_slice(&text);
    }
    Ok(body)
}

/// The parameters to set, by key; an error for an empty key, '=' in a key or a NUL.
pub fn parameter_map<'a>(file: &str, params: &'a [(String, String)]) -> Result<BTreeMap<&'a str, &'a str>, GsfError> {
    let mut map = BTreeMap::new();
    for (k, v) in params {
        if k.is_empty() || k.contains('=') || k.contains('\0') || v.contains('\0') {
            return Err(GsfError::Edit {
                file: file.to_string(),
                detail: format!("processing parameter '{k}={v}': empty key, '=' in the key or NUL"),
            });
        }
        map.insert(k.as_str(), v.as_str());
    }
    Ok(map)
}

/// The new processing parameters record that goes after the header record of a file that
/// has none: the `missing` parameters, framed with a checksum where the header has one.
pub fn new_parameter_record(file: &str, missing: &[(&str, &str)], with_checksum: bool) -> Result<Vec<u8>, GsfError> {
    let body = parameter_body(file, 0, 0, missing.iter().map(|(k, v)| format!("{k}={v}\0").into_bytes()))?;
    Ok(frame_record(record_id::PROCESSING_PARAMETERS, &body, with_checksum))
}

/// The file's bytes with edits: for each [`PingEdit`], the given depth / across-track /
/// along-track values are re-encoded with that ping's scale factors and the same field size
/// (in place: the record keeps its size), and the checksum is recomputed where the record has
/// one; for each `(key, value)` of `params`, every processing parameter with that key in the
/// id-4 record(s) gets the new value and the record is re-framed (size, padding, checksum).
/// Every other byte is unchanged.  A value that does not fit its field is a
/// [`GsfError::ValueOutOfRange`] naming the ping, beam and field; a key found in no record is
/// an error.  A re-framed parameter record holds its time, count and texts, padded with zeros;
/// bytes after the last text other than zero padding (the parser warns about them) are not kept.
pub fn encode_with_edits(file: &GsfFile, edits: &[PingEdit], params: &[(String, String)]) -> Result<Vec<u8>, GsfError> {
    encode(file, &Edits { pings: edits.to_vec(), params: params.to_vec(), ..Default::default() })
}

/// The file's bytes with `edits` applied: the beam arrays of [`encode_with_edits`], the roll
/// and pitch of ping headers and attitude samples (in place, 0.01°), and processing
/// parameters.  A record is re-framed only where its bytes change: a parameter set to the value
/// it already has leaves its record byte-identical.  Checksums are recomputed in every record
/// that changes and has one.
pub fn encode(file: &GsfFile, edits: &Edits) -> Result<Vec<u8>, GsfError> {
    let mut replaced: BTreeMap<usize, Vec<u8>> = BTreeMap::new();
    let mut seen = BTreeSet::new();
    for e in &edits.pings {
        if !seen.insert(e.ping) {
            return Err(edit_err(file, format!("ping {} is edited twice", e.ping)));
        }
        ping_record(file, e.ping)?;
    }
    for spec in [DEPTH, ACROSS, ALONG] {
        let new: BTreeMap<usize, &Vec<f64>> = edits
            .pings
            .iter()
            .filter_map(|e| {
                let v = match spec.id {
                    subrecord_id::DEPTH => &e.depth_m,
                    subrecord_id::ACROSS_TRACK => &e.across_m,
                    _ => &e.along_m,
                };
                v.as_ref().map(|v| (e.ping, v))
            })
            .collect();
        if new.is_empty() {
            continue;
        }
        for group in scale_groups(file, spec.id) {
            encode_group(file, &spec, &group, &new, edits.widen_offsets, &mut replaced)?;
        }
        // Pings whose array decoded with no scale factors group cannot be edited.
        for &ping in new.keys() {
            apply_if_ungrouped(file, &spec, ping, &new, &mut replaced)?;
        }
    }
    for e in &edits.ping_attitude {
        let rec = ping_record(file, e.ping)?;
        let bytes = replaced.entry(rec.index).or_insert_with(|| rec.bytes.clone());
        // Ping header (table 4-3): pitch and roll are the i16 words at data bytes 32 and 34.
        for (pos, v, name) in [(32, e.pitch_deg, "pitch"), (34, e.roll_deg, "roll")] {
            let raw = centi(v).ok_or_else(|| {
                edit_err(file, format!("ping {}: {name} {v}° does not fit the header's 0.01° field", e.ping))
            })?;
            put_i16(file, rec, bytes, pos, raw)?;
        }
    }
    for e in &edits.attitude {
        let a = file
            .attitude
            .get(e.record)
            .ok_or_else(|| edit_err(file, format!("attitude record {} does not exist", e.record)))?;
        if e.roll_pitch_deg.len() != a.samples.len() {
            return Err(edit_err(
                file,
                format!(
                    "record {}: {} attitude values given for {} samples",
                    a.record,
                    e.roll_pitch_deg.len(),
                    a.samples.len()
                ),
            ));
        }
        let rec = &file.records[a.record];
        let bytes = replaced.entry(rec.index).or_insert_with(|| rec.bytes.clone());
        for (i, rp) in e.roll_pitch_deg.iter().enumerate() {
            let Some((roll, pitch)) = *rp else { continue };
            // Section 4.3.14 as libgsf writes it: base time (8 bytes), count (2), then per
            // sample time offset, pitch, roll, heave, heading (2 bytes each).
            let at = 10 + 10 * i;
            for (pos, v, name) in [(at + 2, pitch, "pitch"), (at + 4, roll, "roll")] {
                let raw = centi(v).filter(|r| !is_fill(f64::from(*r) / 100.0, fill::ROLL)).ok_or_else(|| {
                    edit_err(file, format!("record {}: sample {i}: {name} {v}° does not fit 0.01° storage", a.record))
                })?;
                put_i16(file, rec, bytes, pos, raw)?;
            }
        }
    }

    if !edits.params.is_empty() {
        let map = parameter_map(&file.name(), &edits.params)?;
        let mut found = BTreeSet::new();
        for rec in &file.records {
            if rec.record_id() != record_id::PROCESSING_PARAMETERS || replaced.contains_key(&rec.index) {
                continue;
            }
            if let Some(bytes) = rebuild_parameters(file, rec, &map, &[], &mut found)? {
                replaced.insert(rec.index, bytes);
            }
        }
        let missing: Vec<(&str, &str)> =
            map.iter().filter(|(k, _)| !found.contains(**k)).map(|(k, v)| (*k, *v)).collect();
        if let Some((k, _)) = missing.first() {
            if !edits.add_missing_params {
                return Err(edit_err(file, format!("processing parameter {k} is in no processing parameters record")));
            }
            match file.processing_parameter_records.last() {
                Some(pr) => {
                    let rec = &file.records[pr.record];
                    let mut ignore = BTreeSet::new();
                    if let Some(bytes) = rebuild_parameters(file, rec, &map, &missing, &mut ignore)? {
                        replaced.insert(rec.index, bytes);
                    }
                }
                None => {
                    // After the header record, where readers look for it.
                    let header = &file.records[0];
                    let mut bytes = replaced.remove(&0).unwrap_or_else(|| header.bytes.clone());
                    bytes.extend(new_parameter_record(&file.name(), &missing, header.has_checksum())?);
                    replaced.insert(0, bytes);
                }
            }
        }
    }

    for (index, bytes) in replaced.iter_mut() {
        if *index == 0 {
            continue; // the header record itself is never edited, only followed
        }
        refresh_checksum(file.records[*index].has_checksum(), bytes);
    }
    let mut out = Vec::with_capacity(file.records.iter().map(|r| r.bytes.len()).sum());
    for rec in &file.records {
        match replaced.get(&rec.index) {
            Some(b) => out.extend_from_slice(b),
            None => out.extend_from_slice(&rec.bytes),
        }
    }
    Ok(out)
}

/// Pings whose `id` array decodes with the same scale factor entry: the entry's defining
/// ping (the last scale factors subrecord listing `id`, in that ping or an earlier one) and
/// the byte position of the entry's offset word in that ping's framed record.
struct ScaleGroup {
    defined_at: Option<(usize, usize)>,
    pings: Vec<usize>,
}

fn scale_groups(file: &GsfFile, id: u8) -> Vec<ScaleGroup> {
    let mut groups: Vec<ScaleGroup> = Vec::new();
    let mut current: Option<ScaleGroup> = None;
    for (i, p) in file.pings.iter().enumerate() {
        let header_len = file.records.get(p.record).map_or(8, |r| r.header_len());
        if let Some(pos) = scale_entry(p, header_len, id) {
            groups.extend(current.take());
            current = Some(ScaleGroup { defined_at: Some((i, pos)), pings: Vec::new() });
        }
        if has_scaled_array(p, id) {
            current.get_or_insert(ScaleGroup { defined_at: None, pings: Vec::new() }).pings.push(i);
        }
    }
    groups.extend(current);
    groups
}

/// Where ping `p`'s scale factors subrecords define the entry of array `id` (the last
/// definition): the byte position of the entry's offset word in the framed record, whose
/// framing words are `header_len` bytes. A ping that defines it starts a new scale group.
pub fn scale_entry(p: &Ping, header_len: usize, id: u8) -> Option<usize> {
    let mut entry = None;
    for sub in p.subrecords.iter().filter(|s| s.id == subrecord_id::SCALE_FACTORS) {
        let count = sub.raw.get(..4).map_or(0, |b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize);
        for e in 0..count.min(sub.raw.len().saturating_sub(4) / 12) {
            if sub.raw[4 + 12 * e] == id {
                entry = Some(header_len + sub.content_offset + 4 + 12 * e + 8);
            }
        }
    }
    entry
}

/// Whether ping `p`'s array `id` was decoded (with a scale factor): it belongs to a group.
pub fn has_scaled_array(p: &Ping, id: u8) -> bool {
    p.subrecords.iter().any(|s| s.id == id && s.scale.is_some())
}

/// The bytes per value and scale factor of ping `p`'s array `id` (its last subrecord).
pub fn array_encoding(p: &Ping, id: u8) -> (Option<u8>, Option<ScaleFactor>) {
    p.subrecords.iter().rev().find(|s| s.id == id).map_or((None, None), |s| (s.bytes_per_value, s.scale))
}

/// The smallest and largest of `values`, NaN left out (infinite where none is left).
pub fn value_range(values: &[f64]) -> (f64, f64) {
    // Four running bounds, so that the loop vectorises; a comparison with NaN is false, so
    // NaN never becomes a bound.
    let (mut lo, mut hi) = ([f64::INFINITY; 4], [f64::NEG_INFINITY; 4]);
    let quads = values.chunks_exact(4);
    let rest = quads.remainder();
    for q in quads {
        for k in 0..4 {
            lo[k] = if q[k] < lo[k] { q[k] } else { lo[k] };
            hi[k] = if q[k] > hi[k] { q[k] } else { hi[k] };
        }
    }
    for &v in rest {
        lo[0] = if v < lo[0] { v } else { lo[0] };
        hi[0] = if v > hi[0] { v } else { hi[0] };
    }
    (
        lo[1..].iter().fold(lo[0], |a, &v| if v < a { v } else { a }),
        hi[1..].iter().fold(hi[0], |a, &v| if v > a { v } else { a }),
    )
}

/// The integer offset nearest `sf`'s that makes every value of `values` fit a `width`-byte
/// field at `sf`'s multiplier, if there is one.
fn widened_offset(values: &[f64], width: u8, signed: bool, sf: &ScaleFactor) -> Option<i32> {
    widened_offset_for(value_range(values), width, signed, sf)
}

/// [`widened_offset`] for values spanning `(vmin, vmax)` (from [`value_range`]).
pub fn widened_offset_for((vmin, vmax): (f64, f64), width: u8, signed: bool, sf: &ScaleFactor) -> Option<i32> {
    let (lo, hi) = raw_range(width, signed);
    let (lo, hi) = (lo as f64, hi as f64);
    let m = f64::from(sf.multiplier);
    if !(vmin.is_finite() && vmax.is_finite()) {
        return None;
    }
    // lo ≤ (v + o)·m ≤ hi for every v, kept half a count inside for the rounding.
    let o_min = ((lo + 0.5) / m - vmin).ceil();
    let o_max = ((hi - 0.5) / m - vmax).floor();
    if o_min.partial_cmp(&o_max).is_none_or(|o| o.is_gt()) {
        return None; // no offset, or a NaN
    }
    let o = f64::from(sf.offset).clamp(o_min, o_max);
    (o >= f64::from(i32::MIN) && o <= f64::from(i32::MAX)).then_some(o as i32)
}

/// The error of a group whose values no offset can hold: the first value that did not fit.
pub fn no_offset_error(failure: GsfError) -> GsfError {
    match failure {
        GsfError::ValueOutOfRange { file, ping, record, beam, field, reason, .. } => {
            GsfError::ValueOutOfRange { file, ping, record, beam, field, reason, no_offset_holds: true }
        }
        other => other,
    }
}

/// The values a ping's array will hold: the new ones where given, else the decoded ones.
fn array_values<'a>(
    file: &'a GsfFile,
    spec: &ArraySpec,
    ping: usize,
    new: &BTreeMap<usize, &'a Vec<f64>>,
) -> &'a [f64] {
    if let Some(v) = new.get(&ping) {
        return v;
    }
    let p = &file.pings[ping];
    let old = match spec.id {
        subrecord_id::DEPTH => &p.depth,
        subrecord_id::ACROSS_TRACK => &p.across_track,
        _ => &p.along_track,
    };
    old.as_deref().unwrap_or(&[])
}

/// Encodes the edited pings of one scale factors group; where a value does not fit and
/// `widen`, moves the group's offset (in its defining ping's scale factors subrecord) to one
/// that holds every value of the group and re-encodes every ping of the group with it.
fn encode_group(
    file: &GsfFile,
    spec: &ArraySpec,
    group: &ScaleGroup,
    new: &BTreeMap<usize, &Vec<f64>>,
    widen: bool,
    replaced: &mut BTreeMap<usize, Vec<u8>>,
) -> Result<(), GsfError> {
    if !group.pings.iter().any(|p| new.contains_key(p)) {
        return Ok(());
    }
    let apply = |ping: usize, scale: Option<ScaleFactor>, replaced: &mut BTreeMap<usize, Vec<u8>>| {
        let rec = ping_record(file, ping)?;
        let bytes = replaced.entry(rec.index).or_insert_with(|| rec.bytes.clone());
        apply_array(file, ping, rec, bytes, spec, array_values(file, spec, ping, new), scale)
    };
    // First as stored, on copies of the group's records; keep the first failure to report.
    let mut trial = BTreeMap::new();
    let mut failure = None;
    for &ping in group.pings.iter().filter(|p| new.contains_key(p)) {
        let index = file.pings[ping].record;
        if let Some(b) = replaced.get(&index) {
            trial.insert(index, b.clone());
        }
        if let Err(e) = apply(ping, None, &mut trial) {
            failure = Some(e);
            break;
        }
    }
    let Some(failure) = failure else {
        replaced.extend(trial);
        return Ok(());
    };
    let (Some((def_ping, pos)), true, GsfError::ValueOutOfRange { .. }) = (group.defined_at, widen, &failure) else {
        return Err(failure);
    };
    let (Some(width), Some(sf)) = array_encoding(&file.pings[group.pings[0]], spec.id) else {
        return Err(failure);
    };
    if group.pings.iter().any(|&p| array_encoding(&file.pings[p], spec.id) != (Some(width), Some(sf))) {
        return Err(failure);
    }
    let all: Vec<f64> = group.pings.iter().flat_map(|&p| array_values(file, spec, p, new).iter().copied()).collect();
    let Some(offset) = widened_offset(&all, width, spec.signed, &sf) else {
        return Err(no_offset_error(failure));
    };
    let widened = ScaleFactor { offset, ..sf };
    for &ping in &group.pings {
        apply(ping, Some(widened), replaced)?;
    }
    let rec = ping_record(file, def_ping)?;
    let bytes = replaced.entry(rec.index).or_insert_with(|| rec.bytes.clone());
    let slot = bytes
        .get_mut(pos..pos + 4)
        .ok_or_else(|| edit_err(file, format!("ping {def_ping}: scale factor outside the record")))?;
    slot.copy_from_slice(&offset.to_be_bytes());
    Ok(())
}

/// Edits of a ping whose array belongs to no scale factors group (it was not decoded): the
/// error [`apply_array`] gives for it.
fn apply_if_ungrouped(
    file: &GsfFile,
    spec: &ArraySpec,
    ping: usize,
    new: &BTreeMap<usize, &Vec<f64>>,
    replaced: &mut BTreeMap<usize, Vec<u8>>,
) -> Result<(), GsfError> {
    if has_scaled_array(&file.pings[ping], spec.id) {
        return Ok(());
    }
    let rec = ping_record(file, ping)?;
    let bytes = replaced.entry(rec.index).or_insert_with(|| rec.bytes.clone());
    apply_array(file, ping, rec, bytes, spec, new[&ping], None)
}

/// The record of ping `ping`.
fn ping_record(file: &GsfFile, ping: usize) -> Result<&RawRecord, GsfError> {
    let p = file.pings.get(ping).ok_or_else(|| edit_err(file, format!("ping {ping} does not exist")))?;
    file.records.get(p.record).ok_or_else(|| edit_err(file, format!("ping {ping}: record {} missing", p.record)))
}

/// An angle in hundredths of a degree, where an i16 holds it.
fn centi(deg: f64) -> Option<i16> {
    let r = (deg * 100.0).round();
    (deg.is_finite() && r >= f64::from(i16::MIN) && r <= f64::from(i16::MAX)).then_some(r as i16)
}

/// Writes a big-endian i16 at data byte `pos` of a framed record.
fn put_i16(file: &GsfFile, rec: &RawRecord, bytes: &mut [u8], pos: usize, v: i16) -> Result<(), GsfError> {
    let at = rec.header_len() + pos;
    let slot = bytes
        .get_mut(at..at + 2)
        .ok_or_else(|| edit_err(file, format!("record {}: data byte {pos} lies outside the record", rec.index)))?;
    slot.copy_from_slice(&v.to_be_bytes());
    Ok(())
}
