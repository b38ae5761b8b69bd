#!/usr/bin/env python3
# Reference fixtures for crates/core/src/wavelet/, computed by PyWavelets itself.
#
# Run from the repository root:
#     pip install PyWavelets numpy && python3 scripts/fixtures_pywt.py
# It rewrites tests/fixtures/pywt.json, read by tests/suite/wavelet_pywt.rs.
# The output is deterministic (seeded numpy RNG, fixed case list); re-running
# with the same PyWavelets/numpy versions reproduces the file byte for byte.
#
# "inputs" maps a name to an input series x; each case names its input and holds
# pywt.wavedec(x, w, mode='symmetric', level=L), pywt.waverec of those
# coefficients, and the "approximation" (every detail set to zero, waverec,
# trimmed to len(x)). Levels above pywt.dwt_max_level are included on purpose:
# pywt warns and still computes, and so must we.
import importlib.metadata
import json
import os
import warnings

import numpy as np
import pywt

SEED = 20240611
MODE = "symmetric"
WAVELETS = ["db1", "db2", "db4", "db8"]
BASE_LENGTHS = [1, 7, 8, 15, 64, 101]
LONG_LENGTH = 2400  # stored for db4 only, at two levels, to keep the JSON small
LONG_WAVELET = "db4"
LONG_LEVELS = [3, None]  # None: pywt's max level (8 for 2400 samples and db4)
INPUT_DIGITS = 12  # inputs are rounded to this many significant digits (short JSON)

OUT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures", "pywt.json"
)


def signals(n, rng):
    t = np.arange(n, dtype=np.float64)
    noise = rng.standard_normal(n)
    period = max(n / 3.0, 4.0)
    sine_trend = -40.0 + 0.02 * t + 2.0 * np.sin(2.0 * np.pi * t / period + 0.3)
    step = np.where(t < n // 2, -55.0, -48.5) + 0.05 * rng.standard_normal(n)
    out = []
    for name, x in [("noise", noise), ("sine_trend", sine_trend), ("step", step)]:
        # Round the input first, then feed the rounded values to pywt, so the stored
        # x is exactly what pywt transformed, and its JSON text is short.
        x = np.array([float(f"{v:.{INPUT_DIGITS}g}") for v in x], dtype=np.float64)
        out.append((name, x))
    return out


def levels_for(n, w, wanted):
    max_level = pywt.dwt_max_level(n, pywt.Wavelet(w).dec_len)
    return max_level, sorted({max_level if lv is None else lv for lv in wanted})


def approximation(x, w, level):
    coeffs = pywt.wavedec(x, w, mode=MODE, level=level)
    zeroed = [coeffs[0]] + [np.zeros_like(d) for d in coeffs[1:]]
    return pywt.waverec(zeroed, w, mode=MODE)[: len(x)]


def main():
    rng = np.random.default_rng(SEED)
    random_lengths = [int(v) for v in rng.integers(16, 100, size=3)]
    plan = [(n, WAVELETS, [1, 3, 5, None]) for n in BASE_LENGTHS + random_lengths]
    plan.append((LONG_LENGTH, [LONG_WAVELET], LONG_LEVELS))

    inputs = {}
    cases = []
    for n, wavelets, wanted_levels in plan:
        for signal_name, x in signals(n, rng):
            input_name = f"{signal_name}_n{n}"
            inputs[input_name] = x.tolist()
            for w in wavelets:
                max_level, levels = levels_for(n, w, wanted_levels)
                for level in levels:
                    with warnings.catch_warnings():
                        # "Level value of L is too high": expected for short inputs.
                        warnings.simplefilter("ignore", UserWarning)
                        coeffs = pywt.wavedec(x, w, mode=MODE, level=level)
                        rec = pywt.waverec(coeffs, w, mode=MODE)
                        approx = approximation(x, w, level)
                    cases.append(
                        {
                            "name": f"{input_name}_{w}_L{level}",
                            "input": input_name,
                            "wavelet": w,
                            "level": level,
                            "max_level": max_level,
                            "n": n,
                            "wavedec": [c.tolist() for c in coeffs],
                            "waverec": np.asarray(rec).tolist(),
                            "approximation": np.asarray(approx).tolist(),
                        }
                    )

    doc = {
        "generator": "scripts/fixtures_pywt.py",
        "pywt_version": importlib.metadata.version("PyWavelets"),
        "pywt_module_version": pywt.__version__,
        "numpy_version": np.__version__,
        "mode": MODE,
        "seed": SEED,
        "inputs": inputs,
        "cases": cases,
    }
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(doc, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {len(cases)} cases to {os.path.normpath(OUT)}")


if __name__ == "__main__":
    main()
