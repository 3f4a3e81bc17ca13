//! UR5e analytic IK: exactness on 10,000 random configurations and a cross-check against the
//! PyPI package `ur-analytic-ik` (fixture made by `scripts/motion_ik_fixture.py`).

#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Deserialize;
use shelfbot::kinematics::{ur5e, JointLimits};
use shelfbot::math::{pose_error, pose_from_ur, wrap_angle, Joints, Pose};

fn random_joints(rng: &mut Pcg64Mcg, l: &JointLimits) -> Joints {
    let mut q = [0.0; 6];
    for (j, v) in q.iter_mut().enumerate() {
        *v = rng.random_range(l.min_position[j]..l.max_position[j]);
    }
    q
}

fn wrapped_diff(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| wrap_angle(x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn ik_is_exact_on_10000_random_configurations() {
    let l = JointLimits::default();
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let (mut worst_t, mut worst_r, mut worst_q) = (0.0f64, 0.0f64, 0.0f64);
    let mut total = 0usize;
    for case in 0..10_000 {
        let q = random_joints(&mut rng, &l);
        let pose = ur5e::fk(&q);
        // Ordered around the original: the first solution is the original itself.
        let sols = ur5e::ik(&pose, &q);
        assert!(!sols.is_empty(), "case {case}: no solution for {q:?}");
        total += sols.len();
        for s in &sols {
            let (dt, dr) = pose_error(&ur5e::fk(s), &pose);
            worst_t = worst_t.max(dt);
            worst_r = worst_r.max(dr);
            assert!(
                dt <= 1e-9 && dr <= 1e-9,
                "case {case}: {s:?} off by {dt} m, {dr} rad"
            );
            l.check_position(s).unwrap();
        }
        let d0 = shelfbot::math::joints_max_diff(&sols[0], &q);
        worst_q = worst_q.max(d0);
        assert!(
            d0 <= 1e-6,
            "case {case}: nearest solution {:?} != {q:?}",
            sols[0]
        );
        // Ordered around home: some solution equals the original modulo 2 pi.
        let sols_home = ur5e::ik(&pose, &[0.0; 6]);
        let best = sols_home
            .iter()
            .map(|s| wrapped_diff(s, &q))
            .fold(f64::INFINITY, f64::min);
        assert!(
            best <= 1e-6,
            "case {case}: original not among {sols_home:?}"
        );
    }
    eprintln!(
        "10000 cases, {total} solutions, worst FK error {worst_t:e} m / {worst_r:e} rad, worst original {worst_q:e} rad"
    );
}

#[test]
fn solutions_are_sorted_nearest_first() {
    let mut rng = Pcg64Mcg::seed_from_u64(6);
    let l = JointLimits::default();
    for _ in 0..200 {
        let q = random_joints(&mut rng, &l);
        let cur = random_joints(&mut rng, &l);
        let sols = ur5e::ik(&ur5e::fk(&q), &cur);
        let d: Vec<f64> = sols
            .iter()
            .map(|s| s.iter().zip(&cur).map(|(a, b)| (a - b) * (a - b)).sum())
            .collect();
        assert!(d.windows(2).all(|w| w[0] <= w[1]));
    }
}

#[derive(Deserialize)]
struct Fixture {
    q: Joints,
    #[serde(rename = "T")]
    t: Vec<f64>,
    pose: [f64; 6],
    solutions: Vec<Joints>,
}

#[test]
fn ik_agrees_with_ur_analytic_ik_on_1000_poses() {
    let text = include_str!("fixtures/motion/ur5e_ik_ur_analytic_ik.jsonl");
    let mut n = 0;
    for (i, line) in text.lines().enumerate() {
        let f: Fixture = serde_json::from_str(line).unwrap();
        // Same frames: our FK equals the package's transform.
        let ours = ur5e::fk(&f.q);
        let m = ours.to_homogeneous();
        for r in 0..4 {
            for c in 0..4 {
                assert!(
                    (m[(r, c)] - f.t[r * 4 + c]).abs() < 1e-12,
                    "line {i}: FK differs"
                );
            }
        }
        let pose: Pose = pose_from_ur(&f.pose);
        let (dt, dr) = pose_error(&pose, &ours);
        assert!(
            dt < 1e-12 && dr < 1e-9,
            "line {i}: pose conversion {dt} {dr}"
        );
        // The same solution set (angles compared modulo 2 pi).
        let sols = ur5e::ik(&ours, &[0.0; 6]);
        assert_eq!(sols.len(), f.solutions.len(), "line {i}: solution count");
        for theirs in &f.solutions {
            let best = sols
                .iter()
                .map(|s| wrapped_diff(s, theirs))
                .fold(f64::INFINITY, f64::min);
            assert!(
                best < 1e-8,
                "line {i}: their solution {theirs:?} missing ({best})"
            );
        }
        n += 1;
    }
    assert_eq!(n, 1000);
}
