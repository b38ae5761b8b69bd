//! Unit tests on small synthetic files built here from the specification's layouts: the
//! builders of those files, shared by the tests of each subject.

use super::*;

mod codec;
mod line_edits;

fn u16b(v: u16) -> [u8; 2] {
    v.to_be_bytes()
}

fn header_body(version: &str) -> Vec<u8> {
    let mut b = version.as_bytes().to_vec();
    b.resize(12, 0);
    b
}

/// A ping header: 56 bytes (GSF >= 3) or 42 bytes.
fn ping_header(n: u16, v3: bool) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1_500_000_000u32.to_be_bytes()); // seconds
    b.extend(250_000_000u32.to_be_bytes()); // nanoseconds
    b.extend((-705_000_000i32).to_be_bytes()); // longitude -70.5
    b.extend(412_500_000i32.to_be_bytes()); // latitude 41.25
    b.extend(u16b(n));
    b.extend(u16b(n / 2)); // center beam
    b.extend(u16b(0x0004)); // ping flags
    b.extend(u16b(0)); // reserved
    b.extend((-12i16).to_be_bytes()); // tide corrector -0.12 m
    b.extend(9999i32.to_be_bytes()); // depth corrector 99.99 (fill)
    b.extend(u16b(35_999)); // heading 359.99
    b.extend((-150i16).to_be_bytes()); // pitch -1.5
    b.extend(250i16.to_be_bytes()); // roll 2.5
    b.extend((-37i16).to_be_bytes()); // heave -0.37 (up)
    b.extend(u16b(18_000)); // course 180
    b.extend(u16b(812)); // speed 8.12 kn
    if v3 {
        b.extend((-21_500i32).to_be_bytes()); // height -21.5
        b.extend(1_250i32.to_be_bytes()); // separation 1.25
        b.extend((-300i32).to_be_bytes()); // GPS tide -0.3
        b.extend(u16b(0)); // spare
    }
    b
}

fn sub(id: u8, content: &[u8]) -> Vec<u8> {
    let mut b = ((u32::from(id) << 24) | content.len() as u32).to_be_bytes().to_vec();
    b.extend_from_slice(content);
    b
}

fn scale_factors(entries: &[(u8, u8, u32, i32)]) -> Vec<u8> {
    let mut b = (entries.len() as u32).to_be_bytes().to_vec();
    for &(id, flag, mult, off) in entries {
        b.extend(((u32::from(id) << 24) | (u32::from(flag) << 16)).to_be_bytes());
        b.extend(mult.to_be_bytes());
        b.extend(off.to_be_bytes());
    }
    sub(100, &b)
}

fn be_values(vals: &[i64], width: usize) -> Vec<u8> {
    let mut b = Vec::new();
    for &v in vals {
        let w = (v as u32).to_be_bytes();
        b.extend_from_slice(&w[4 - width..]);
    }
    b
}

fn file(version: &str, records: &[(u32, Vec<u8>)], with_checksum: bool) -> Vec<u8> {
    let mut out = frame_record(1, &header_body(version), with_checksum);
    for (id, body) in records {
        out.extend(frame_record(*id, body, with_checksum));
    }
    out
}

/// A 3-beam ping with every decoded array, an unknown id 39 and an EM302-specific subrecord.
fn full_ping(v3: bool) -> Vec<u8> {
    let mut b = ping_header(3, v3);
    b.extend(scale_factors(&[
        (1, 0x40, 1000, -1000),
        (2, 0x00, 100, 0),
        (3, 0x20, 100, 0),
        (4, 0x40, 100_000, 0),
        (5, 0x00, 100, 0),
        (16, 0x00, 1, 0),
        (18, 0x00, 100, 90),
    ]));
    b.extend(sub(1, &be_values(&[500, 1000, 70_000], 4)));
    b.extend(sub(2, &be_values(&[-500, 0, 500], 2)));
    b.extend(sub(3, &be_values(&[-1, 2, -3], 2)));
    b.extend(sub(4, &be_values(&[123_456, 1, 99_999], 4)));
    b.extend(sub(5, &be_values(&[-6000, 0, 6000], 2)));
    b.extend(sub(39, &[1, 2, 3, 4, 5]));
    b.extend(sub(16, &[0, 1, 0x20]));
    b.extend(sub(18, &be_values(&[9000, 0, 18_000], 2)));
    b.extend(sub(134, &[9, 8, 7, 6, 5, 4, 3, 2]));
    b
}

fn attitude_body(samples: &[(u16, i16, i16, i16, u16)]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1_500_000_001u32.to_be_bytes());
    b.extend(990_000_000u32.to_be_bytes());
    b.extend(u16b(samples.len() as u16));
    for &(t, p, r, h, hd) in samples {
        b.extend(u16b(t));
        b.extend(p.to_be_bytes());
        b.extend(r.to_be_bytes());
        b.extend(h.to_be_bytes());
        b.extend(u16b(hd));
    }
    b
}

fn params_body(texts: &[&str]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1_500_000_000u32.to_be_bytes());
    b.extend(0u32.to_be_bytes());
    b.extend(u16b(texts.len() as u16));
    for t in texts {
        let mut s = t.as_bytes().to_vec();
        s.push(0);
        b.extend(u16b(s.len() as u16));
        b.extend(s);
    }
    b
}

fn sample_file(with_checksum: bool) -> Vec<u8> {
    file(
        "GSF-v03.09",
        &[
            (4, params_body(&["REFERENCE TIME=1970/001 00:00:00", "APPLIED_MRU_HEADING=+00.00", "NOEQUALS"])),
            (2, full_ping(true)),
            (12, attitude_body(&[(0, 100, -200, 37, 9000), (10, 9900, 9900, 9900, 36_100), (20, -1, 1, 0, 0)])),
            (6, b"comment record kept raw".to_vec()),
            ((5 << 12) | 3, vec![1, 2, 3, 4]),
        ],
        with_checksum,
    )
}

/// xorshift64* for the corruption loops.
fn next(state: &mut u64) -> u64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    state.wrapping_mul(0x2545_F491_4F6C_DD1D)
}
