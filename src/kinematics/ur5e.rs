//! # ur5e: the one UR5e model
//!
//! Owns the UR5e's DH parameters, forward kinematics ([`fk`], [`fk_frames`], [`jacobian`]),
//! the analytic inverse kinematics ([`ik`], [`ik_with_limits`], [`ik_near`]), the numeric
//! damped-least-squares IK ([`ik_numeric_near`]) and the joint limits ([`JointLimits::UR5E`]).
//! Skills plan with it and the simulated arm (`drivers::sim`) moves with it.
//!
//! May depend on: [`crate::math`].
//!
//! The model is the official UR5e DH table (standard DH, `A_i = Rz(q_i) Tz(d_i) Tx(a_i)
//! Rx(alpha_i)`): d1 = 0.1625, a2 = -0.425, a3 = -0.3922, d4 = 0.1333, d5 = 0.0997,
//! d6 = 0.0996 m, alpha = (pi/2, 0, 0, pi/2, -pi/2, 0). Poses are those of the tool flange in the
//! controller's base frame (what `actual_TCP_pose` reports with no TCP offset); the UR pose
//! format `[x, y, z, rx, ry, rz]` is converted by [`crate::math::pose_from_ur`] and
//! [`crate::math::pose_to_ur`]. The same model is in `urdf/ur5e.urdf` for the numeric solver of
//! `skills::motion::numeric`.
//!
//! ## The branch rule
//! The analytic solver finds up to 8 solutions (shoulder, elbow, wrist branches). Every caller
//! picks among them with one rule: each joint is moved by a multiple of 2 pi to the
//! representative nearest the seed (the current joints) inside the limits, solutions without
//! such a representative are dropped, and the rest are sorted by the sum of squared joint
//! differences to the seed, nearest first. [`ik_with_limits`] applies it inside a
//! [`JointLimits`]; [`ik_near`] applies it without limits (for tracking a path, where the
//! controller then checks the limits).
//!
//! ```
//! use shelfbot::kinematics::ur5e;
//! use shelfbot::math::pose_error;
//! // Home (all zeros): the arm lies stretched along -x.
//! let home = ur5e::fk(&[0.0; 6]);
//! let t = home.translation.vector;
//! // x = a2 + a3, y = -(d4 + d6), z = d1 - d5
//! assert!((t.x - (-0.8172)).abs() < 1e-12);
//! assert!((t.y - (-0.2329)).abs() < 1e-12);
//! assert!((t.z - 0.0628).abs() < 1e-12);
//! let q = [0.3, -1.2, 1.4, -1.7, -1.57, 0.2];
//! let sols = ur5e::ik(&ur5e::fk(&q), &q);
//! assert_eq!(sols.len(), 8);
//! assert!(shelfbot::math::joints_max_diff(&sols[0], &q) < 1e-9);
//! for s in &sols {
//!     let (dt, dr) = pose_error(&ur5e::fk(s), &ur5e::fk(&q));
//!     assert!(dt < 1e-9 && dr < 1e-9);
//! }
//! ```

use super::KinematicsError;
use crate::math::{joints_max_diff, wrap_angle, Joints, Pose};
use nalgebra::{
    Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};
use std::f64::consts::{FRAC_PI_2, PI};

/// DH d1 (m).
pub const D1: f64 = 0.1625;
/// DH a2 (m).
pub const A2: f64 = -0.425;
/// DH a3 (m).
pub const A3: f64 = -0.3922;
/// DH d4 (m).
pub const D4: f64 = 0.1333;
/// DH d5 (m).
pub const D5: f64 = 0.0997;
/// DH d6 (m).
pub const D6: f64 = 0.0996;
/// DH a for joints 1..6.
pub const DH_A: [f64; 6] = [0.0, A2, A3, 0.0, 0.0, 0.0];
/// DH d for joints 1..6.
pub const DH_D: [f64; 6] = [D1, 0.0, 0.0, D4, D5, D6];
/// DH alpha for joints 1..6.
pub const DH_ALPHA: [f64; 6] = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];

