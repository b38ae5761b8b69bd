#!/usr/bin/env python3
"""Writes tests/fixtures/kongsberg/<file>.all.json for the Kongsberg .all files in
shared/data/kongsberg/: the decoding that the Rust .all reader is held to, done here with
`struct` alone, from Kongsberg's "EM Series Multibeam echo sounders, datagram formats"
(document 850-160692).

Framing (every datagram): 4U number of bytes that follow this field; then 1U STX (02h),
1U datagram type, 2U EM model number, 4U date (year*10000 + month*100 + day), 4U time since
midnight in ms, 2U counter, 2U system serial number, the body, 1U ETX (03h) and 2U checksum,
the sum modulo 65536 of the bytes from the type byte up to ETX, ETX not included. STX, ETX
and the checksum of every datagram are checked, and so is the length of each decoded
datagram against its layout: any mismatch raises an exception that names the datagram's
index, type and byte offset. The byte order is found from the first datagram (little-endian
for both files here). Offsets below count from STX (STX = 0, so the body starts at 16).

What is decoded (units and signs as the format states them; values are stored as decoded,
only scaled to metres, degrees and seconds, with the sign as stored):
  times   time_s = (days since 1970-01-01 of the header date * 86400000 + ms) / 1000: UTC
          seconds, one division of the integer milliseconds. For an attitude sample the ms
          are the header time plus the sample's "time in ms since record start".
  XYZ 88 ('X', 88): counter = ping counter. 16 2U heading of vessel at TX time (0.01 deg,
          0-35999, clockwise from north), 18 2U sound speed at transducer (dm/s), 20 4F
          transmit transducer depth re water level at time of ping (m), 24 2U number of beams
          N, 26 2U number of valid detections, 28 4F sampling frequency (Hz), 32 1U scanning
          info, 33 3 spare; then N entries of 20 bytes from 36: +0 4F depth z from the
          transmit transducer, +4 4F acrosstrack y, +8 4F alongtrack x (m; z positive down,
          y positive to starboard, x positive forward, re the transmit transducer depth and
          the active positioning system's horizontal reference point, with heave, roll,
          pitch, sound speed and ray bending applied), +12 2U detection window length
          (samples), +14 1U quality factor (0-254), +15 1S beam incidence angle adjustment
          (0.1 deg), +16 1U detection information (bit 7 set: no valid detection), +17 1S
          real time cleaning information, +18 2S reflectivity (0.1 dB); then 1U spare, ETX,
          checksum: the datagram length is 40 + 20 N.
  Attitude ('A', 65): 16 2U number of entries N; N entries of 12 bytes from 18: +0 2U time
          in ms since record start, +2 2U sensor status (copied from the sensor's sync
          bytes), +4 2S roll (0.01 deg), +6 2S pitch (0.01 deg), +8 2S heave (cm), +10 2U
          heading (0.01 deg); then 1U sensor system descriptor, ETX, checksum: length
          22 + 12 N, the descriptor at 18 + 12 N. Signs as the format gives them: roll
          positive port side up, pitch positive bow up, heave positive downwards (the system
          changes the sign of a sensor's positive-up heave and adds the roll and pitch
          induced lever arm heave at the transmit transducer), heading positive clockwise.
  Network attitude velocity ('n', 110): 16 2U number of entries N, 18 1S sensor system
          descriptor, 19 1U spare; N entries from 20: +0 2U time in ms since record start,
          +2 2S roll, +4 2S pitch (0.01 deg), +6 2S heave (cm), +8 2U heading (0.01 deg),
          +10 1U number of bytes Nd of the input datagram, +11 Nd bytes of the input
          datagram as received; then 1U spare, ETX, checksum. Same units and signs as 65.
  Sensor system descriptor (65: the 1U after the samples; 110: the 1S at 18, written as its
          unsigned byte value 0-255): which sensor the data come from and which of its values
          the system used in real time. Bits 5-4 (mask 30h) give the sensor: in 65, 00 = motion
          sensor number 1, 01 = motion sensor number 2; in 110, 10 = attitude velocity sensor 1
          (UDP5), 11 = attitude velocity sensor 2 (UDP6). Bit 0 set: heading from the sensor is
          active; bit 1 clear: roll active; bit 2 clear: pitch active; bit 3 clear: heave
          active; in 110, bit 6 set (01xx xxxx): velocity from the sensor is active. The value
          is written as stored, not decoded.
  Installation parameters ('I', 73, or 'i', 105): the header counter is the survey line
          number; 16 2U serial number of the second sonar head, then from 18 the ASCII
          parameters ("WLZ=...,SMH=...,...,") up to ETX, trailing NULs removed. Among them:
          APS the active positioning system number, as recorded (counted from 0 by readers
          such as themachinethatgoesping, which take position system APS + 1),
          PnX, PnY, PnZ (n = 1-3) position system n's along, athwart and vertical location (m),
          S1X, S1Y, S1Z the transmit transducer's (sonar head 1's) location (m), MSX, MSY, MSZ
          motion sensor 1's location (m), MSG, MSR, MSP its heading, roll and pitch offsets
          (deg) and MSD its time delay (ms).
  Raw range and angle 78 ('N', 78): counter = ping counter. 16 2U sound speed at
          transducer (dm/s), 18 2U number of transmit sectors Ntx, 20 2U number of receiver
          beams Nrx, 22 2U number of valid detections, 24 4F sampling frequency (Hz), 28 4U
          Dscale; Ntx sector entries of 24 bytes from 32 (2S tilt angle re TX array 0.01 deg,
          2U focus range 0.1 m, 4F signal length s, 4F sector transmit delay s, 4F centre
          frequency Hz, 2U mean absorption 0.01 dB/km, 1U waveform, 1U sector number, 4F
          bandwidth Hz); then Nrx beam entries of 16 bytes: +0 2S beam pointing angle re the
          RX array (0.01 deg, positive to port, not corrected for vessel motion), +2 1U
          transmit sector number, +3 1U detection info, +4 2U detection window length, +6 1U
          quality factor, +7 1S D corr, +8 4F two-way travel time (s), +12 2S reflectivity
          (0.1 dB), +14 1S real time cleaning info, +15 1U spare; then 1U spare, ETX,
          checksum: length 36 + 24 Ntx + 16 Nrx.
  Position ('P', 80): the header counter is the position counter. 16 4S latitude (decimal
          degrees * 20,000,000, negative in the southern hemisphere), 20 4S longitude
          (decimal degrees * 10,000,000, negative in the western hemisphere), 24 2U measure of
          position fix quality (cm), 26 2U speed over ground (cm/s), 28 2U course over ground
          (0.01 deg), 30 2U heading (0.01 deg), 32 1U position system descriptor, 33 1U number
          of bytes Nd of the input datagram, 34 Nd bytes of the position input datagram as
          received (an NMEA sentence such as GGA); then 1U spare only where needed to make the
          datagram size even (Nd even), ETX, checksum: length 37 + Nd, plus 1 where Nd is
          even. Only the time, latitude, longitude and descriptor are kept; latitude and
          longitude are stored as raw / 20,000,000 and raw / 10,000,000 (one division each),
          the sign as stored.
  Position system descriptor (80, the 1U at 32, written as stored, not decoded): bits 1-0
          (mask 03h) give the positioning system, xxxx xx01 = system no 1, xxxx xx10 = no 2,
          xxxx xx11 = no 3; bit 7 set (10xx xxxx or 11xx xxxx): this position system is the
          active one (the format lists only these two patterns, so bit 7 clear marks a system
          that is recorded but not active); bit 6, with bit 7 set, says which time the
          datagram carries: 10xx xxxx = system time has been used, 11xx xxxx = the input
          datagram's time has been used; bit 3 set (xxxx 1xxx): the position may have to be
          derived from the input datagram, which is then in SIMRAD 90 format.

Each JSON holds: "datagrams", the count of each datagram type (key: the type byte in
decimal); "checksums_ok", the datagrams whose checksum was verified (all of them); "pings",
one per XYZ 88 datagram in file order, with its header fields, the fields above, "sums"
(z, y, x as the float32 values widened to double and added in beam order from 0.0, and the
sums of the detection information and quality factor bytes) and, for the first three XYZ 88
datagrams only, every beam's z, y, x, detection information and quality factor ("beams",
else null); "attitude", every sample of every type 65 datagram as [time_s, roll_deg,
pitch_deg, heave_m, heading_deg, sensor status, descriptor]; "network_attitude", every sample
of every type 110 datagram as [time_s, roll_deg, pitch_deg, heave_m, heading_deg,
descriptor] (descriptor: the datagram's sensor system descriptor byte, repeated on each of
its rows); "installation", the text of the first type 73 datagram (else 105) or null;
"installation_position", from that text, a flat object of the keys APS (an integer),
P1X, P1Y, P1Z, P2X, P2Y, P2Z, P3X, P3Y, P3Z, S1X, S1Y, S1Z, MSX, MSY, MSZ, MSG, MSR, MSP and
MSD (floats), each null where the text lacks it (all null with no installation datagram);
"raw_range_angle", per type 78 datagram its ping counter, Nrx and the sums of the
beam pointing angles (deg) and of the two-way travel times (s); "positions", one row per
type 80 datagram in file order, [time_s (from the header date and time), latitude_deg,
longitude_deg, position system descriptor]. Scaled values are raw / 100 (0.01 deg, cm)
and raw / 10 (dm/s).

Run:  python3 scripts/fixtures_all.py  (standard library only)
"""
import json
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data", "kongsberg")
OUT = os.path.join(HERE, "..", "tests", "fixtures", "kongsberg")
FILES = ["EM122_0243.all", "EM2040_Belgica_0077.all"]
READER = "scripts/fixtures_all.py (struct, from the datagram format specification)"
BEAMS_KEPT = 3  # XYZ 88 datagrams whose every beam is written out

