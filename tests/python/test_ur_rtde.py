"""Acceptance test: the real ur_rtde 1.6.5 client (a client no one here wrote) drives
`shelfbot mock-ur` on loopback: dashboard, moveJ, moveL, servoJ for 2 s, stopJ, and checks
getActualQ / getActualTCPPose against the targets (1e-4)."""

import math
import sys
import time

import dashboard_client
import rtde_control
import rtde_io
import rtde_receive

HOST = "127.0.0.1"
TOL = 1e-4


def check(label, got, want, tol=TOL):
    err = max(abs(a - b) for a, b in zip(got, want))
    print(f"{label}: max error {err:.2e}")
    if len(got) != len(want) or not err <= tol:
        raise AssertionError(f"{label}: got {list(got)}, want {list(want)} (max error {err})")


def wait_state(rtde_r, timeout=0.5):
    # One receive period is 2 ms; give the receive thread a few.
    t0 = rtde_r.getTimestamp()
    deadline = time.time() + timeout
    while rtde_r.getTimestamp() < t0 + 0.01 and time.time() < deadline:
        time.sleep(0.002)


def main():
    db = dashboard_client.DashboardClient(HOST)
    db.connect()
    assert db.isConnected()
    version = db.polyscopeVersion()
    print("PolyscopeVersion:", version)
    assert version.startswith("5."), version
    print("robotmode:", db.robotmode())
    assert "RUNNING" in db.robotmode()
    assert "NORMAL" in db.safetymode()
    db.powerOn()
    db.brakeRelease()

    t0 = time.time()
    rtde_c = rtde_control.RTDEControlInterface(HOST)
    print(f"RTDEControlInterface up in {time.time() - t0:.2f} s")
    rtde_r = rtde_receive.RTDEReceiveInterface(HOST)
    rtde_i = rtde_io.RTDEIOInterface(HOST)
    assert rtde_c.isConnected() and rtde_r.isConnected()
    assert rtde_c.isProgramRunning()
    print("robot mode", rtde_r.getRobotMode(), "safety mode", rtde_r.getSafetyMode())
    assert rtde_r.getRobotMode() == 7
    assert rtde_r.getSafetyMode() == 1

    # moveJ
    q1 = [0.3, -1.4, 1.3, -1.5, -1.57, 0.2]
    t0 = time.time()
    assert rtde_c.moveJ(q1, 1.05, 1.4), "moveJ failed"
    print(f"moveJ took {time.time() - t0:.2f} s")
    wait_state(rtde_r)
    check("moveJ actual_q", rtde_r.getActualQ(), q1)
    check("moveJ target_q", rtde_r.getTargetQ(), q1)

    # moveL
    target = list(rtde_r.getActualTCPPose())
    target[0] += 0.05
    target[2] -= 0.08
    assert rtde_c.moveL(target, 0.25, 1.2), "moveL failed"
    wait_state(rtde_r)
    check("moveL actual_TCP_pose", rtde_r.getActualTCPPose(), target)

    # servoJ for 2 s at 500 Hz, then servoStop and stopJ
    q = list(rtde_r.getActualQ())
    n = 0
    t_start = time.time()
    while time.time() - t_start < 2.0:
        t_cycle = rtde_c.initPeriod()
        q[0] += 0.0004  # 0.2 rad/s
        q[5] -= 0.0004
        assert rtde_c.servoJ(q, 0.5, 0.5, 0.002, 0.1, 300)
        n += 1
        rtde_c.waitPeriod(t_cycle)
    rtde_c.servoStop()
    rtde_c.stopJ(2.0)
    wait_state(rtde_r, 1.0)
    print(f"servoJ: {n} commands in 2 s")
    check("servoJ actual_q", rtde_r.getActualQ(), q)

    # stopJ during an asynchronous moveJ stops short of the target
    far = list(q)
    far[0] -= 1.0
    assert rtde_c.moveJ(far, 0.5, 1.0, True)
    time.sleep(0.5)
    rtde_c.stopJ(2.0)
    wait_state(rtde_r, 1.0)
    time.sleep(0.1)
    mid = rtde_r.getActualQ()
    assert abs(mid[0] - far[0]) > 0.1, "stopJ did not stop the asynchronous move"
    assert max(abs(v) for v in rtde_r.getActualQd()) < 1e-6, "arm still moving after stopJ"
    print(f"stopJ: stopped {abs(mid[0] - far[0]):.3f} rad short of the target")

    # RTDEIOInterface: a standard digital output round trip
    assert rtde_i.setStandardDigitalOut(3, True)
    time.sleep(0.05)
    assert rtde_r.getDigitalOutState(3), "standard digital out 3 not set"

    rtde_c.stopScript()
    time.sleep(0.1)
    assert not rtde_c.isProgramRunning()
    rtde_i.disconnect()
    rtde_c.disconnect()
    rtde_r.disconnect()
    db.disconnect()
    print("ur_rtde acceptance: OK")


if __name__ == "__main__":
    try:
        main()
    except Exception as e:  # noqa: BLE001
        print("ur_rtde acceptance: FAILED:", e, file=sys.stderr)
        sys.exit(1)