/// Per-joint limits for positions (rad), velocities (rad/s), accelerations (rad/s^2) and jerks
/// (rad/s^3).
///
/// [`JointLimits::UR5E`] (also [`Default`]) is the UR5e: positions +-2 pi except the elbow
/// +-pi, 180 deg/s per joint. UR publishes no acceleration or jerk limits; we use 1.4 rad/s^2
/// (URScript `movej`'s default `a`) and 5.6 rad/s^3 (the acceleration limit is reached in
/// 0.25 s). This is the one table of the UR5e's joint limits: the skills plan inside it, the
/// `drivers::limits` decorator rejects targets outside it and the simulated controller refuses
/// them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limits.
    pub min_position: Joints,
    /// Upper position limits.
    pub max_position: Joints,
    /// Velocity limits (symmetric).
    pub max_velocity: Joints,
    /// Acceleration limits (symmetric).
    pub max_acceleration: Joints,
    /// Jerk limits (symmetric).
    pub max_jerk: Joints,
}

impl Default for JointLimits {
    fn default() -> Self {
        Self::UR5E
    }
}

/// 2 pi.
const TAU: f64 = 2.0 * PI;

impl JointLimits {
    /// The UR5e's limits (see the type's docs).
    pub const UR5E: JointLimits = JointLimits {
        min_position: [-TAU, -TAU, -PI, -TAU, -TAU, -TAU],
        max_position: [TAU, TAU, PI, TAU, TAU, TAU],
        max_velocity: [PI; 6],
        max_acceleration: [1.4; 6],
        max_jerk: [5.6; 6],
    };

    /// Checks positions against the limits: the first joint (from the base) that is not
    /// finite or lies outside its range is named in the error.
    ///
    /// ```
    /// use shelfbot::kinematics::{JointLimits, KinematicsError};
    /// let l = JointLimits::UR5E;
    /// assert!(l.check_position(&[0.0; 6]).is_ok());
    /// let e = l.check_position(&[0.0, 0.0, 3.5, 0.0, 0.0, 0.0]).unwrap_err();
    /// assert!(matches!(e, KinematicsError::JointOutOfLimit { joint: 2, .. }));
    /// let e = l.check_position(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap_err();
    /// assert!(matches!(e, KinematicsError::NotFinite { joint: 0, .. }));
    /// ```
    pub fn check_position(&self, q: &Joints) -> Result<(), KinematicsError> {
        for (j, &v) in q.iter().enumerate() {
            if !v.is_finite() {
                return Err(KinematicsError::NotFinite { joint: j, value: v });
            }
            if v < self.min_position[j] || v > self.max_position[j] {
                return Err(KinematicsError::JointOutOfLimit {
                    joint: j,
                    value: v,
                    min: self.min_position[j],
                    max: self.max_position[j],
                });
            }
        }
        Ok(())
    }
}

/// A rigid transform as a rotation matrix and a translation (faster to chain than quaternions).
#[derive(Clone, Copy)]
struct Tf {
    r: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Tf {
    fn identity() -> Self {
        Self {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        }
    }
    fn mul(&self, o: &Tf) -> Tf {
        Tf {
            r: self.r * o.r,
            p: self.r * o.p + self.p,
        }
    }
    fn inverse(&self) -> Tf {
        let rt = self.r.transpose();
        Tf {
            r: rt,
            p: -(rt * self.p),
        }
    }
    fn from_pose(p: &Pose) -> Tf {
        Tf {
            r: *p.rotation.to_rotation_matrix().matrix(),
            p: p.translation.vector,
        }
    }
    fn to_pose(self) -> Pose {
        Isometry3::from_parts(
            Translation3::from(self.p),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.r)),
        )
    }
}

fn dh_tf(theta: f64, i: usize) -> Tf {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = DH_SIN_COS_ALPHA[i];
    Tf {
        r: Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca),
        p: Vector3::new(DH_A[i] * ct, DH_A[i] * st, DH_D[i]),
    }
}

/// (sin, cos) of each DH alpha, exact (pi/2 gives exactly 1 and 0).
const DH_SIN_COS_ALPHA: [(f64, f64); 6] = [
    (1.0, 0.0),
    (0.0, 1.0),
    (0.0, 1.0),
    (1.0, 0.0),
    (-1.0, 0.0),
    (0.0, 1.0),
];

