//! Swath bathymetry ping records (id 2): header, scale factors, beam arrays.

use super::records::{Ctx, Reader};
use super::subrecord_id as sid;
use super::{GsfError, Ping, ScaleFactor, ScaleFactors, Subrecord};

/// How one decoded scaled beam array is stored (table 4-3 and sections 4.3.4.4 - 4.3.4.18).
#[derive(Debug, Clone, Copy)]
pub struct ArraySpec {
    pub id: u8,
    pub name: &'static str,
    /// Allowed bytes per value; the first is the default.
    pub sizes: &'static [u8],
    pub signed: bool,
}

pub const DEPTH: ArraySpec = ArraySpec { id: sid::DEPTH, name: "depth", sizes: &[2, 4], signed: false };
pub const ACROSS: ArraySpec = ArraySpec { id: sid::ACROSS_TRACK, name: "across_track", sizes: &[2, 4], signed: true };
pub const ALONG: ArraySpec = ArraySpec { id: sid::ALONG_TRACK, name: "along_track", sizes: &[2, 4], signed: true };
const TRAVEL: ArraySpec = ArraySpec { id: sid::TRAVEL_TIME, name: "travel_time", sizes: &[2, 4], signed: false };
const ANGLE: ArraySpec = ArraySpec { id: sid::BEAM_ANGLE, name: "beam_angle", sizes: &[2], signed: true };
const ANGLE_FWD: ArraySpec =
    ArraySpec { id: sid::BEAM_ANGLE_FORWARD, name: "beam_angle_forward", sizes: &[2], signed: false };

fn spec_for(id: u8) -> Option<ArraySpec> {
    [DEPTH, ACROSS, ALONG, TRAVEL, ANGLE, ANGLE_FWD].into_iter().find(|s| s.id == id)
}

/// Subrecord names for messages (Appendix A.2).
pub fn subrecord_name(id: u8) -> String {
    let known = match id {
        0 => "unknown (0)",
        1 => "depth",
        2 => "across_track",
        3 => "along_track",
        4 => "travel_time",
        5 => "beam_angle",
        6 => "mean_cal_amplitude",
        7 => "mean_rel_amplitude",
        8 => "echo_width",
        9 => "quality_factor",
        10 => "receive_heave",
        11 => "depth_error",
        12 => "across_track_error",
        13 => "along_track_error",
        14 => "nominal_depth",
        15 => "quality_flags",
        16 => "beam_flags",
        17 => "signal_to_noise",
        18 => "beam_angle_forward",
        19 => "vertical_error",
        20 => "horizontal_error",
        21 => "intensity_series",
        22 => "sector_number",
        23 => "detection_info",
        24 => "incident_beam_adj",
        25 => "system_cleaning",
        26 => "doppler_correction",
        27 => "sonar_vert_uncertainty",
        100 => "scale_factors",
        102..=153 | 201..=212 => return format!("sensor_specific ({id})"),
        _ => return format!("unknown subrecord ({id})"),
    };
    known.to_string()
}

fn defined_in_spec(id: u8) -> bool {
    matches!(id, 0..=27 | 100 | 102..=153 | 201..=212)
}

/// Decodes a scale factors subrecord (section 4.3.4.2, figure 4-7) into `table`, replacing
/// the entries it lists.
fn decode_scale_factors(content: &[u8], ctx: &Ctx, table: &mut ScaleFactors) -> Result<(), GsfError> {
    let mut r = Reader::new(content, ctx);
    let count = r.u32("scale factors count")?;
    let need = (count as usize).saturating_mul(12);
    if need > r.remaining() {
        return Err(GsfError::Overrun {
            loc: ctx.loc(),
            field: "scale factors count".into(),
            detail: format!("{count} entries x 12 bytes = {need} bytes (subrecord content is {} bytes)", content.len()),
        });
    }
    for _ in 0..count {
        let w = r.u32("scale factor identifier word")?;
        let multiplier = r.u32("scale factor multiplier")?;
        let offset = r.i32("scale factor offset")?;
        let id = (w >> 24) as u8;
        let compression_flag = ((w >> 16) & 0xFF) as u8;
        table.insert(id, ScaleFactor { compression_flag, multiplier, offset });
    }
    Ok(())
}

