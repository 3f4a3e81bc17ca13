//! rsruckig trajectories against the PyPI `ruckig` package (fixture made by
//! `scripts/motion_traj_fixture.py`): durations, limits at 1 kHz, exact final state.

#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once

use serde::Deserialize;
use shelfbot::skills::motion::trajectory::{plan_move, JointState, MoveRequest};
use shelfbot::skills::motion::{plan_joint_move, JointLimits};

#[derive(Deserialize)]
struct Case {
    q0: [f64; 6],
    v0: [f64; 6],
    a0: [f64; 6],
    q1: [f64; 6],
    v1: [f64; 6],
    a1: [f64; 6],
    vmax: [f64; 6],
    amax: [f64; 6],
    jmax: [f64; 6],
    duration: f64,
}

fn cases() -> Vec<Case> {
    include_str!("fixtures/motion/ruckig_6dof.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn request(c: &Case) -> MoveRequest {
    MoveRequest {
        start: JointState {
            q: c.q0,
            qd: c.v0,
            qdd: c.a0,
        },
        target: JointState {
            q: c.q1,
            qd: c.v1,
            qdd: c.a1,
        },
        max_velocity: c.vmax,
        max_acceleration: c.amax,
        max_jerk: c.jmax,
        position_limits: None,
    }
}

#[test]
fn durations_equal_pip_ruckig_on_1000_cases() {
    let cases = cases();
    assert_eq!(cases.len(), 1000);
    let mut worst = 0.0f64;
    for (i, c) in cases.iter().enumerate() {
        let t = plan_move(&request(c)).unwrap();
        let d = (t.duration() - c.duration).abs();
        worst = worst.max(d);
        assert!(
            d <= 1e-9,
            "case {i}: {} vs ruckig {}",
            t.duration(),
            c.duration
        );
    }
    eprintln!("worst duration difference {worst:e} s");
}

#[test]
fn limits_hold_at_1khz_and_final_state_is_exact() {
    // Ruckig keeps the limits wherever the boundary states allow it. Drawn states may not: with
    // a0 != 0 the velocity inevitably reaches v0 + a0 |a0| / (2 jmax) before it can be braked
    // (likewise towards the target), so those DoFs are exempt from the velocity check only.
    let mut checked = 0;
    for (i, c) in cases().iter().enumerate() {
        let t = plan_move(&request(c)).unwrap();
        let mut vlim = c.vmax;
        for k in 0..6 {
            let peak0 = (c.v0[k] + c.a0[k] * c.a0[k].abs() / (2.0 * c.jmax[k])).abs();
            let peak1 = (c.v1[k] - c.a1[k] * c.a1[k].abs() / (2.0 * c.jmax[k])).abs();
            if peak0 > c.vmax[k] || peak1 > c.vmax[k] {
                vlim[k] = f64::INFINITY;
            } else {
                checked += 1;
            }
        }
        let limits = JointLimits {
            min_position: [-1e9; 6],
            max_position: [1e9; 6],
            max_velocity: vlim,
            max_acceleration: c.amax,
            max_jerk: c.jmax,
        };
        t.check_limits(&limits, 0.001, 1e-9)
            .unwrap_or_else(|e| panic!("case {i}: {e}"));
        let (q, qd, qdd) = t.at_time(t.duration());
        for k in 0..6 {
            assert!(
                (q[k] - c.q1[k]).abs() <= 1e-12,
                "case {i}: q{k} {} vs {}",
                q[k],
                c.q1[k]
            );
            assert!((qd[k] - c.v1[k]).abs() <= 1e-12, "case {i}: v{k}");
            assert!((qdd[k] - c.a1[k]).abs() <= 1e-12, "case {i}: a{k}");
        }
    }
    eprintln!("velocity limit checked on {checked} of 6000 DoF trajectories");
    assert!(checked > 4000, "{checked}");
}

#[test]
fn ur5e_moves_stay_within_ur5e_limits() {
    use rand::{Rng, SeedableRng};
    let l = JointLimits::default();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    for _ in 0..20 {
        let mut q0 = [0.0; 6];
        let mut q1 = [0.0; 6];
        for j in 0..6 {
            q0[j] = rng.random_range(l.min_position[j]..l.max_position[j]);
            q1[j] = rng.random_range(l.min_position[j]..l.max_position[j]);
        }
        let t = plan_joint_move(&q0, &q1, &l).unwrap();
        t.check_limits(&l, 0.001, 1e-9).unwrap();
        assert_eq!(t.end(), q1);
    }
}

/// Regression pins: UR5e rest-to-rest durations at the default limits (v = pi, a = 1.4, j = 5.6),
/// values from pip `ruckig` 0.19.4.
#[test]
fn pinned_ur5e_durations() {
    let l = JointLimits::default();
    let t = plan_joint_move(&[0.0; 6], &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &l).unwrap();
    assert!(
        (t.duration() - 1.9586962448436696).abs() < 1e-9,
        "{}",
        t.duration()
    );
    let t = plan_joint_move(&[0.0; 6], &[3.0, -2.0, 1.0, 0.5, 6.0, -4.0], &l).unwrap();
    assert!(
        (t.duration() - 4.3979340813056735).abs() < 1e-9,
        "{}",
        t.duration()
    );
}