/// Forward kinematics: the flange pose in the base frame.
///
/// See the [module docs](self) for an example with the home pose.
pub fn fk(q: &Joints) -> Pose {
    let mut t = Tf::identity();
    for (i, &qi) in q.iter().enumerate() {
        t = t.mul(&dh_tf(qi, i));
    }
    t.to_pose()
}

/// The base frame and the six DH frames after each joint (`frames[6]` is the flange): used for
/// collision capsules.
///
/// ```
/// use shelfbot::kinematics::ur5e;
/// let f = ur5e::fk_frames(&[0.0; 6]);
/// assert!((f[1].translation.vector.z - ur5e::D1).abs() < 1e-12);
/// assert!((f[6].translation.vector - ur5e::fk(&[0.0; 6]).translation.vector).norm() < 1e-12);
/// ```
pub fn fk_frames(q: &Joints) -> [Pose; 7] {
    let mut out = [Isometry3::identity(); 7];
    let mut t = Tf::identity();
    for i in 0..6 {
        t = t.mul(&dh_tf(q[i], i));
        out[i + 1] = t.to_pose();
    }
    out
}

/// Branch of an analytic solution: shoulder (left/right), elbow (up/down), wrist (flip).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Branch {
    /// Shoulder choice, true for the `+asin` root of q1.
    pub shoulder: bool,
    /// Wrist choice: sign of sin(q5) >= 0.
    pub wrist: bool,
    /// Elbow choice: sign of sin(q3) >= 0.
    pub elbow: bool,
}

/// Which analytic branch a configuration lies on (at a singular boundary either side may be
/// reported).
pub fn branch_of(q: &Joints) -> Branch {
    // Shoulder: sign of the wrist centre's offset along the shoulder axis' normal in the base plane.
    let f = fk(q);
    let p05 = f.translation.vector - D6 * (f.rotation * Vector3::z());
    let psi = p05.y.atan2(p05.x);
    let rel = wrap_angle(q[0] - psi);
    Branch {
        shoulder: rel.cos() >= 0.0,
        wrist: q[4].sin() >= 0.0,
        elbow: q[2].sin() >= 0.0,
    }
}

/// Tolerance below which a singular quantity is treated as zero.
const SING_EPS: f64 = 1e-10;

/// Raw analytic solutions (angles wrapped to [-pi, pi), see [`wrap_angle`]), without limit handling.
///
/// Handles the singularities: at a wrist singularity (sin q5 = 0) q6 is taken from `q6_hint`; at
/// the shoulder singularity the two q1 roots coincide; at the elbow singularity the two q3 roots
/// coincide (duplicates are removed by [`ik`]). Returns an empty vector when out of reach.
pub fn ik_raw(pose: &Pose, q6_hint: f64) -> Vec<Joints> {
    let mut out = Vec::with_capacity(8);
    let tf = Tf::from_pose(pose);
    let r = &tf.r;
    let p = tf.p;
    let z6 = Vector3::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]);
    let p05 = p - D6 * z6;
    let rho = p05.x.hypot(p05.y);
    if rho < D4 - SING_EPS || !rho.is_finite() {
        return out;
    }
    let psi = p05.y.atan2(p05.x);
    let phi = if rho <= D4 {
        FRAC_PI_2
    } else {
        (D4 / rho).asin()
    };
    let q1s = [psi + phi, psi + PI - phi];
    let a2a3 = A2 * A3;
    for (si, &q1r) in q1s.iter().enumerate() {
        if si == 1 && (rho - D4).abs() <= SING_EPS {
            break; // shoulder singularity: both roots coincide
        }
        let q1 = wrap_angle(q1r);
        let (s1, c1) = q1.sin_cos();
        let z1 = Vector3::new(s1, -c1, 0.0);
        // z1 expressed in the flange frame: (s5 c6, -s5 s6, c5).
        let w = r.transpose() * z1;
        let s5abs = w.x.hypot(w.y);
        let c5 = w.z;
        for wrist_sign in [1.0, -1.0] {
            let s5 = wrist_sign * s5abs;
            if wrist_sign < 0.0 && s5abs <= SING_EPS {
                break; // wrist singularity: one q5 only
            }
            let q5 = s5.atan2(c5);
            let q6 = if s5abs <= SING_EPS {
                q6_hint
            } else {
                (-w.y / s5).atan2(w.x / s5)
            };
            // T14 = A1^-1 T A6^-1 A5^-1
            let t14 = dh_tf(q1, 0)
                .inverse()
                .mul(&tf)
                .mul(&dh_tf(q6, 5).inverse())
                .mul(&dh_tf(q5, 4).inverse());
            let v = t14.p;
            let (px, py) = (v.x, v.y);
            let c3 = (px * px + py * py - A2 * A2 - A3 * A3) / (2.0 * a2a3);
            if c3.abs() > 1.0 + 1e-9 || !c3.is_finite() {
                continue;
            }
            let c3 = c3.clamp(-1.0, 1.0);
            let s3abs = (1.0 - c3 * c3).max(0.0).sqrt();
            let m14 = &t14.r;
            let q234 = m14[(1, 0)].atan2(m14[(0, 0)]);
            for elbow_sign in [1.0, -1.0] {
                if elbow_sign < 0.0 && s3abs <= SING_EPS {
                    break;
                }
                let s3 = elbow_sign * s3abs;
                let q3 = s3.atan2(c3);
                let q2 = py.atan2(px) - (A3 * s3).atan2(A2 + A3 * c3);
                let q4 = q234 - q2 - q3;
                out.push([
                    q1,
                    wrap_angle(q2),
                    wrap_angle(q3),
                    wrap_angle(q4),
                    wrap_angle(q5),
                    wrap_angle(q6),
                ]);
            }
        }
    }
    out
}

