//! A JSON dump of a Kongsberg file, shaped like the fixtures the tests hold it to
//! (`scripts/fixtures_kmall.py`, from pykmall; `scripts/fixtures_all.py`, from the format
//! specification): every ping's values and beams, every attitude sample, as recorded.

use super::all::AllFile;
use super::kmall::KmallFile;
use serde_json::{json, Map, Value};

fn file_name(name: &str) -> String {
    std::path::Path::new(name).file_name().map_or_else(|| name.to_string(), |n| n.to_string_lossy().into_owned())
}

/// ```text
/// { "file", "datagrams": {"#MRZ": n, …},
///   "pings": [ { "time_s", "ping_counter", "rx_fan_index", "dgm_version", "heading_deg",
///                "tx_transducer_depth_m", "z_water_level_m", "latitude_deg", "longitude_deg",
///                "number_soundings", "number_main",
///                "beams": { "z_m", "y_m", "x_m", "beam_angle_deg", "travel_time_s",
///                           "detection_type" } } ],
///   "attitude": [ [time_s, roll_deg, pitch_deg, heave_m (positive down), heading_deg], … ],
///   "installation": "…" }
/// ```
pub fn kmall_json(file: &KmallFile) -> Value {
    let datagrams: Map<String, Value> = file.datagrams.iter().map(|(k, v)| (k.clone(), Value::from(*v))).collect();
    let pings: Vec<Value> = file
        .pings
        .iter()
        .map(|p| {
            let s = &p.soundings;
            json!({
                "time_s": p.time_s,
                "ping_counter": p.ping_counter,
                "rx_fan_index": p.rx_fan_index,
                "dgm_version": p.dgm_version,
                "heading_deg": p.heading_deg,
                "tx_transducer_depth_m": p.tx_transducer_depth_m,
                "z_water_level_m": p.z_water_level_m,
                "latitude_deg": p.latitude_deg,
                "longitude_deg": p.longitude_deg,
                "number_soundings": s.z_m.len(),
                "number_main": p.number_main,
                "beams": {
                    "z_m": s.z_m, "y_m": s.y_m, "x_m": s.x_m,
                    "beam_angle_deg": s.beam_angle_deg, "travel_time_s": s.travel_time_s,
                    "detection_type": s.detection_type,
                },
            })
        })
        .collect();
    let attitude: Vec<Value> = file
        .attitude
        .iter()
        .map(|(_, a)| json!([a.time_s, a.roll_deg, a.pitch_deg, a.heave_down_m, a.heading_deg]))
        .collect();
    json!({
        "file": file_name(&file.name),
        "datagrams": datagrams,
        "pings": pings,
        "attitude": attitude,
        "installation": file.installation_text,
    })
}

/// ```text
/// { "file", "datagrams": {"88": n, …}, "checksums_ok",
///   "pings": [ { "time_s", "ping_counter", "serial", "model", "heading_deg",
///                "sound_speed_m_s", "tx_transducer_depth_m", "number_beams", "number_valid",
///                "beams": { "z_m", "y_m", "x_m", "detection_info", "quality_factor" } } ],
///   "attitude": [ [time_s, roll_deg, pitch_deg, heave_m (positive down), heading_deg,
///                  status, motion sensor], … ],
///   "network_attitude": [ [time_s, roll_deg, pitch_deg, heave_m, heading_deg, motion sensor], … ],
///   "installation": "…",
///   "raw_range_angle": [ { "ping_counter", "serial", "beam_angle_deg", "travel_time_s" } ],
///   "positions": [ [time_s, latitude_deg, longitude_deg, descriptor], … ] }
/// ```
pub fn all_json(file: &AllFile) -> Value {
    let datagrams: Map<String, Value> = file.datagrams.iter().map(|(k, v)| (k.to_string(), Value::from(*v))).collect();
    let pings: Vec<Value> = file
        .pings
        .iter()
        .map(|p| {
            json!({
                "time_s": p.time_s,
                "ping_counter": p.ping_counter,
                "serial": p.serial,
                "model": p.model,
                "heading_deg": p.heading_deg,
                "sound_speed_m_s": p.sound_speed_m_s,
                "tx_transducer_depth_m": p.tx_transducer_depth_m,
                "number_beams": p.z_m.len(),
                "number_valid": p.number_valid,
                "beams": {
                    "z_m": p.z_m, "y_m": p.y_m, "x_m": p.x_m,
                    "detection_info": p.detection_info, "quality_factor": p.quality_factor,
                },
            })
        })
        .collect();
    let attitude: Vec<Value> = file
        .attitude
        .iter()
        .map(|(s, a, status)| json!([a.time_s, a.roll_deg, a.pitch_deg, a.heave_down_m, a.heading_deg, status, s]))
        .collect();
    let network: Vec<Value> = file
        .network_attitude
        .iter()
        .map(|(s, a)| json!([a.time_s, a.roll_deg, a.pitch_deg, a.heave_down_m, a.heading_deg, s]))
        .collect();
    let raw: Vec<Value> = file
        .raw_range_angle
        .iter()
        .map(|r| {
            json!({
                "ping_counter": r.ping_counter, "serial": r.serial,
                "beam_angle_deg": r.beam_angle_deg, "travel_time_s": r.travel_time_s,
            })
        })
        .collect();
    let positions: Vec<Value> =
        file.positions.iter().map(|p| json!([p.time_s, p.latitude_deg, p.longitude_deg, p.descriptor])).collect();
    json!({
        "file": file_name(&file.name),
        "datagrams": datagrams,
        "checksums_ok": file.checksums_verified,
        "positions": positions,
        "pings": pings,
        "attitude": attitude,
        "network_attitude": network,
        "installation": file.installation_text,
        "raw_range_angle": raw,
    })
}
