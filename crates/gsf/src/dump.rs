//! A JSON dump shaped like libgsf's decoding in `shared/data/libgsf/*.json`.

use super::{record_id, GsfFile};
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;

fn opt_array(v: &Option<Vec<f64>>) -> Value {
    match v {
        Some(a) => Value::from(a.clone()),
        None => Value::Null,
    }
}

/// A `serde_json::Value` with the structure and key names of libgsf's JSON:
///
/// ```text
/// { "file": "NAME.gsf",
///   "records": { "<record id>": count, ... },   // every record except the header (id 1),
///                                               // which libgsf's gsfOpen consumes
///   "pings": [ { "time", "latitude", "longitude", "heading", "pitch", "roll", "heave",
///                "depth_corrector", "tide_corrector", "number_beams",
///                "depth", "across_track", "along_track", "travel_time", "beam_angle",
///                "beam_flags" }, ... ],           // arrays are null when the ping lacks them
///   "attitude": [ [time_s, roll, pitch, heave, heading], ... ] }
/// ```
///
/// Everything is in the physical units of [`super::Ping`].  For all decoded fields, serialize
/// [`GsfFile::pings`] itself (the structs implement `serde::Serialize`).
pub fn dump_json(file: &GsfFile) -> Value {
    let name = file.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| file.name());
    let mut counts: BTreeMap<u32, usize> = BTreeMap::new();
    for r in &file.records {
        if r.record_id() != record_id::HEADER {
            *counts.entry(r.record_id()).or_insert(0) += 1;
        }
    }
    let records: Map<String, Value> = counts.into_iter().map(|(k, v)| (k.to_string(), Value::from(v))).collect();
    let pings: Vec<Value> = file
        .pings
        .iter()
        .map(|p| {
            json!({
                "time": p.time,
                "latitude": p.latitude,
                "longitude": p.longitude,
                "heading": p.heading,
                "pitch": p.pitch,
                "roll": p.roll,
                "heave": p.heave,
                "depth_corrector": p.depth_corrector,
                "tide_corrector": p.tide_corrector,
                "number_beams": p.number_beams,
                "depth": opt_array(&p.depth),
                "across_track": opt_array(&p.across_track),
                "along_track": opt_array(&p.along_track),
                "travel_time": opt_array(&p.travel_time),
                "beam_angle": opt_array(&p.beam_angle),
                "beam_flags": match &p.beam_flags {
                    Some(f) => Value::from(f.iter().map(|&b| u64::from(b)).collect::<Vec<_>>()),
                    None => Value::Null,
                },
            })
        })
        .collect();
    let attitude: Vec<Value> =
        file.attitude_samples().map(|s| json!([s.time, s.roll, s.pitch, s.heave, s.heading])).collect();
    json!({
        "file": name,
        "records": records,
        "pings": pings,
        "attitude": attitude,
    })
}
