#!/usr/bin/env python3
"""Writes the GDAL fixtures of the report tests (tests/fixtures/gdal/), so the tests need no GDAL.

1. A small terrain grid (ESRI ASCII grid, elevation positive up, metres): a sloping seabed
   with sand waves, across-track ripples like those of a misaligned MRU, sounding noise, and
   empty cells (a hole and a ragged swath edge), and `gdaldem hillshade` of it for several
   lights, written by GDAL itself as ESRI ASCII grids of grey levels.
2. `gdaltransform` of a few latitude/longitude points to UTM.

Needs Debian's gdal-bin (`apt-get install gdal-bin`). Regenerate with
`python3 scripts/fixtures_gdal.py`.
"""

import json
import math
import os
import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "fixtures", "gdal")

COLUMNS, ROWS, CELL = 140, 110, 2.0
X0, Y0 = 512_000.0, 3_374_000.0
NODATA = -9999

# (name, azimuth, altitude, z factor, scale): the report's light first.
LIGHTS = [
    ("az0_alt30_z1_s1", 0.0, 30.0, 1.0, 1.0),
    ("az315_alt45_z3_s1", 315.0, 45.0, 3.0, 1.0),
    ("az125_alt20_z2_s2", 125.0, 20.0, 2.0, 2.0),
    ("az35_alt30_z10_s1", 35.0, 30.0, 10.0, 1.0),
]

UTM_POINTS = [  # (latitude, longitude, EPSG)
    (30.5, 122.8, 32651),
    (30.52, 122.83, 32651),
    (31.2, 121.1, 32651),
    (0.5, 3.0, 32631),
    (-33.9, 18.4, 32734),
    (60.1, 4.9, 32632),
    (-45.0, 170.9, 32759),
]


def terrain():
    state = 12345

    def noise():
        nonlocal state
        state = (state * 6364136223846793005 + 1442695040888963407) % (1 << 64)
        return ((state >> 11) / float(1 << 53)) - 0.5

    rows = []
    for r in range(ROWS):
        y = (ROWS - 1 - r + 0.5) * CELL
        row = []
        for c in range(COLUMNS):
            x = (c + 0.5) * CELL
            across = x - COLUMNS * CELL / 2
            edge = 120.0 + 15.0 * math.sin(2 * math.pi * y / 37.0)
            hole = (x - 90.0) ** 2 + (y - 70.0) ** 2 < 12.0**2
            if abs(across) > edge or hole:
                row.append(None)
                continue
            z = -75.0 - 0.005 * across - 0.001 * y
            z += 0.3 * math.sin(2 * math.pi * (0.5 * y + 0.866 * across) / 140.0)
            z += 0.0025 * across * math.sin(2 * math.pi * y / 80.0)
            z += 0.04 * noise()
            row.append(z)
        rows.append(row)
    return rows


def write_asc(path, rows):
    with open(path, "w") as f:
        f.write(f"ncols {COLUMNS}\nnrows {ROWS}\nxllcorner {X0}\nyllcorner {Y0}\ncellsize {CELL}\n")
        f.write(f"NODATA_value {NODATA}\n")
        for row in rows:
            f.write(" ".join(str(NODATA) if v is None else f"{v:.3f}" for v in row) + "\n")


def main():
    os.makedirs(OUT, exist_ok=True)
    version = subprocess.run(["gdalinfo", "--version"], capture_output=True, text=True, check=True).stdout.strip()
    src = os.path.join(OUT, "terrain.asc")
    write_asc(src, terrain())
    cases = []
    for name, az, alt, z, s in LIGHTS:
        dst = os.path.join(OUT, f"hillshade_{name}.asc")
        cmd = ["gdaldem", "hillshade", "-q", "-of", "AAIGrid", "-az", str(az), "-alt", str(alt), "-z", str(z)]
        cmd += ["-s", str(s), src, dst]
        subprocess.run(cmd, check=True)
        aux = dst + ".aux.xml"
        if os.path.exists(aux):
            os.remove(aux)
        prj = os.path.splitext(dst)[0] + ".prj"
        if os.path.exists(prj):
            os.remove(prj)
        cases.append({"file": os.path.basename(dst), "azimuth_deg": az, "altitude_deg": alt, "z_factor": z, "scale": s})

    utm = []
    for lat, lon, epsg in UTM_POINTS:
        out = subprocess.run(
            ["gdaltransform", "-s_srs", "+proj=longlat +datum=WGS84", "-t_srs", f"EPSG:{epsg}"],
            input=f"{lon} {lat}\n",
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        utm.append({"latitude_deg": lat, "longitude_deg": lon, "epsg": epsg, "easting_m": float(out[0]), "northing_m": float(out[1])})

    with open(os.path.join(OUT, "manifest.json"), "w") as f:
        json.dump({"gdal": version, "input": "terrain.asc", "hillshades": cases, "utm": utm}, f, indent=1)
        f.write("\n")
    print(f"{len(cases)} hillshades and {len(utm)} UTM points from {version} in {os.path.relpath(OUT)}")


if __name__ == "__main__":
    main()