STX, ETX = 0x02, 0x03
XYZ88, ATTITUDE, NETATT, INSTALL_U, INSTALL_L, RAWRA78, POSITION = 88, 65, 110, 73, 105, 78, 80
INSTALL_INT_KEYS = ["APS"]
INSTALL_FLOAT_KEYS = [f"P{n}{a}" for n in (1, 2, 3) for a in "XYZ"] + [
    "S1X", "S1Y", "S1Z", "MSX", "MSY", "MSZ", "MSG", "MSR", "MSP", "MSD",
]


class DatagramError(ValueError):
    pass


def days_from_civil(y, m, d):
    """Days from 1970-01-01 to the proleptic Gregorian date y-m-d."""
    y -= m <= 2
    era = (y if y >= 0 else y - 399) // 400
    yoe = y - era * 400
    doy = (153 * (m + (-3 if m > 2 else 9)) + 2) // 5 + d - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    return era * 146097 + doe - 719468


def epoch_ms(date, ms):
    y, md = divmod(date, 10000)
    m, d = divmod(md, 100)
    if not (1 <= m <= 12 and 1 <= d <= 31):
        raise ValueError(f"date {date} is not year*10000 + month*100 + day")
    return days_from_civil(y, m, d) * 86_400_000 + ms


def byte_order(data):
    """'<' or '>': the order in which the first datagram's length lands on its ETX."""
    for bo in "<>":
        if len(data) < 4:
            break
        (n,) = struct.unpack_from(bo + "I", data, 0)
        if 19 <= n <= len(data) - 4 and data[4] == STX and data[4 + n - 3] == ETX:
            return bo
    raise DatagramError("datagram 0 (offset 0): no byte order gives STX 02h and ETX 03h")


