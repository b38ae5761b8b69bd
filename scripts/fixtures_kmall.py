#!/usr/bin/env python3
"""Writes tests/fixtures/kongsberg/OS01.kmall.json and eg.kmall.json: the two Kongsberg
.kmall files of shared/data/kongsberg as decoded by pykmall, an independent reader that
mrualign's .kmall reader is held to.

Each fixture holds the count of every datagram type; for every #MRZ datagram in file order
its header time, ping counter, rx fan index, datagram version, heading, transducer depth,
water level, position, sounding counts, the sums of z, y, x, beam angle, two-way travel
time and detection type over its soundings, and (first three #MRZ only) every sounding's
values; every KM binary sample of every #SKM datagram as [time_s, roll_deg, pitch_deg,
heave_m, heading_deg] (sample time, heave positive down as recorded); and the install_txt
of the first #IIP datagram as read (untranslated). Values are the decoded float32/float64
values, not rounded.

Run:  pip install pykmall && python3 scripts/fixtures_kmall.py
"""
import importlib.metadata
import json
import os
from collections import Counter
from functools import reduce

from KMALL.kmall import kmall

here = os.path.dirname(os.path.abspath(__file__))
data = os.path.join(here, "..", "..", "shared", "data", "kongsberg")
outdir = os.path.normpath(os.path.join(here, "..", "tests", "fixtures", "kongsberg"))
reader = "pykmall " + importlib.metadata.version("pykmall")
fields = {"z_m": "z_reRefPoint_m", "y_m": "y_reRefPoint_m", "x_m": "x_reRefPoint_m",
          "beam_angle_deg": "beamAngleReRx_deg", "travel_time_s": "twoWayTravelTime_sec",
          "detection_type": "detectionType"}


def decode(path, beams_for=3):
    """The fixture of one .kmall file: every sounding's values for its first `beams_for`
    #MRZ datagrams (all of them where None)."""
    name = os.path.basename(path)
    k = kmall(path)
    k.index_file()
    # The index names a type as str(bytes), e.g. "b'#MRZ'".
    types = [t[2:-1] for t in k.msgtype]
    offsets = [int(o) for o in k.msgoffset]
    pings, attitude, installation = [], [], None
    for t, offset in zip(types, offsets):
        k.FID.seek(offset)
        if t == "#MRZ":
            dg = k.read_EMdgmMRZ()
            h, cmn, info, rx, s = dg["header"], dg["cmnPart"], dg["pingInfo"], dg["rxInfo"], dg["sounding"]
            # Soundings come as a dict of lists of Python floats / ints.
            n = rx["numSoundingsMaxMain"] + rx["numExtraDetections"]
            assert all(len(s[f]) == n for f in fields.values())
            listed = beams_for is None or len(pings) < beams_for
            pings.append({
                # pykmall's header time, time_sec + time_nanosec / 1e9.
                "time_s": float(h["dgtime"]),
                "ping_counter": int(cmn["pingCnt"]),
                "rx_fan_index": int(cmn["rxFanIndex"]),
                "dgm_version": int(h["dgmVersion"]),
                "heading_deg": float(info["headingVessel_deg"]),
                "tx_transducer_depth_m": float(info["txTransducerDepth_m"]),
                "z_water_level_m": float(info["z_waterLevelReRefPoint_m"]),
                "latitude_deg": float(info["latitude_deg"]),
                "longitude_deg": float(info["longitude_deg"]),
                "number_soundings": n,
                "number_main": int(rx["numSoundingsMaxMain"]),
                # Added left to right in float64 (sum() compensates from Python 3.12 on).
                "sums": {key: reduce(lambda a, b: a + b, s[f], 0) for key, f in fields.items()},
                "beams": {key: list(s[f]) for key, f in fields.items()} if listed else None,
            })
        elif t == "#SKM":
            km = k.read_EMdgmSKM()["sample"]["KMdefault"]
            for i in range(len(km["time_sec"])):
                attitude.append([km["time_sec"][i] + km["time_nanosec"][i] * 1e-9, km["roll_deg"][i],
                                 km["pitch_deg"][i], km["heave_m"][i], km["heading_deg"][i]])
        elif t == "#IIP" and installation is None:
            installation = k.read_EMdgmIIP()["install_txt"]  # translate=False: the text itself
    k.closeFile()
    return {"file": name, "reader": reader, "datagrams": dict(sorted(Counter(types).items())),
            "pings": pings, "attitude": attitude, "installation": installation}


if __name__ == "__main__":
    os.makedirs(outdir, exist_ok=True)
    for name in ["OS01.kmall", "eg.kmall"]:
        fixture = decode(os.path.join(data, name))
        out = os.path.join(outdir, name + ".json")
        with open(out, "w") as f:
            json.dump(fixture, f, allow_nan=False)
        pings = fixture["pings"]
        print(f"wrote {out}: {len(pings)} pings, {sum(p['number_soundings'] for p in pings)} soundings, "
              f"{len(fixture['attitude'])} attitude samples, {os.path.getsize(out)} bytes, {reader}")