/// Analytic IK within the UR5e limits; see [`ik_with_limits`].
pub fn ik(pose: &Pose, current: &Joints) -> Vec<Joints> {
    ik_with_limits(pose, current, &JointLimits::UR5E)
}

/// All analytic IK solutions of `pose` inside `limits`, nearest to `current` first (the
/// [branch rule](self#the-branch-rule)).
///
/// Each joint of each solution is shifted by a multiple of 2 pi to the representative nearest
/// `current[j]` inside the limits; solutions with a joint that has no representative inside the
/// limits are dropped, and duplicates (at singularities) are removed. Distance is the sum of
/// squared joint differences. An empty result means unreachable (or excluded by the limits); use
/// [`ik_checked`] for a typed error.
///
/// ```
/// use shelfbot::kinematics::{ur5e, JointLimits};
/// let q = [0.3, -1.2, 1.4, -1.7, -1.57, 0.2];
/// let mut elbow_up = JointLimits::UR5E;
/// elbow_up.min_position[2] = 0.0;
/// let sols = ur5e::ik_with_limits(&ur5e::fk(&q), &q, &elbow_up);
/// assert_eq!(sols.len(), 4);
/// assert!(sols.iter().all(|s| s[2] >= 0.0));
/// ```
pub fn ik_with_limits(pose: &Pose, current: &Joints, limits: &JointLimits) -> Vec<Joints> {
    nearest_first(
        ik_raw(pose, current[5]),
        current,
        &limits.min_position,
        &limits.max_position,
    )
}

/// The analytic solution of `pose` nearest to `seed` by the [branch rule](self#the-branch-rule)
/// with no joint limits, or `None` when the pose is out of reach. Meant for tracking a path
/// (moveL, moveJ_IK) from the current joints, where the caller checks the limits of the
/// result; [`ik_numeric_near`] converges to the same solution from a nearby seed.
///
/// ```
/// use shelfbot::kinematics::ur5e;
/// let q = [0.3, -1.2, 1.0, -1.4, -1.5, 0.2];
/// let seed = [0.35, -1.15, 0.95, -1.45, -1.45, 0.25];
/// let sol = ur5e::ik_near(&ur5e::fk(&q), &seed).unwrap();
/// assert!(shelfbot::math::joints_max_diff(&sol, &q) < 1e-9);
/// ```
pub fn ik_near(pose: &Pose, seed: &Joints) -> Option<Joints> {
    let (lo, hi) = ([f64::NEG_INFINITY; 6], [f64::INFINITY; 6]);
    nearest_first(ik_raw(pose, seed[5]), seed, &lo, &hi)
        .first()
        .copied()
}

