#!/usr/bin/env python3
"""Writes tests/fixtures/numpy_periodogram.json: periodograms computed by NumPy, the
independent implementation that mrualign::spectrum::periodogram is held to.

The definition (scipy.signal.periodogram's 'density' scaling with a periodic Hann window,
written out in NumPy): P_k = c |rfft(w (x - mean x))_k|^2 / (fs sum w^2), c = 2 except at 0
and at the Nyquist bin of an even length.

Run:  pip install numpy && python3 scripts/fixtures_numpy.py
"""
import json
import os

import numpy as np

rng = np.random.default_rng(20261213)
cases = []
for n, fs in [(2, 1.0), (7, 2.0), (64, 2.0), (101, 0.1667), (512, 2.0), (2400, 2.0)]:
    t = np.arange(n) / fs
    x = 0.3 * np.sin(2 * np.pi * t / 20.0) + 0.1 * np.sin(2 * np.pi * t / 10.0) + 0.05 * rng.standard_normal(n) + 75.0
    x = np.round(x, 12)
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)
    spec = np.fft.rfft(w * (x - x.mean()))
    p = np.abs(spec) ** 2 / (fs * np.sum(w * w))
    c = np.full(p.shape, 2.0)
    c[0] = 1.0
    if n % 2 == 0:
        c[-1] = 1.0
    p *= c
    cases.append({"n": n, "fs": fs, "x": x.tolist(), "freq_hz": np.fft.rfftfreq(n, 1 / fs).tolist(), "power": p.tolist()})

out = os.path.join(os.path.dirname(__file__), "..", "tests", "fixtures", "numpy_periodogram.json")
with open(out, "w") as f:
    json.dump({"numpy_version": np.__version__, "cases": cases}, f)
print(f"wrote {out}: {len(cases)} cases, numpy {np.__version__}")