def datagrams(data, bo):
    """(index, offset, datagram from STX through the checksum) for each datagram, checked."""
    off, i = 0, 0
    while off < len(data):
        where = f"datagram {i} at byte offset {off}"
        if off + 4 > len(data):
            raise DatagramError(f"{where}: {len(data) - off} bytes left, too few for a length")
        (n,) = struct.unpack_from(bo + "I", data, off)
        typ = data[off + 5] if off + 5 < len(data) else None
        where = f"datagram {i} (type {typ}) at byte offset {off}"
        if n < 19 or off + 4 + n > len(data):
            raise DatagramError(f"{where}: length {n} does not fit the file ({len(data)} bytes)")
        dg = data[off + 4 : off + 4 + n]
        if dg[0] != STX:
            raise DatagramError(f"{where}: STX is {dg[0]:#04x}, not 0x02")
        if dg[n - 3] != ETX:
            raise DatagramError(f"{where}: ETX is {dg[n - 3]:#04x}, not 0x03")
        (stored,) = struct.unpack_from(bo + "H", dg, n - 2)
        computed = sum(dg[1 : n - 3]) & 0xFFFF
        if stored != computed:
            raise DatagramError(f"{where}: checksum {stored} stored, {computed} computed")
        yield i, off, dg
        off += 4 + n
        i += 1