/// Bytes per value of a decoded scaled array, following libgsf: the size the subrecord
/// length implies (length / beams) when that size is allowed for the array, else the field
/// size of the compression flag, else the default.
fn value_width(
    spec: &ArraySpec,
    n: usize,
    len: usize,
    sf: &ScaleFactor,
    ctx: &Ctx,
    warnings: &mut Vec<String>,
) -> Result<u8, GsfError> {
    let enc_err =
        |detail: String| GsfError::UnknownScaleEncoding { loc: ctx.loc(), field: spec.name.to_string(), detail };
    if sf.compression_flag & 0x0F != 0 {
        return Err(enc_err(format!(
            "compression flag {:#04x} asks for compression algorithm {} (none is defined)",
            sf.compression_flag,
            sf.compression_flag & 0x0F
        )));
    }
    if sf.multiplier == 0 {
        return Err(enc_err("scale factor multiplier is 0".into()));
    }
    let default = spec.sizes.first().copied().unwrap_or(2);
    if spec.sizes.len() == 1 {
        // Fixed-size arrays ignore the field-size bits, as libgsf does.
        return Ok(default);
    }
    let flag_size = sf
        .field_size()
        .ok_or_else(|| enc_err(format!("compression flag {:#04x} names no defined field size", sf.compression_flag)))?;
    if let Some(q) = len.checked_div(n) {
        if let Ok(k) = u8::try_from(q) {
            if spec.sizes.contains(&k) {
                if q * n != len {
                    warnings.push(format!(
                        "{}: subrecord {} is {len} bytes, not a multiple of {n} beams; using {k} bytes per beam",
                        ctx.loc(),
                        spec.name
                    ));
                }
                return Ok(k);
            }
        }
    }
    match flag_size {
        None => Ok(default),
        Some(k) if spec.sizes.contains(&k) => Ok(k),
        Some(k) => Err(enc_err(format!(
            "compression flag {:#04x} names {k}-byte values, not allowed for {}",
            sf.compression_flag, spec.name
        ))),
    }
}

/// One stored value (`b` is 1, 2 or 4 bytes) as f64.
#[inline(always)]
fn read_value(b: &[u8], signed: bool) -> f64 {
    match (b, signed) {
        (&[x], false) => f64::from(x),
        (&[x], true) => f64::from(x as i8),
        (&[x, y], false) => f64::from(u16::from_be_bytes([x, y])),
        (&[x, y], true) => f64::from(i16::from_be_bytes([x, y])),
        (&[a, b, c, d], false) => f64::from(u32::from_be_bytes([a, b, c, d])),
        (&[a, b, c, d], true) => f64::from(i32::from_be_bytes([a, b, c, d])),
        _ => f64::NAN,
    }
}

/// The stored bytes of the first `n` values of a scaled array, checked against the
/// subrecord's length.
fn array_bytes<'a>(content: &'a [u8], n: usize, width: u8, spec: &ArraySpec, ctx: &Ctx) -> Result<&'a [u8], GsfError> {
    let w = usize::from(width);
    content.get(..n * w).ok_or_else(|| beam_count_error(ctx, spec.name, n, w, content.len()))
}

/// Decodes stored values (`width` bytes each) into physical ones, in `out`'s allocation (its
/// values replaced).
fn decode_values_into(bytes: &[u8], width: u8, signed: bool, sf: &ScaleFactor, mut out: Vec<f64>) -> Vec<f64> {
    out.clear();
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, the one feature the function is compiled for.
        unsafe { decode_values_avx2(bytes, width, signed, sf, &mut out) };
        return out;
    }
    decode_values_any(bytes, width, signed, sf, &mut out);
    out
}

