#!/usr/bin/env python3
"""Writes tests/fixtures/perception/haar_dwt2.json: PyWavelets reference values for the Haar
level-1 2-D DWT, used by tests/perception_dwt.rs to check shelfbot's band names and signs.

Run (from the repo root):
    python3 -m venv /work/.venv-perception && /work/.venv-perception/bin/pip install PyWavelets numpy
    /work/.venv-perception/bin/python scripts/perception_dwt_fixture.py
"""
import json
import os

import numpy as np
import pywt

rng = np.random.default_rng(7)
cases = []
for h, w in [(4, 4), (6, 8), (8, 6)]:
    x = rng.uniform(-1.0, 1.0, size=(h, w)).round(4)
    cA, (cH, cV, cD) = pywt.dwt2(x, "haar")
    cases.append(
        {
            "height": h,
            "width": w,
            "x": x.flatten().tolist(),
            # pywt names: cA (approximation), cH (horizontal detail), cV (vertical), cD (diagonal)
            "cA": cA.flatten().tolist(),
            "cH": cH.flatten().tolist(),
            "cV": cV.flatten().tolist(),
            "cD": cD.flatten().tolist(),
        }
    )
out = os.path.join(os.path.dirname(__file__), "..", "tests", "fixtures", "perception", "haar_dwt2.json")
with open(out, "w") as f:
    json.dump({"pywt_version": pywt.__version__, "wavelet": "haar", "cases": cases}, f, indent=1)
print("wrote", os.path.normpath(out))
