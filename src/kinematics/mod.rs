//! # kinematics: robot models
//!
//! Robot models: UR5e DH parameters and forward kinematics; depends on nothing.
//!
//! Conventions follow Universal Robots: standard (distal) DH, joint angles in radians, poses in
//! metres, and a TCP pose written as `[x, y, z, rx, ry, rz]` where `(rx, ry, rz)` is the
//! rotation vector (axis times angle, angle in `[0, pi]`), in the robot base frame.
//!
//! ```
//! use shelfbot::kinematics::{ur5e_fk, iso_to_pose};
//! let tcp = iso_to_pose(&ur5e_fk(&[0.0; 6]));
//! assert!((tcp[0] - -0.8172).abs() < 1e-12);
//! assert!((tcp[1] - -0.2329).abs() < 1e-12);
//! assert!((tcp[2] - 0.0628).abs() < 1e-12);
//! ```

use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

/// Six joint angles in radians (base, shoulder, elbow, wrist 1, wrist 2, wrist 3).
pub type Joints = [f64; 6];

/// One row of a standard DH table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhRow {
    /// Link length along x_i (m).
    pub a: f64,
    /// Link offset along z_{i-1} (m).
    pub d: f64,
    /// Link twist about x_i (rad).
    pub alpha: f64,
}

/// The UR5e DH table (Universal Robots' published parameters).
pub const UR5E_DH: [DhRow; 6] = [
    DhRow {
        a: 0.0,
        d: 0.1625,
        alpha: std::f64::consts::FRAC_PI_2,
    },
    DhRow {
        a: -0.425,
        d: 0.0,
        alpha: 0.0,
    },
    DhRow {
        a: -0.3922,
        d: 0.0,
        alpha: 0.0,
    },
    DhRow {
        a: 0.0,
        d: 0.1333,
        alpha: std::f64::consts::FRAC_PI_2,
    },
    DhRow {
        a: 0.0,
        d: 0.0997,
        alpha: -std::f64::consts::FRAC_PI_2,
    },
    DhRow {
        a: 0.0,
        d: 0.0996,
        alpha: 0.0,
    },
];

/// UR5e joint position limits (rad, symmetric): +-2 pi except the elbow, +-pi.
pub const UR5E_JOINT_LIMITS: Joints = [
    2.0 * std::f64::consts::PI,
    2.0 * std::f64::consts::PI,
    std::f64::consts::PI,
    2.0 * std::f64::consts::PI,
    2.0 * std::f64::consts::PI,
    2.0 * std::f64::consts::PI,
];

/// The transform of one DH link for joint angle `theta`: `Rz(theta) Tz(d) Tx(a) Rx(alpha)`.
pub fn dh_link(row: &DhRow, theta: f64) -> Isometry3<f64> {
    let (s, c) = theta.sin_cos();
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), row.alpha);
    Isometry3::from_parts(Translation3::new(row.a * c, row.a * s, row.d), rot)
}

/// The frames of all links: `frames[0]` is the base, `frames[i]` the frame after joint `i`;
/// `frames[6]` is the flange (TCP without a tool offset).
pub fn ur5e_frames(q: &Joints) -> [Isometry3<f64>; 7] {
    let mut frames = [Isometry3::identity(); 7];
    for i in 0..6 {
        frames[i + 1] = frames[i] * dh_link(&UR5E_DH[i], q[i]);
    }
    frames
}

/// UR5e forward kinematics: the flange pose in the base frame.
pub fn ur5e_fk(q: &Joints) -> Isometry3<f64> {
    let mut t = Isometry3::identity();
    for (row, &theta) in UR5E_DH.iter().zip(q.iter()) {
        t *= dh_link(row, theta);
    }
    t
}

/// The geometric Jacobian (rows: linear velocity, angular velocity; base frame).
pub fn ur5e_jacobian(q: &Joints) -> Matrix6<f64> {
    let frames = ur5e_frames(q);
    let pe = frames[6].translation.vector;
    let mut j = Matrix6::zeros();
    for i in 0..6 {
        let z = frames[i].rotation * Vector3::z();
        let p = frames[i].translation.vector;
        let lin = z.cross(&(pe - p));
        for r in 0..3 {
            j[(r, i)] = lin[r];
            j[(r + 3, i)] = z[r];
        }
    }
    j
}

/// The rotation vector (axis times angle, angle in `[0, pi]`) of a rotation.
pub fn rotation_to_axis_angle(r: &UnitQuaternion<f64>) -> Vector3<f64> {
    r.scaled_axis()
}

/// The rotation of a rotation vector.
pub fn axis_angle_to_rotation(v: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*v)
}

