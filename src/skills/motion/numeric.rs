//! # numeric: IK for any URDF arm through `k`, with random restarts
//!
//! The chain, its forward kinematics and its Jacobian come from `k` (which uses nalgebra 0.30:
//! [`k::nalgebra`] types are used only inside this file; the API speaks [`Pose`]). `k`'s own
//! `JacobianIkSolver` converges only from nearby seeds, so each attempt here runs a damped least
//! squares (Levenberg-Marquardt) iteration on `k`'s Jacobian with joint-limit clamping, and
//! failed attempts restart from uniformly random seeds until the time budget runs out.
//!
//! ```
//! use shelfbot::kinematics::ur5e;
//! use shelfbot::skills::motion::numeric::{NumericIk, NumericIkOptions};
//! let solver = NumericIk::ur5e().unwrap();
//! let q = [0.3, -1.2, 1.4, -1.7, -1.57, 0.2];
//! let target = ur5e::fk(&q);
//! // The URDF model and the DH model agree.
//! let (dt, _) = shelfbot::math::pose_error(&solver.fk(&q).unwrap(), &target);
//! assert!(dt < 1e-12);
//! let sol = solver.solve(&target, &[0.0; 6], &NumericIkOptions::default()).unwrap();
//! let (dt, dr) = shelfbot::math::pose_error(&ur5e::fk(&sol.q.clone().try_into().unwrap()), &target);
//! assert!(dt < 1e-6 && dr < 1e-6);
//! ```
//!
//! May depend on: [`crate::math`], the motion error.

use super::error::MotionError;
use crate::math::Pose;
use k::nalgebra as kna;
use rand::{Rng, SeedableRng};
use std::time::{Duration, Instant};

/// The kinematics-only UR5e URDF shipped in `urdf/ur5e.urdf`.
pub const UR5E_URDF: &str = include_str!("../../../urdf/ur5e.urdf");

/// Options for [`NumericIk::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NumericIkOptions {
    /// Wall-clock budget for all attempts.
    pub timeout: Duration,
    /// Most attempts (the first from the seed, the rest random).
    pub max_restarts: usize,
    /// Position tolerance (m).
    pub position_tolerance: f64,
    /// Orientation tolerance (rad).
    pub angle_tolerance: f64,
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// RNG seed for the restarts.
    pub seed: u64,
}

impl Default for NumericIkOptions {
    /// 5 ms, 1e-6 m / 1e-6 rad, 60 iterations per attempt, seed 0.
    fn default() -> Self {
        Self {
            timeout: Duration::from_millis(5),
            max_restarts: 10_000,
            position_tolerance: 1e-6,
            angle_tolerance: 1e-6,
            max_iterations: 60,
            seed: 0,
        }
    }
}

/// A numeric IK answer.
#[derive(Debug, Clone, PartialEq)]
pub struct NumericIkSolution {
    /// Joint positions (chain order).
    pub q: Vec<f64>,
    /// Attempts used (1 = converged from the seed).
    pub attempts: usize,
    /// Final position error (m).
    pub position_error: f64,
    /// Final orientation error (rad).
    pub angle_error: f64,
}

/// A serial chain loaded from URDF, with a numeric IK solver.
pub struct NumericIk {
    arm: k::SerialChain<f64>,
    limits: Vec<(f64, f64)>,
}

impl std::fmt::Debug for NumericIk {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NumericIk")
            .field("dof", &self.limits.len())
            .field("limits", &self.limits)
            .finish()
    }
}

fn to_k(p: &Pose) -> kna::Isometry3<f64> {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    kna::Isometry3::from_parts(
        kna::Translation3::new(t.x, t.y, t.z),
        kna::UnitQuaternion::from_quaternion(kna::Quaternion::new(q.w, q.i, q.j, q.k)),
    )
}

fn from_k(p: &kna::Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    Pose::from_parts(
        nalgebra::Translation3::new(t.x, t.y, t.z),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.i, q.j, q.k)),
    )
}

impl NumericIk {
    /// The UR5e from the embedded URDF, base to `tool0`.
    pub fn ur5e() -> Result<Self, MotionError> {
        Self::from_urdf_str(UR5E_URDF, "tool0")
    }