def header(dg, bo):
    _stx, typ, model, date, ms, counter, serial = struct.unpack_from(bo + "BBHIIHH", dg, 0)
    return typ, model, date, ms, counter, serial


def expect_length(dg, want, where):
    if len(dg) != want:
        raise DatagramError(f"{where}: {len(dg)} bytes, its layout says {want}")


def decode_xyz88(dg, bo, where, keep_beams):
    typ, model, date, ms, counter, serial = header(dg, bo)
    heading, ssv, depth, n, valid, _fs = struct.unpack_from(bo + "HHfHHf", dg, 16)
    expect_length(dg, 40 + 20 * n, where)
    z, y, x, det, qf = [], [], [], [], []
    for k in range(n):
        bz, by, bx, _win, q, _iba, di, _clean, _bs = struct.unpack_from(bo + "fffHBbBbh", dg, 36 + 20 * k)
        z.append(bz)
        y.append(by)
        x.append(bx)
        det.append(di)
        qf.append(q)

    def total(values):
        s = 0.0
        for v in values:
            s += v
        return s

    return {
        "time_s": epoch_ms(date, ms) / 1000.0,
        "ping_counter": counter,
        "serial": serial,
        "model": model,
        "heading_deg": heading / 100.0,
        "sound_speed_m_s": ssv / 10.0,
        "tx_transducer_depth_m": depth,
        "number_beams": n,
        "number_valid": valid,
        "sums": {"z_m": total(z), "y_m": total(y), "x_m": total(x), "detection_info": sum(det), "quality_factor": sum(qf)},
        "beams": {"z_m": z, "y_m": y, "x_m": x, "detection_info": det, "quality_factor": qf} if keep_beams else None,
    }


def decode_attitude(dg, bo, where):
    _typ, _model, date, ms, _counter, _serial = header(dg, bo)
    (n,) = struct.unpack_from(bo + "H", dg, 16)
    expect_length(dg, 22 + 12 * n, where)
    t0 = epoch_ms(date, ms)
    descriptor = dg[18 + 12 * n]  # 1U sensor system descriptor, after the samples
    rows = []
    for k in range(n):
        dt, status, roll, pitch, heave, heading = struct.unpack_from(bo + "HHhhhH", dg, 18 + 12 * k)
        rows.append([(t0 + dt) / 1000.0, roll / 100.0, pitch / 100.0, heave / 100.0, heading / 100.0, status, descriptor])
    return rows


def decode_network_attitude(dg, bo, where):
    _typ, _model, date, ms, _counter, _serial = header(dg, bo)
    (n,) = struct.unpack_from(bo + "H", dg, 16)
    descriptor = dg[18]  # 1S sensor system descriptor, kept as its unsigned byte value
    t0 = epoch_ms(date, ms)
    rows, p = [], 20
    for k in range(n):
        if p + 11 > len(dg) - 4:
            raise DatagramError(f"{where}: entry {k} of {n} runs past the end")
        dt, roll, pitch, heave, heading, nd = struct.unpack_from(bo + "HhhhHB", dg, p)
        rows.append([(t0 + dt) / 1000.0, roll / 100.0, pitch / 100.0, heave / 100.0, heading / 100.0, descriptor])
        p += 11 + nd
    expect_length(dg, p + 4, where)  # 1U spare, ETX, checksum
    return rows


def decode_installation(dg):
    return dg[18 : len(dg) - 3].rstrip(b"\x00").decode("latin-1")