/// The branch rule: raw solutions moved to their representatives nearest `seed` inside
/// `[lo, hi]`, without duplicates, nearest first.
fn nearest_first(raw: Vec<Joints>, seed: &Joints, lo: &Joints, hi: &Joints) -> Vec<Joints> {
    let mut sols: Vec<(f64, Joints)> = Vec::with_capacity(raw.len());
    'sol: for s in raw {
        let mut q = [0.0; 6];
        for j in 0..6 {
            match nearest_representative(s[j], seed[j], lo[j], hi[j]) {
                Some(v) => q[j] = v,
                None => continue 'sol,
            }
        }
        if sols.iter().any(|(_, o)| joints_max_diff(o, &q) < 1e-9) {
            continue;
        }
        let d: f64 = q.iter().zip(seed).map(|(a, b)| (a - b) * (a - b)).sum();
        sols.push((d, q));
    }
    sols.sort_by(|a, b| a.0.total_cmp(&b.0));
    sols.into_iter().map(|(_, q)| q).collect()
}

/// Like [`ik`] but returns a typed error when the pose is invalid or unreachable.
///
/// ```
/// use shelfbot::kinematics::{ur5e, KinematicsError};
/// let far = shelfbot::math::Pose::translation(2.0, 0.0, 0.5);
/// assert!(matches!(ur5e::ik_checked(&far, &[0.0; 6]), Err(KinematicsError::Unreachable { .. })));
/// ```
pub fn ik_checked(pose: &Pose, current: &Joints) -> Result<Vec<Joints>, KinematicsError> {
    let v = pose.translation.vector;
    if !v.iter().all(|x| x.is_finite()) || !pose.rotation.coords.iter().all(|x| x.is_finite()) {
        return Err(KinematicsError::InvalidInput {
            what: "pose has a non-finite component".into(),
        });
    }
    if !current.iter().all(|x| x.is_finite()) {
        return Err(KinematicsError::InvalidInput {
            what: "current joints have a non-finite component".into(),
        });
    }
    let s = ik(pose, current);
    if s.is_empty() {
        return Err(KinematicsError::Unreachable {
            reason: format!(
                "no UR5e solution within the joint limits for flange at ({:.4}, {:.4}, {:.4}) m",
                v.x, v.y, v.z
            ),
        });
    }
    Ok(s)
}

fn nearest_representative(a: f64, near: f64, lo: f64, hi: f64) -> Option<f64> {
    let k = ((near - a) / TAU).round();
    let best = a + k * TAU;
    let mut cands = [best, best - TAU, best + TAU];
    cands.sort_by(|x, y| (x - near).abs().total_cmp(&(y - near).abs()));
    cands.into_iter().find(|&c| c >= lo && c <= hi)
}

/// The geometric Jacobian of the flange (rows: linear velocity, angular velocity; base frame).
pub fn jacobian(q: &Joints) -> Matrix6<f64> {
    let frames = fk_frames(q);
    let pe = frames[6].translation.vector;
    let mut j = Matrix6::zeros();
    for (i, f) in frames.iter().take(6).enumerate() {
        let z = f.rotation * Vector3::z();
        let lin = z.cross(&(pe - f.translation.vector));
        for r in 0..3 {
            j[(r, i)] = lin[r];
            j[(r + 3, i)] = z[r];
        }
    }
    j
}