/// [`decode_values_into`] in AVX2's wider registers: the same operations (no FMA), so the same
/// bits, on four values at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn decode_values_avx2(bytes: &[u8], width: u8, signed: bool, sf: &ScaleFactor, out: &mut Vec<f64>) {
    decode_values_any(bytes, width, signed, sf, out)
}

/// Appends the values of `bytes` to `out`.
#[inline(always)]
fn decode_values_any(bytes: &[u8], width: u8, signed: bool, sf: &ScaleFactor, out: &mut Vec<f64>) {
    let m = f64::from(sf.multiplier);
    let o = f64::from(sf.offset);
    let w = usize::from(width);
    // One loop per field type, so that each compiles to a tight loop.
    match (w, signed) {
        (1, false) => out.extend(bytes.iter().map(|&b| read_value(&[b], false) / m - o)),
        (1, true) => out.extend(bytes.iter().map(|&b| read_value(&[b], true) / m - o)),
        (2, false) => out.extend(bytes.chunks_exact(2).map(|c| read_value(&[c[0], c[1]], false) / m - o)),
        (2, true) => out.extend(bytes.chunks_exact(2).map(|c| read_value(&[c[0], c[1]], true) / m - o)),
        (4, false) => out.extend(bytes.chunks_exact(4).map(|c| read_value(&[c[0], c[1], c[2], c[3]], false) / m - o)),
        (4, true) => out.extend(bytes.chunks_exact(4).map(|c| read_value(&[c[0], c[1], c[2], c[3]], true) / m - o)),
        _ => out.extend(bytes.chunks_exact(w.max(1)).map(|c| read_value(c, signed) / m - o)),
    }
}

fn beam_count_error(ctx: &Ctx, name: &str, n: usize, w: usize, len: usize) -> GsfError {
    GsfError::Overrun {
        loc: ctx.loc(),
        field: name.to_string(),
        detail: format!("the ping's beam count {n} x {w} bytes = {} bytes (subrecord holds {len} bytes)", n * w),
    }
}

/// Bytes of the ping header [`read_header`] reads (section 4.3.4.1): 42, and 14 more from
/// version 3 on (height, separation, GPS tide corrector, spare).
fn header_bytes(major: u32) -> usize {
    if major >= 3 {
        56
    } else {
        42
    }
}

/// Decodes the ping header at the start of `r`: a ping of record `record` without its
/// subrecords yet.
fn read_header(r: &mut Reader, major: u32, record: usize) -> Result<Ping, GsfError> {
    let time_sec = r.u32("ping time (seconds)")?;
    let time_nsec = r.u32("ping time (nanoseconds)")?;
    let longitude = f64::from(r.i32("longitude")?) / 1.0e7;
    let latitude = f64::from(r.i32("latitude")?) / 1.0e7;
    let number_beams = r.u16("number of beams")?;
    let center_beam = r.u16("center beam")?;
    let ping_flags = r.u16("ping flags")?;
    let reserved = r.u16("reserved")?;
    let tide_corrector = f64::from(r.i16("tide corrector")?) / 100.0;
    let depth_corrector = f64::from(r.i32("depth corrector")?) / 100.0;
    let heading = f64::from(r.u16("heading")?) / 100.0;
    let pitch = f64::from(r.i16("pitch")?) / 100.0;
    let roll = f64::from(r.i16("roll")?) / 100.0;
    let heave = f64::from(r.i16("heave")?) / 100.0;
    let course = f64::from(r.u16("course")?) / 100.0;
    let speed = f64::from(r.u16("speed")?) / 100.0;
    let (height, separation, gps_tide_corrector) = if major >= 3 {
        let h = f64::from(r.i32("height")?) / 1000.0;
        let s = f64::from(r.i32("separation")?) / 1000.0;
        let g = f64::from(r.i32("GPS tide corrector")?) / 1000.0;
        r.u16("spare")?;
        (Some(h), Some(s), Some(g))
    } else {
        (None, None, None)
    };
    Ok(Ping {
        record,
        time_sec,
        time_nsec,
        time: f64::from(time_sec) + f64::from(time_nsec) / 1e9,
        longitude,
        latitude,
        number_beams,
        center_beam,
        ping_flags,
        reserved,
        tide_corrector,
        depth_corrector,
        heading,
        pitch,
        roll,
        heave,
        course,
        speed,
        height,
        separation,
        gps_tide_corrector,
        has_scale_factors_subrecord: false,
        scale_factors: ScaleFactors::new(),
        depth: None,
        across_track: None,
        along_track: None,
        travel_time: None,
        beam_angle: None,
        beam_angle_forward: None,
        beam_flags: None,
        subrecords: Vec::new(),
    })
}

