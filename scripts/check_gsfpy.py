#!/usr/bin/env python3
"""Reads GSF files with libgsf (through gsfpy, `pip install gsfpy`) and prints what it read.

Usage: check_gsfpy.py FILE.gsf [FILE.gsf ...]

Every record of each file is read with gsfRead until libgsf reports the end of the file. Any
other error is printed to stderr, naming the file and the record, and the exit status is 1.
On success stdout holds one JSON object:

    {"files": [{"file": PATH,
                "records": {"<record id>": count, ...},   # the header record not counted
                "pings": [{"depth": [...], "across_track": [...], "along_track": [...],
                           "roll": r, "pitch": p, "heave": h}, ...],  # arrays null if absent
                "attitude_samples": N,
                "parameters": {"KEY": "VALUE", ...}}, ...]}   # processing parameters

Exit status 2: gsfpy is not installed (callers may skip).
"""

import ctypes
import json
import sys

try:
    from gsfpy3_09 import GsfException, open_gsf
except ImportError:
    try:
        from gsfpy import GsfException, open_gsf
    except ImportError:
        print("gsfpy is not installed (pip install gsfpy)", file=sys.stderr)
        sys.exit(2)

GSF_READ_TO_END_OF_FILE = -23
SWATH_BATHYMETRY_PING = 2
PROCESSING_PARAMETERS = 4
ATTITUDE = 12


def array(pointer, n):
    """A ctypes array of doubles as a list, None where libgsf left it unset."""
    if not pointer:
        return None
    return [pointer[i] for i in range(n)]


def read_file(path):
    records = {}
    pings = []
    attitude_samples = 0
    parameters = {}
    count = 0
    with open_gsf(path) as f:
        while True:
            try:
                data_id, rec = f.read()
            except GsfException as e:
                if e.error_code == GSF_READ_TO_END_OF_FILE:
                    break
                raise RuntimeError(f"{path}: record {count + 1} (after the header): libgsf: {e}") from e
            count += 1
            rid = data_id.recordID
            records[str(rid)] = records.get(str(rid), 0) + 1
            if rid == SWATH_BATHYMETRY_PING:
                p = rec.mb_ping
                n = p.number_beams
                pings.append(
                    {
                        "depth": array(p.depth, n),
                        "across_track": array(p.across_track, n),
                        "along_track": array(p.along_track, n),
                        "roll": p.roll,
                        "pitch": p.pitch,
                        "heave": p.heave,
                    }
                )
            elif rid == ATTITUDE:
                attitude_samples += rec.attitude.num_measurements
            elif rid == PROCESSING_PARAMETERS:
                pp = rec.process_parameters
                for i in range(pp.number_parameters):
                    text = ctypes.string_at(pp.param[i]).decode("latin-1")
                    key, _, value = text.partition("=")
                    parameters[key] = value
    return {
        "file": path,
        "records": records,
        "pings": pings,
        "attitude_samples": attitude_samples,
        "parameters": parameters,
    }


def main(paths):
    if not paths:
        print(__doc__, file=sys.stderr)
        return 1
    out = []
    for path in paths:
        try:
            out.append(read_file(path))
        except (RuntimeError, GsfException, OSError) as e:
            print(f"check_gsfpy: {e}", file=sys.stderr)
            return 1
    json.dump({"files": out}, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
