#!/usr/bin/env python3
"""Writes tests/fixtures/motion/ur5e_ik_ur_analytic_ik.jsonl: 1,000 UR5e poses and the IK answers
of the PyPI package `ur-analytic-ik` (0.1.0.post3), for the cross-check in tests/motion_ik.rs.

Frames: ur-analytic-ik's `ur5e.forward_kinematics` uses the same standard-DH base and flange
frames as shelfbot (home pose flange at (-0.8172, -0.2329, 0.0628), rotation Rx(pi/2)), so no
transform is applied. Each line holds the joints `q` that made the pose, the 4x4 flange
transform `T` (row-major), the pose as UR `[x, y, z, rx, ry, rz]` (rotation vector) and the
package's `solutions` (angles in (-pi, pi]).

Usage: /work/.venv-motion/bin/python scripts/motion_ik_fixture.py  (seed 5, deterministic)
"""
import json
import math
import pathlib

import numpy as np
import ur_analytic_ik as uik

OUT = pathlib.Path(__file__).resolve().parent.parent / "tests/fixtures/motion/ur5e_ik_ur_analytic_ik.jsonl"


def rotvec(R):
    """Rotation matrix -> rotation vector (angle in [0, pi]), robust near 0 and pi."""
    q = np.empty(4)
    tr = np.trace(R)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q[:] = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q[:] = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q[:] = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q[:] = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    if q[0] < 0:
        q = -q
    v = q[1:]
    n = np.linalg.norm(v)
    if n < 1e-300:
        return [0.0, 0.0, 0.0]
    ang = 2 * math.atan2(n, q[0])
    return list(v / n * ang)


def main():
    rng = np.random.default_rng(5)
    lo = np.array([-math.pi] * 6)
    hi = np.array([math.pi] * 6)
    with OUT.open("w") as f:
        for _ in range(1000):
            q = rng.uniform(lo, hi)
            T = np.array(uik.ur5e.forward_kinematics(*q))
            sols = uik.ur5e.inverse_kinematics(T)
            rec = {
                "q": [float(x) for x in q],
                "T": [float(x) for x in T.reshape(-1)],
                "pose": [float(x) for x in T[:3, 3]] + [float(x) for x in rotvec(T[:3, :3])],
                "solutions": [[float(x) for x in s] for s in sols],
            }
            f.write(json.dumps(rec) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