/// Decodes only the header of a ping record's data (`data` may be cut after the header): a
/// ping without subrecords.
pub fn decode_ping_header(data: &[u8], ctx: &Ctx, major: u32) -> Result<Ping, GsfError> {
    read_header(&mut Reader::new(data, ctx), major, ctx.record)
}

/// One subrecord's framing: where it is and how long its content is.
struct SubrecordHead<'a> {
    id: u8,
    declared_size: u32,
    header_offset: usize,
    content_offset: usize,
    content: &'a [u8],
}

/// The next subrecord of `r`, None when fewer than four bytes (padding) remain.
fn next_subrecord<'a>(r: &mut Reader<'a, '_>, ctx: &Ctx) -> Result<Option<SubrecordHead<'a>>, GsfError> {
    if r.remaining() < 4 {
        return Ok(None);
    }
    let header_offset = r.pos();
    let w = r.u32("subrecord identifier")?;
    let id = (w >> 24) as u8;
    let declared_size = w & 0x00FF_FFFF;
    let mut len = declared_size as usize;
    if id == sid::INTENSITY_SERIES && len >= 4 {
        // libgsf's encoder writes this subrecord's size including its identifier word.
        len -= 4;
    }
    if len > r.remaining() {
        return Err(GsfError::Overrun {
            loc: ctx.loc(),
            field: format!("subrecord {} size", subrecord_name(id)),
            detail: format!(
                "size {declared_size} at data byte {header_offset} ({} bytes left in the record data)",
                r.remaining()
            ),
        });
    }
    let content_offset = r.pos();
    // Cannot fail: the size was checked against what is left.
    let content = r.take(len, "subrecord content")?;
    Ok(Some(SubrecordHead { id, declared_size, header_offset, content_offset, content }))
}

/// Takes a scale factors subrecord's `content` into `table` unless it is `last`, the content
/// of the last one taken: most files repeat the same subrecord in every ping, and taking it
/// again changes nothing (the walk over the scale factors of a 515 MB file went from
/// 137–170 ms to 107–120 ms, `correct` from 0.498 to 0.448 s, medians of nine).
fn take_scale_factors(content: &[u8], ctx: &Ctx, table: &mut ScaleFactors, last: &mut Vec<u8>) -> Result<(), GsfError> {
    if last.is_empty() || content != &last[..] {
        last.clear();
        decode_scale_factors(content, ctx, table)?;
        last.extend_from_slice(content);
    }
    Ok(())
}

/// Takes the scale factors subrecords of a ping record's data into `table`, decoding nothing
/// else: the table in force for the next ping, found without decoding this one. It fails
/// where [`decode_ping`] fails on the framing of the header, subrecords and scale factors.
/// `last`: as [`take_scale_factors`] has it (empty at first).
pub fn advance_scale_factors(
    data: &[u8],
    ctx: &Ctx,
    major: u32,
    table: &mut ScaleFactors,
    last: &mut Vec<u8>,
) -> Result<(), GsfError> {
    let mut r = Reader::new(data, ctx);
    r.take(header_bytes(major), "ping header")?;
    while let Some(sub) = next_subrecord(&mut r, ctx)? {
        if sub.id == sid::SCALE_FACTORS {
            take_scale_factors(sub.content, ctx, table, last)?;
        }
    }
    Ok(())
}

