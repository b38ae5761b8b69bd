//! Writing a parsed file back with edited beam positions and processing parameters.

use super::ping::{encode_value, put_value, ArraySpec, ACROSS, ALONG, DEPTH};
use super::records::frame_record;
use super::{record_id, write_atomic, GsfError, GsfFile, RawRecord};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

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

/// Formats an angle for a processing parameter the way libgsf writes them, e.g. `+00.00`,
/// `-01.48`, `+359.88` (sign, at least two integer digits, two decimals).
pub fn format_angle_param(degrees: f64) -> String {
    format!("{degrees:+06.2}")
}

fn edit_err(file: &GsfFile, detail: String) -> GsfError {
    GsfError::Edit { file: file.name(), detail }
}

/// Re-encodes one array of one ping in place in `bytes` (the framed record).
fn apply_array(
    file: &GsfFile,
    ping_index: usize,
    rec: &RawRecord,
    bytes: &mut [u8],
    spec: &ArraySpec,
    values: &[f64],
) -> Result<(), GsfError> {
    let ping = file.pings.get(ping_index).ok_or_else(|| edit_err(file, format!("ping {ping_index} does not exist")))?;
    let n = usize::from(ping.number_beams);
    if values.len() != n {
        return Err(edit_err(
            file,
            format!("ping {ping_index}: {} {} values given, the ping has {n} beams", values.len(), spec.name),
        ));
    }
    // The last subrecord with this id is the one whose values were decoded.
    let sub = ping
        .subrecords
        .iter()
        .rev()
        .find(|s| s.id == spec.id)
        .ok_or_else(|| edit_err(file, format!("ping {ping_index} has no {} subrecord", spec.name)))?;
    let (Some(width), Some(sf)) = (sub.bytes_per_value, sub.scale) else {
        return Err(edit_err(file, format!("ping {ping_index}: {} was not decoded", spec.name)));
    };
    let w = usize::from(width);
    let start = rec.header_len() + sub.content_offset;
    for (beam, &v) in values.iter().enumerate() {
        let raw = encode_value(v, width, spec.signed, &sf).map_err(|detail| GsfError::ValueOutOfRange {
            file: file.name(),
            ping: ping_index,
            record: rec.index,
            beam,
            field: spec.name.to_string(),
            detail,
        })?;
        let pos = start + beam * w;
        let slot = bytes.get_mut(pos..pos + w).ok_or_else(|| {
            edit_err(file, format!("ping {ping_index}: {} beam {beam} lies outside the record", spec.name))
        })?;
        put_value(slot, raw, width);
    }
    Ok(())
}

/// Recomputes the checksum word of a framed record in place, when it has one.
fn refresh_checksum(rec: &RawRecord, bytes: &mut [u8]) {
    if rec.has_checksum() {
        let sum = super::checksum(bytes.get(12..).unwrap_or(&[]));
        if let Some(slot) = bytes.get_mut(8..12) {
            slot.copy_from_slice(&sum.to_be_bytes());
        }
    }
}

/// Re-frames a processing parameters record with some values replaced.
fn rebuild_parameters(
    file: &GsfFile,
    rec: &RawRecord,
    replace: &BTreeMap<&str, &str>,
    found: &mut BTreeSet<String>,
) -> Result<Option<Vec<u8>>, GsfError> {
    let Some(pr) = file.processing_parameter_records.iter().find(|p| p.record == rec.index) else {
        return Ok(None);
    };
    if !pr.params.iter().any(|p| replace.contains_key(p.key.as_str())) {
        return Ok(None);
    }
    let prefix = rec
        .body()
        .get(..10)
        .ok_or_else(|| edit_err(file, format!("record {}: processing parameters record too short", rec.index)))?;
    let mut body = prefix.to_vec();
    for p in &pr.params {
        let text: Vec<u8> = match replace.get(p.key.as_str()) {
            Some(v) => {
                found.insert(p.key.clone());
                format!("{}={v}\0", p.key).into_bytes()
            }
            None => p.raw.clone(),
        };
        let len = u16::try_from(text.len())
            .map_err(|_| edit_err(file, format!("processing parameter {} is longer than 65535 bytes", p.key)))?;
        body.extend_from_slice(&len.to_be_bytes());
        body.extend_from_slice(&text);
    }
    Ok(Some(frame_record(rec.id_word, &body, rec.has_checksum())))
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
    let mut replaced: BTreeMap<usize, Vec<u8>> = BTreeMap::new();
    let mut seen = BTreeSet::new();
    for e in edits {
        if !seen.insert(e.ping) {
            return Err(edit_err(file, format!("ping {} is edited twice", e.ping)));
        }
        let ping = file.pings.get(e.ping).ok_or_else(|| edit_err(file, format!("ping {} does not exist", e.ping)))?;
        let rec = file
            .records
            .get(ping.record)
            .ok_or_else(|| edit_err(file, format!("ping {}: record {} missing", e.ping, ping.record)))?;
        let mut bytes = rec.bytes.clone();
        for (spec, values) in [(DEPTH, &e.depth_m), (ACROSS, &e.across_m), (ALONG, &e.along_m)] {
            if let Some(values) = values {
                apply_array(file, e.ping, rec, &mut bytes, &spec, values)?;
            }
        }
        refresh_checksum(rec, &mut bytes);
        replaced.insert(rec.index, bytes);
    }

    if !params.is_empty() {
        let mut map = BTreeMap::new();
        for (k, v) in params {
            if k.is_empty() || k.contains('=') || k.contains('\0') || v.contains('\0') {
                return Err(edit_err(
                    file,
                    format!("processing parameter '{k}={v}': empty key, '=' in the key or NUL"),
                ));
            }
            map.insert(k.as_str(), v.as_str());
        }
        let mut found = BTreeSet::new();
        for rec in &file.records {
            if rec.record_id() != record_id::PROCESSING_PARAMETERS {
                continue;
            }
            if replaced.contains_key(&rec.index) {
                continue;
            }
            if let Some(bytes) = rebuild_parameters(file, rec, &map, &mut found)? {
                replaced.insert(rec.index, bytes);
            }
        }
        if let Some(missing) = map.keys().find(|k| !found.contains(**k)) {
            return Err(edit_err(
                file,
                format!("processing parameter {missing} is in no processing parameters record"),
            ));
        }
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

/// [`encode_with_edits`] then [`write_atomic`] (the crate's `io::write_atomic`: a temporary
/// file in the same directory, synced, renamed over `out`; removed on error) to `out`.
pub fn write_with_edits(
    file: &GsfFile,
    edits: &[PingEdit],
    params: &[(String, String)],
    out: &Path,
) -> Result<(), GsfError> {
    let bytes = encode_with_edits(file, edits, params)?;
    write_atomic(out, &bytes).map_err(|source| GsfError::Io { file: out.display().to_string(), source })
}