def installation_position(text):
    """APS and the position, transducer and motion sensor entries of the installation text."""
    items = {}
    for item in (text or "").split(","):
        key, eq, value = item.partition("=")
        if eq:
            items.setdefault(key.strip(), value.strip())
    out = {}
    for key in INSTALL_INT_KEYS + INSTALL_FLOAT_KEYS:
        value = items.get(key)
        if value is None or value == "":
            out[key] = None
            continue
        try:
            out[key] = int(value) if key in INSTALL_INT_KEYS else float(value)
        except ValueError as e:
            raise DatagramError(f"installation text: {key}={value!r} is not a number") from e
    return out


def decode_position(dg, bo, where):
    _typ, _model, date, ms, _counter, _serial = header(dg, bo)
    lat, lon, _fix, _sog, _cog, _heading, descriptor, nd = struct.unpack_from(bo + "iiHHHHBB", dg, 16)
    expect_length(dg, 37 + nd + (1 if nd % 2 == 0 else 0), where)  # spare only if Nd is even
    return [epoch_ms(date, ms) / 1000.0, lat / 20_000_000.0, lon / 10_000_000.0, descriptor]


def decode_raw_range_angle(dg, bo, where):
    _typ, _model, _date, _ms, counter, _serial = header(dg, bo)
    _ssv, ntx, nrx, _valid, _fs, _dscale = struct.unpack_from(bo + "HHHHfI", dg, 16)
    expect_length(dg, 36 + 24 * ntx + 16 * nrx, where)
    base = 32 + 24 * ntx
    angle, tt = 0.0, 0.0
    for k in range(nrx):
        a, _sector, _det, _win, _q, _dcorr, t, _bs, _clean, _spare = struct.unpack_from(bo + "hBBHBbfhbB", dg, base + 16 * k)
        angle += a / 100.0
        tt += t
    return {"ping_counter": counter, "number_beams": nrx, "sums": {"beam_angle_deg": angle, "travel_time_s": tt}}


def decode_file(path):
    with open(path, "rb") as f:
        data = f.read()
    bo = byte_order(data)
    counts, checked = {}, 0
    pings, attitude, network, installation, raw78, positions = [], [], [], {}, [], []
    for i, off, dg in datagrams(data, bo):
        checked += 1
        typ = dg[1]
        where = f"datagram {i} (type {typ}) at byte offset {off}"
        counts[typ] = counts.get(typ, 0) + 1
        try:
            if typ == XYZ88:
                pings.append(decode_xyz88(dg, bo, where, len(pings) < BEAMS_KEPT))
            elif typ == ATTITUDE:
                attitude.extend(decode_attitude(dg, bo, where))
            elif typ == NETATT:
                network.extend(decode_network_attitude(dg, bo, where))
            elif typ in (INSTALL_U, INSTALL_L):
                installation.setdefault(typ, decode_installation(dg))
            elif typ == RAWRA78:
                raw78.append(decode_raw_range_angle(dg, bo, where))
            elif typ == POSITION:
                positions.append(decode_position(dg, bo, where))
        except DatagramError:
            raise
        except (ValueError, struct.error) as e:
            raise DatagramError(f"{where}: {e}") from e
    text = installation.get(INSTALL_U, installation.get(INSTALL_L))
    return {
        "file": os.path.basename(path),
        "reader": READER,
        "datagrams": {str(t): counts[t] for t in sorted(counts)},
        "checksums_ok": checked,
        "pings": pings,
        "attitude": attitude,
        "network_attitude": network,
        "installation": text,
        "installation_position": installation_position(text),
        "raw_range_angle": raw78,
        "positions": positions,
    }


def main():
    os.makedirs(OUT, exist_ok=True)
    for name in FILES:
        doc = decode_file(os.path.join(DATA, name))
        out = os.path.join(OUT, name + ".json")
        with open(out, "w") as f:
            json.dump(doc, f, separators=(",", ":"), allow_nan=False)
        print(
            f"wrote {out}: {doc['checksums_ok']} datagrams (checksums verified), {len(doc['pings'])} XYZ 88, "
            f"{len(doc['attitude'])} attitude and {len(doc['network_attitude'])} network attitude samples"
        )


if __name__ == "__main__":
    main()