/// What [`decode_ping_reusing`] keeps beyond what every decode checks.
#[derive(Debug, Clone, Copy)]
pub struct Keep {
    /// The values of the beam arrays other than depth, across and along track (travel time,
    /// beam angles); their fields are checked either way.
    pub other_arrays: bool,
    /// [`Subrecord::raw`] of subrecords other than the scale factors, and
    /// [`Ping::scale_factors`].
    pub raw: bool,
}

impl Keep {
    pub const ALL: Keep = Keep { other_arrays: true, raw: true };
}

/// Decodes a ping record's data.  `table` holds the scale factors of the file so far.
pub fn decode_ping(
    data: &[u8],
    ctx: &Ctx,
    major: u32,
    table: &mut ScaleFactors,
    last_scale_factors: &mut Vec<u8>,
    warnings: &mut Vec<String>,
) -> Result<Ping, GsfError> {
    decode_ping_reusing(data, ctx, major, table, last_scale_factors, warnings, Keep::ALL, Recycled::default())
}

/// The allocations of a ping decoded earlier, for [`decode_ping_reusing`]: a stream that
/// decodes pings by the thousand and drops them by the span frees and allocates the same
/// few sizes in bulk, more than glibc's per-thread cache holds. Reusing them took `correct`
/// on 515 MB from 0.570 to 0.519 s (CPU 0.976 → 0.868 s, medians of nine).
#[derive(Debug, Default)]
pub struct Recycled {
    /// Depth, across-track, along-track.
    positions: [Vec<f64>; 3],
    beam_flags: Vec<u8>,
    subrecords: Vec<Subrecord>,
    /// Room for the content of a scale factors subrecord (the first kept content of any).
    scale_factors_raw: Vec<u8>,
}

/// `bytes` in the allocation `room` held (taken from it).
fn refill(room: &mut Vec<u8>, bytes: &[u8]) -> Vec<u8> {
    let mut v = std::mem::take(room);
    v.clear();
    v.extend_from_slice(bytes);
    v
}

impl From<Ping> for Recycled {
    fn from(p: Ping) -> Self {
        let Ping { depth, across_track, along_track, beam_flags, mut subrecords, .. } = p;
        let scale_factors_raw =
            subrecords.iter_mut().find(|s| s.raw.capacity() > 0).map(|s| std::mem::take(&mut s.raw));
        subrecords.clear();
        Recycled {
            positions: [depth, across_track, along_track].map(Option::unwrap_or_default),
            beam_flags: beam_flags.unwrap_or_default(),
            subrecords,
            scale_factors_raw: scale_factors_raw.unwrap_or_default(),
        }
    }
}