/// An isometry as a UR pose `[x, y, z, rx, ry, rz]`.
pub fn iso_to_pose(t: &Isometry3<f64>) -> [f64; 6] {
    let p = t.translation.vector;
    let r = rotation_to_axis_angle(&t.rotation);
    [p.x, p.y, p.z, r.x, r.y, r.z]
}

/// A UR pose `[x, y, z, rx, ry, rz]` as an isometry.
pub fn pose_to_iso(p: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        axis_angle_to_rotation(&Vector3::new(p[3], p[4], p[5])),
    )
}

/// The 6-vector error `[dp; dtheta]` that takes `from` to `to` (base frame).
pub fn pose_error(from: &Isometry3<f64>, to: &Isometry3<f64>) -> Vector6<f64> {
    let dp = to.translation.vector - from.translation.vector;
    let dr = (to.rotation * from.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Numeric IK near a seed (damped least squares): the joint vector closest (along the
/// Newton path) to `seed` whose flange pose is `target`, or `None` when it does not
/// converge to 1e-10 within `max_iter` iterations. Meant for tracking (moveL, servoL), where
/// the seed is close; it is not a global solver.
pub fn ur5e_ik_near(target: &Isometry3<f64>, seed: &Joints, max_iter: usize) -> Option<Joints> {
    let mut q = *seed;
    let lambda2 = 1e-6;
    for _ in 0..max_iter {
        let e = pose_error(&ur5e_fk(&q), target);
        if e.norm() < 1e-10 {
            return Some(q);
        }
        let j = ur5e_jacobian(&q);
        let jjt = j * j.transpose() + Matrix6::identity() * lambda2;
        let y = jjt.lu().solve(&e)?;
        let mut dq = j.transpose() * y;
        // Limit the step so that a far target does not throw the arm around.
        let n = dq.norm();
        if n > 0.5 {
            dq *= 0.5 / n;
        }
        for i in 0..6 {
            q[i] += dq[i];
        }
    }
    let e = pose_error(&ur5e_fk(&q), target);
    (e.norm() < 1e-10).then_some(q)
}

/// Wraps an angle to `[-pi, pi)`.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    (a + PI).rem_euclid(2.0 * PI) - PI
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    #[test]
    fn home_pose_matches_dh_sums() {
        let t = ur5e_fk(&[0.0; 6]);
        let p = t.translation.vector;
        assert!((p.x - (-0.425 - 0.3922)).abs() < 1e-12, "{p}");
        assert!((p.y - -(0.1333 + 0.0996)).abs() < 1e-12, "{p}");
        assert!((p.z - (0.1625 - 0.0997)).abs() < 1e-12, "{p}");
    }

    #[test]
    fn axis_angle_round_trip() {
        for v in [
            [0.1, -0.2, 0.3],
            [0.0, 3.1, 0.04],
            [0.0, 0.0, 0.0],
            [-1.0, 0.5, 0.2],
        ] {
            let r = axis_angle_to_rotation(&Vector3::from(v));
            let back = rotation_to_axis_angle(&r);
            for i in 0..3 {
                assert!((back[i] - v[i]).abs() < 1e-12, "{v:?} -> {back}");
            }
        }
        let p = [0.3, -0.4, 0.2, 0.0, 3.1, 0.04];
        let back = iso_to_pose(&pose_to_iso(&p));
        for i in 0..6 {
            assert!((back[i] - p[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let q = [0.3, -1.2, 1.0, -1.4, -1.5, 0.2];
        let j = ur5e_jacobian(&q);
        let h = 1e-7;
        for i in 0..6 {
            let mut q2 = q;
            q2[i] += h;
            let d = pose_error(&ur5e_fk(&q), &ur5e_fk(&q2)) / h;
            for r in 0..6 {
                assert!((d[r] - j[(r, i)]).abs() < 1e-5, "joint {i} row {r}");
            }
        }
    }

    #[test]
    fn ik_near_recovers_a_nearby_configuration() {
        let q = [0.3, -1.2, 1.0, -1.4, -1.5, 0.2];
        let seed = [0.35, -1.15, 0.95, -1.45, -1.45, 0.25];
        let sol = ur5e_ik_near(&ur5e_fk(&q), &seed, 100).expect("converges");
        for i in 0..6 {
            assert!((sol[i] - q[i]).abs() < 1e-8, "{sol:?}");
        }
    }

    #[test]
    fn wrap_angle_range() {
        assert!(
            (wrap_angle(3.0 * std::f64::consts::PI / 2.0) + std::f64::consts::FRAC_PI_2).abs()
                < 1e-12
        );
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-12);
    }
}