    /// Loads a URDF and takes the serial chain from its root to `end_link`.
    pub fn from_urdf_str(urdf: &str, end_link: &str) -> Result<Self, MotionError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| MotionError::InvalidInput {
            what: format!("URDF: {e}"),
        })?;
        let chain: k::Chain<f64> = k::Chain::from(&robot);
        let end = chain
            .find_link(end_link)
            .ok_or_else(|| MotionError::InvalidInput {
                what: format!("URDF has no link {end_link:?}"),
            })?
            .clone();
        let arm = k::SerialChain::from_end(&end);
        let limits = arm
            .iter_joints()
            .map(|j| match &j.limits {
                Some(r) => (r.min, r.max),
                None => (-std::f64::consts::PI, std::f64::consts::PI),
            })
            .collect();
        Ok(Self { arm, limits })
    }

    /// Degrees of freedom of the chain.
    pub fn dof(&self) -> usize {
        self.limits.len()
    }

    /// Joint limits `(min, max)` in chain order.
    pub fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    fn set(&self, q: &[f64]) {
        self.arm.set_joint_positions_unchecked(q);
    }

    /// Forward kinematics of the chain's end link.
    pub fn fk(&self, q: &[f64]) -> Result<Pose, MotionError> {
        if q.len() != self.dof() {
            return Err(MotionError::InvalidInput {
                what: format!("{} joint values for a {}-DoF chain", q.len(), self.dof()),
            });
        }
        self.set(q);
        Ok(from_k(&self.arm.end_transform()))
    }

    /// Solves for `target`, starting at `seed`, then from random seeds until the budget runs out.
    pub fn solve(
        &self,
        target: &Pose,
        seed: &[f64],
        opts: &NumericIkOptions,
    ) -> Result<NumericIkSolution, MotionError> {
        let n = self.dof();
        if seed.len() != n {
            return Err(MotionError::InvalidInput {
                what: format!("seed has {} values for a {n}-DoF chain", seed.len()),
            });
        }
        if !seed.iter().all(|x| x.is_finite())
            || !target.translation.vector.iter().all(|x| x.is_finite())
        {
            return Err(MotionError::InvalidInput {
                what: "non-finite seed or target".into(),
            });
        }
        let start = Instant::now();
        let target_k = to_k(target);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(opts.seed);
        let mut q: Vec<f64> = seed
            .iter()
            .zip(&self.limits)
            .map(|(v, (lo, hi))| v.clamp(*lo, *hi))
            .collect();
        let mut attempts = 0;
        while attempts < opts.max_restarts.max(1) {
            attempts += 1;
            if let Some((pe, ae)) = self.attempt(&target_k, &mut q, opts) {
                tracing::trace!(attempts, pe, ae, "numeric IK converged");
                return Ok(NumericIkSolution {
                    q,
                    attempts,
                    position_error: pe,
                    angle_error: ae,
                });
            }
            if start.elapsed() >= opts.timeout {
                break;
            }
            for (v, (lo, hi)) in q.iter_mut().zip(&self.limits) {
                let lo = lo.max(-std::f64::consts::PI);
                let hi = hi.min(std::f64::consts::PI);
                *v = if hi > lo {
                    rng.random_range(lo..hi)
                } else {
                    lo
                };
            }
        }
        Err(MotionError::NumericIkFailed {
            restarts: attempts,
            elapsed_us: start.elapsed().as_micros() as u64,
        })
    }

    /// One Levenberg-Marquardt run from `q` (updated in place); `Some(errors)` on convergence.
    fn attempt(
        &self,
        target: &kna::Isometry3<f64>,
        q: &mut [f64],
        opts: &NumericIkOptions,
    ) -> Option<(f64, f64)> {
        let mut lambda = 1e-2;
        self.set(q);
        let mut err = pose_diff(target, &self.arm.end_transform());
        let mut cost = err.norm_squared();
        let mut trial = q.to_vec();
        for _ in 0..opts.max_iterations {
            let pe = err.fixed_rows::<3>(0).norm();
            let ae = err.fixed_rows::<3>(3).norm();
            if pe <= opts.position_tolerance && ae <= opts.angle_tolerance {
                return Some((pe, ae));
            }
            let j = k::jacobian(&self.arm);
            let jt = j.transpose();
            let mut a = &j * &jt;
            for d in 0..6 {
                a[(d, d)] += lambda;
            }
            let y = a.lu().solve(&err)?;
            let dq = jt * y;
            for (i, t) in trial.iter_mut().enumerate() {
                let (lo, hi) = self.limits[i];
                *t = (q[i] + dq[i]).clamp(lo, hi);
            }
            self.set(&trial);
            let e2 = pose_diff(target, &self.arm.end_transform());
            let c2 = e2.norm_squared();
            if c2 < cost {
                q.copy_from_slice(&trial);
                err = e2;
                cost = c2;
                lambda = (lambda * 0.3).max(1e-12);
            } else {
                self.set(q);
                lambda = (lambda * 10.0).min(1e3);
            }
        }
        let pe = err.fixed_rows::<3>(0).norm();
        let ae = err.fixed_rows::<3>(3).norm();
        (pe <= opts.position_tolerance && ae <= opts.angle_tolerance).then_some((pe, ae))
    }
}

fn pose_diff(target: &kna::Isometry3<f64>, cur: &kna::Isometry3<f64>) -> kna::DVector<f64> {
    let p = target.translation.vector - cur.translation.vector;
    let w = (target.rotation * cur.rotation.inverse()).scaled_axis();
    kna::DVector::from_vec(vec![p.x, p.y, p.z, w.x, w.y, w.z])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_urdf_and_bad_seed_are_errors() {
        assert!(matches!(
            NumericIk::from_urdf_str("<robot", "tool0"),
            Err(MotionError::InvalidInput { .. })
        ));
        assert!(matches!(
            NumericIk::from_urdf_str(UR5E_URDF, "nope"),
            Err(MotionError::InvalidInput { .. })
        ));
        let s = NumericIk::ur5e().unwrap();
        assert_eq!(s.dof(), 6);
        assert!(s
            .solve(&Pose::identity(), &[0.0; 3], &NumericIkOptions::default())
            .is_err());
    }

    #[test]
    fn unreachable_target_fails_within_budget() {
        let s = NumericIk::ur5e().unwrap();
        let opts = NumericIkOptions {
            timeout: Duration::from_millis(20),
            ..Default::default()
        };
        let r = s.solve(&Pose::translation(3.0, 0.0, 0.0), &[0.0; 6], &opts);
        assert!(matches!(r, Err(MotionError::NumericIkFailed { .. })));
    }
}