/// [`decode_ping`], keeping only what `keep` asks for (the same checks, errors and
/// warnings), in the allocations of `spare`.
#[allow(clippy::too_many_arguments)]
pub fn decode_ping_reusing(
    data: &[u8],
    ctx: &Ctx,
    major: u32,
    table: &mut ScaleFactors,
    last_scale_factors: &mut Vec<u8>,
    warnings: &mut Vec<String>,
    keep: Keep,
    mut spare: Recycled,
) -> Result<Ping, GsfError> {
    let mut r = Reader::new(data, ctx);
    let mut ping = read_header(&mut r, major, ctx.record)?;
    ping.subrecords = spare.subrecords;
    let n = usize::from(ping.number_beams);
    if n == 0 {
        warnings.push(format!("{}: ping has 0 beams", ctx.loc()));
    }

    // Bit `id` set: a decoded array of subrecord id `id` (all below 32) has been seen; a
    // second one replaces the first.
    let mut seen = 0u32;
    // Subrecords follow until fewer than four bytes (padding) remain.
    while let Some(SubrecordHead { id, declared_size, header_offset, content_offset, content }) =
        next_subrecord(&mut r, ctx)?
    {
        let len = content.len();
        let mut sub = Subrecord {
            id,
            declared_size,
            header_offset,
            content_offset,
            len,
            bytes_per_value: None,
            scale: None,
            raw: if id == sid::SCALE_FACTORS {
                refill(&mut spare.scale_factors_raw, content)
            } else if keep.raw {
                content.to_vec()
            } else {
                Vec::new()
            },
        };
        if !defined_in_spec(id) || (id == 0 && len > 0) {
            warnings.push(format!(
                "{}: subrecord id {id} ({len} bytes) is not defined by the specification; kept raw",
                ctx.loc()
            ));
        }
        if id == sid::SCALE_FACTORS {
            take_scale_factors(content, ctx, table, last_scale_factors)?;
            ping.has_scale_factors_subrecord = true;
        } else if id == sid::BEAM_FLAGS {
            let flags = content.get(..n).ok_or_else(|| beam_count_error(ctx, "beam_flags", n, 1, len))?;
            sub.bytes_per_value = Some(1);
            if ping.beam_flags.replace(refill(&mut spare.beam_flags, flags)).is_some() {
                warnings.push(format!("{}: a second beam_flags subrecord", ctx.loc()));
            }
        } else if let Some(spec) = spec_for(id) {
            let sf = *table.get(&id).ok_or_else(|| GsfError::Invalid {
                loc: ctx.loc(),
                field: spec.name.to_string(),
                detail: format!("no scale factors for subrecord id {id} have been seen"),
            })?;
            let width = value_width(&spec, n, len, &sf, ctx, warnings)?;
            let stored = array_bytes(content, n, width, &spec, ctx)?;
            sub.bytes_per_value = Some(width);
            sub.scale = Some(sf);
            let bit = 1u32 << (id % 32);
            if seen & bit != 0 {
                warnings.push(format!("{}: a second {} subrecord", ctx.loc(), spec.name));
            }
            seen |= bit;
            let slot = match id {
                sid::DEPTH => &mut ping.depth,
                sid::ACROSS_TRACK => &mut ping.across_track,
                sid::ALONG_TRACK => &mut ping.along_track,
                sid::TRAVEL_TIME => &mut ping.travel_time,
                sid::BEAM_ANGLE => &mut ping.beam_angle,
                _ => &mut ping.beam_angle_forward,
            };
            let beam_positions = matches!(id, sid::DEPTH | sid::ACROSS_TRACK | sid::ALONG_TRACK);
            if beam_positions || keep.other_arrays {
                let room = match id {
                    sid::DEPTH => std::mem::take(&mut spare.positions[0]),
                    sid::ACROSS_TRACK => std::mem::take(&mut spare.positions[1]),
                    sid::ALONG_TRACK => std::mem::take(&mut spare.positions[2]),
                    _ => Vec::new(),
                };
                *slot = Some(decode_values_into(stored, width, spec.signed, &sf, room));
            }
        }
        ping.subrecords.push(sub);
    }
    if keep.raw {
        ping.scale_factors = table.clone();
    }
    Ok(ping)
}

/// The smallest and largest stored integer of a `width`-byte field.
pub fn raw_range(width: u8, signed: bool) -> (i64, i64) {
    match (width, signed) {
        (1, false) => (0, i64::from(u8::MAX)),
        (1, true) => (i64::from(i8::MIN), i64::from(i8::MAX)),
        (2, false) => (0, i64::from(u16::MAX)),
        (2, true) => (i64::from(i16::MIN), i64::from(i16::MAX)),
        (_, false) => (0, i64::from(u32::MAX)),
        (_, true) => (i64::from(i32::MIN), i64::from(i32::MAX)),
    }
}

