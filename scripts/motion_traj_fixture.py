#!/usr/bin/env python3
"""Writes tests/fixtures/motion/ruckig_6dof.jsonl: 1,000 random 6-DoF state-to-state cases and
the duration the PyPI package `ruckig` (0.19.4, community version, time-synchronised, no
position limits) computes for each, for tests/motion_traj.rs.

Each line is the `shelfbot traj` input format plus `duration`:
{"q0","v0","a0","q1","v1","a1","vmax","amax","jmax","duration"}. States are drawn so that
|v| <= vmax / 2 and |a| <= amax / 2; draws that ruckig rejects (a state that would
inevitably break a limit) are drawn again.

Usage: /work/.venv-motion/bin/python scripts/motion_traj_fixture.py  (seed 5, deterministic)
"""
import json
import pathlib

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

OUT = pathlib.Path(__file__).resolve().parent.parent / "tests/fixtures/motion/ruckig_6dof.jsonl"


def main():
    rng = np.random.default_rng(5)
    otg = Ruckig(6)
    n = 0
    with OUT.open("w") as f:
        while n < 1000:
            vmax = rng.uniform(0.5, 3.2, 6)
            amax = rng.uniform(0.5, 5.0, 6)
            jmax = rng.uniform(1.0, 20.0, 6)
            rec = {
                "q0": rng.uniform(-3.0, 3.0, 6),
                "v0": rng.uniform(-0.5, 0.5, 6) * vmax,
                "a0": rng.uniform(-0.5, 0.5, 6) * amax,
                "q1": rng.uniform(-3.0, 3.0, 6),
                "v1": rng.uniform(-0.5, 0.5, 6) * vmax,
                "a1": rng.uniform(-0.5, 0.5, 6) * amax,
                "vmax": vmax,
                "amax": amax,
                "jmax": jmax,
            }
            inp = InputParameter(6)
            inp.current_position = list(rec["q0"])
            inp.current_velocity = list(rec["v0"])
            inp.current_acceleration = list(rec["a0"])
            inp.target_position = list(rec["q1"])
            inp.target_velocity = list(rec["v1"])
            inp.target_acceleration = list(rec["a1"])
            inp.max_velocity = list(vmax)
            inp.max_acceleration = list(amax)
            inp.max_jerk = list(jmax)
            traj = Trajectory(6)
            try:
                res = otg.calculate(inp, traj)
            except RuckigError:
                continue  # the drawn target state would inevitably break a limit: draw again
            if res not in (Result.Working, Result.Finished):
                continue
            out = {k: [float(x) for x in v] for k, v in rec.items()}
            out["duration"] = float(traj.duration)
            f.write(json.dumps(out) + "\n")
            n += 1
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