/// The 6-vector `[dp; dtheta]` (base frame) that takes `from` to `to`: the error the numeric
/// IK drives to zero.
fn twist_error(from: &Pose, to: &Pose) -> Vector6<f64> {
    let dp = to.translation.vector - from.translation.vector;
    let dr = (to.rotation * from.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Numeric IK near a seed (damped least squares): the joint vector closest (along the Newton
/// path) to `seed` whose flange pose is `target`, or `None` when it does not converge to 1e-10
/// within `max_iter` iterations. A local solver for tracking, where the seed is close; from a
/// nearby seed it finds the solution [`ik_near`] picks.
///
/// ```
/// use shelfbot::kinematics::ur5e;
/// let q = [0.3, -1.2, 1.0, -1.4, -1.5, 0.2];
/// let seed = [0.35, -1.15, 0.95, -1.45, -1.45, 0.25];
/// let sol = ur5e::ik_numeric_near(&ur5e::fk(&q), &seed, 100).expect("converges");
/// assert!(shelfbot::math::joints_max_diff(&sol, &q) < 1e-8);
/// ```
pub fn ik_numeric_near(target: &Pose, seed: &Joints, max_iter: usize) -> Option<Joints> {
    let mut q = *seed;
    let lambda2 = 1e-6;
    for _ in 0..max_iter {
        let e = twist_error(&fk(&q), target);
        if e.norm() < 1e-10 {
            return Some(q);
        }
        let j = jacobian(&q);
        let jjt = j * j.transpose() + Matrix6::identity() * lambda2;
        let y = jjt.lu().solve(&e)?;
        let mut dq = j.transpose() * y;
        // Limit the step so that a far target does not throw the arm around.
        let n = dq.norm();
        if n > 0.5 {
            dq *= 0.5 / n;
        }
        for (qi, d) in q.iter_mut().zip(dq.iter()) {
            *qi += d;
        }
    }
    (twist_error(&fk(&q), target).norm() < 1e-10).then_some(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::pose_error;

    #[test]
    fn wrist_singularity_is_solved() {
        let q = [0.4, -1.0, 1.2, -0.5, 0.0, 0.7];
        let sols = ik(&fk(&q), &q);
        assert!(!sols.is_empty());
        assert!(joints_max_diff(&sols[0], &q) < 1e-9);
        for s in &sols {
            let (dt, dr) = pose_error(&fk(s), &fk(&q));
            assert!(dt < 1e-9 && dr < 1e-9, "{s:?}: {dt} {dr}");
        }
    }

    #[test]
    fn elbow_singularity_is_solved() {
        let q = [0.4, -1.0, 0.0, -0.5, 1.0, 0.7];
        let sols = ik(&fk(&q), &q);
        assert!(joints_max_diff(&sols[0], &q) < 1e-7);
        for s in &sols {
            let (dt, dr) = pose_error(&fk(s), &fk(&q));
            assert!(dt < 1e-9 && dr < 1e-9);
        }
    }

    #[test]
    fn out_of_reach_has_no_solution() {
        assert!(ik(&Pose::translation(1.2, 0.0, 0.2), &[0.0; 6]).is_empty());
        // Inside the shoulder cylinder (rho < d4) is unreachable too.
        assert!(ik(&Pose::translation(0.0, 0.0, 0.5), &[0.0; 6]).is_empty());
    }

    #[test]
    fn home_pose_matches_dh_sums() {
        let p = fk(&[0.0; 6]).translation.vector;
        assert!((p.x - (A2 + A3)).abs() < 1e-12, "{p}");
        assert!((p.y - -(D4 + D6)).abs() < 1e-12, "{p}");
        assert!((p.z - (D1 - D5)).abs() < 1e-12, "{p}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let q = [0.3, -1.2, 1.0, -1.4, -1.5, 0.2];
        let j = jacobian(&q);
        let h = 1e-7;
        for i in 0..6 {
            let mut q2 = q;
            q2[i] += h;
            let d = twist_error(&fk(&q), &fk(&q2)) / h;
            for r in 0..6 {
                assert!((d[r] - j[(r, i)]).abs() < 1e-5, "joint {i} row {r}");
            }
        }
    }

    #[test]
    fn numeric_and_analytic_tracking_agree() {
        // Along a short path the numeric IK and the branch rule pick the same solution.
        let mut q = [0.3, -1.2, 1.0, -1.4, -1.5, 0.2];
        let start = fk(&q);
        for i in 1..=50 {
            let target = start * Pose::translation(0.0, 0.002 * i as f64, 0.001 * i as f64);
            let a = ik_near(&target, &q).expect("analytic");
            let n = ik_numeric_near(&target, &q, 200).expect("numeric");
            assert!(joints_max_diff(&a, &n) < 1e-8, "step {i}: {a:?} vs {n:?}");
            q = a;
        }
    }

    #[test]
    fn ik_near_ignores_limits() {
        // The elbow beyond pi: ik_near keeps tracking (the controller checks limits),
        // ik refuses.
        let q = [0.3, -1.2, 3.3, -1.7, -1.57, 0.2];
        let sol = ik_near(&fk(&q), &q).unwrap();
        assert!(joints_max_diff(&sol, &q) < 1e-9);
        assert!(JointLimits::UR5E.check_position(&sol).is_err());
        assert!(ik(&fk(&q), &q).iter().all(|s| s[2] <= PI));
    }
}