/// Why a physical value has no stored integer in its field ([`encode_value`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// NaN or an infinity: no field holds it.
    #[error("value {value} is not finite")]
    NotFinite { value: f64 },
    /// The value lies outside what the field's width, sign and scale factor can hold
    /// (`lowest ..= highest`, physical units).
    #[error(
        "value {value} does not fit: the {width}-byte {} field with multiplier {multiplier} and offset {offset} holds {lowest} .. {highest}",
        if *signed { "signed" } else { "unsigned" }
    )]
    DoesNotFit { value: f64, width: u8, signed: bool, multiplier: u32, offset: i32, lowest: f64, highest: f64 },
}

/// Stored integer for a physical value, or why it does not fit.
#[inline]
pub fn encode_value(v: f64, width: u8, signed: bool, sf: &ScaleFactor) -> Result<i64, EncodeError> {
    let (raw, fits) = stored(v, Field::new(width, signed, sf));
    if fits {
        return Ok(raw as i64);
    }
    Err(encode_error(v, width, signed, sf))
}

/// A field's scale and range, as [`stored`] uses them.
#[derive(Clone, Copy)]
struct Field {
    multiplier: f64,
    offset: f64,
    lo: f64,
    hi: f64,
}

impl Field {
    fn new(width: u8, signed: bool, sf: &ScaleFactor) -> Self {
        let (lo, hi) = raw_range(width, signed);
        Field { multiplier: f64::from(sf.multiplier), offset: f64::from(sf.offset), lo: lo as f64, hi: hi as f64 }
    }
}

/// The stored integer of `v` (rounded, as an f64) and whether it fits the field: the one
/// rule of [`encode_value`] and [`encode_values`].
#[inline(always)]
fn stored(v: f64, f: Field) -> (f64, bool) {
    let raw = round_half_away_below_2_52((v + f.offset) * f.multiplier);
    (raw, v.is_finite() & (raw >= f.lo) & (raw <= f.hi))
}

/// [`encode_value`] and [`put_value`] for every value of `values` at once, into `out` (one
/// `width`-byte field per value), without a branch per value; false where a value does not
/// fit (`out` then holds no promised bytes: [`encode_value`] says which value and why).
pub fn encode_values(values: &[f64], width: u8, signed: bool, sf: &ScaleFactor, out: &mut [u8]) -> bool {
    let f = Field::new(width, signed, sf);
    if out.len() != values.len() * usize::from(width) {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, the one feature the function is compiled for.
        return unsafe { encode_avx2(values, width, f, out) };
    }
    encode_any(values, width, f, out)
}

/// [`encode_any`] in AVX2's wider registers: the same operations (no FMA), so the same
/// bytes, on four values at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn encode_avx2(values: &[f64], width: u8, f: Field, out: &mut [u8]) -> bool {
    encode_any(values, width, f, out)
}

#[inline(always)]
fn encode_any(values: &[f64], width: u8, f: Field, out: &mut [u8]) -> bool {
    match width {
        1 => encode_fixed::<1>(values, f, out),
        2 => encode_fixed::<2>(values, f, out),
        4 => encode_fixed::<4>(values, f, out),
        _ => false,
    }
}

/// `x as i64` for a whole `x` with |x| < 2^51 (any stored integer that fits its field),
/// without the checks of a saturating cast: 1.5·2^52 + x has x's value in its low mantissa
/// bits. Other `x` give some number, never a fault.
#[inline(always)]
fn whole_to_i64(x: f64) -> i64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    ((x + MAGIC).to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64)
}

/// [`encode_values`] for `W`-byte fields.
#[inline(always)]
fn encode_fixed<const W: usize>(values: &[f64], f: Field, out: &mut [u8]) -> bool {
    let mut ok = true;
    for (slot, &v) in out.chunks_exact_mut(W).zip(values) {
        let (raw, fits) = stored(v, f);
        ok &= fits;
        let be = (whole_to_i64(raw) as u32).to_be_bytes();
        slot.copy_from_slice(&be[4 - W..]);
    }
    ok
}

/// Why [`encode_value`] refuses `v`.
#[cold]
fn encode_error(v: f64, width: u8, signed: bool, sf: &ScaleFactor) -> EncodeError {
    if !v.is_finite() {
        return EncodeError::NotFinite { value: v };
    }
    let m = f64::from(sf.multiplier);
    let o = f64::from(sf.offset);
    let (lo, hi) = raw_range(width, signed);
    EncodeError::DoesNotFit {
        value: v,
        width,
        signed,
        multiplier: sf.multiplier,
        offset: sf.offset,
        lowest: lo as f64 / m - o,
        highest: hi as f64 / m - o,
    }
}

const TWO_52: f64 = 4_503_599_627_370_496.0;

/// `x.round()` (halves away from zero) for |x| < 2^52, without a call into libm, which
/// `round` is on x86-64 without SSE4.1, and without a branch, so that loops over values
/// vectorise. Other `x` give a NaN or a number of magnitude at least 2^52, which no stored
/// field holds.
#[inline(always)]
pub fn round_half_away_below_2_52(x: f64) -> f64 {
    let a = x.abs();
    // In [2^52, 2^53) the spacing of f64 is 1: the sum rounds `a` to the nearest whole
    // number, ties to even; both operations are exact otherwise.
    let even = (a + TWO_52) - TWO_52;
    let away = even + f64::from(u8::from(a - even == 0.5));
    away.copysign(x)
}

/// Writes a stored integer big-endian into `out`, which must be `width` bytes long (other
/// lengths are left untouched).
#[inline]
pub fn put_value(out: &mut [u8], raw: i64, width: u8) {
    let be = (raw as u32).to_be_bytes();
    match (width, out) {
        (1, [a]) => *a = be[3],
        (2, [a, b]) => [*a, *b] = [be[2], be[3]],
        (4, [a, b, c, d]) => [*a, *b, *c, *d] = be,
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_is_as_long_as_its_reader_reads() {
        let data = [0u8; 80];
        let ctx = Ctx { file: "f", record: 0, offset: 0 };
        for major in [1, 2, 3, 4] {
            let mut r = Reader::new(&data, &ctx);
            read_header(&mut r, major, 0).unwrap();
            assert_eq!(r.pos(), header_bytes(major), "version {major}");
        }
    }

    /// The dispatched paths (AVX2 where the CPU has it) against the portable ones.
    #[test]
    fn the_wide_paths_give_the_portable_bits() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for (width, signed) in [(1u8, false), (1, true), (2, false), (2, true), (4, false), (4, true)] {
            for multiplier in [1, 100, 1000, 7] {
                let sf = ScaleFactor { compression_flag: 0, multiplier, offset: -3 };
                for n in [0usize, 1, 3, 4, 5, 127, 255] {
                    let bytes: Vec<u8> = (0..n * usize::from(width)).map(|_| next() as u8).collect();
                    // Into a used allocation, as a stream decodes: its old values go.
                    let fast = decode_values_into(&bytes, width, signed, &sf, vec![9.0; 300]);
                    let mut portable = Vec::new();
                    decode_values_any(&bytes, width, signed, &sf, &mut portable);
                    assert_eq!(
                        fast.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        portable.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                    );
                    // Back again: the stored bytes themselves.
                    let f = Field::new(width, signed, &sf);
                    let mut again = vec![0u8; bytes.len()];
                    assert!(encode_values(&fast, width, signed, &sf, &mut again));
                    assert_eq!(again, bytes, "width {width} signed {signed} ×{multiplier} n {n}");
                    // The same bytes and verdict from both paths, with a value out of range.
                    let mut values = fast.clone();
                    if n > 2 {
                        values[n / 2] = 1e12;
                    }
                    let (mut a, mut b) = (vec![0u8; bytes.len()], vec![0u8; bytes.len()]);
                    let ok_a = encode_values(&values, width, signed, &sf, &mut a);
                    let ok_b = encode_any(&values, width, f, &mut b);
                    assert_eq!((ok_a, &a), (ok_b, &b), "width {width} signed {signed} ×{multiplier} n {n}");
                    assert_eq!(ok_a, n <= 2);
                }
            }
        }
    }
}
