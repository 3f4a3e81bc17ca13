//! # kinematics: robot models
//!
//! Owns the robot models: today the UR5e ([`ur5e`]: DH parameters, forward kinematics,
//! analytic and numeric inverse kinematics with one branch rule, and the joint-limit table
//! [`JointLimits::UR5E`]) and the [`KinematicsError`] they report. The skills (`skills::motion`)
//! plan with it; the drivers simulate the arm with it and check targets against its limits.
//!
//! May depend on: [`crate::math`] (poses, [`Joints`], angle wrapping, the UR pose format).
//!
//! Conventions follow Universal Robots: standard (distal) DH, joint angles in radians, poses in
//! metres, and a TCP pose written as `[x, y, z, rx, ry, rz]` where `(rx, ry, rz)` is the
//! rotation vector (axis times angle, angle in `[0, pi]`), in the robot base frame.
//!
//! ```
//! use shelfbot::kinematics::{ur5e, JointLimits};
//! use shelfbot::math::pose_to_ur;
//! // Forward kinematics of the home pose, in the UR format.
//! let tcp = pose_to_ur(&ur5e::fk(&[0.0; 6]));
//! assert!((tcp[0] - -0.8172).abs() < 1e-12);
//! assert!((tcp[1] - -0.2329).abs() < 1e-12);
//! assert!((tcp[2] - 0.0628).abs() < 1e-12);
//! // Inverse kinematics: the solutions nearest the current joints first.
//! let q = [0.3, -1.2, 1.4, -1.7, -1.57, 0.2];
//! let sols = ur5e::ik(&ur5e::fk(&q), &q);
//! assert!(shelfbot::math::joints_max_diff(&sols[0], &q) < 1e-9);
//! // The joint limits: the elbow stays within +-pi.
//! assert!(JointLimits::UR5E.check_position(&[0.0, 0.0, 3.5, 0.0, 0.0, 0.0]).is_err());
//! ```

pub mod ur5e;

pub use crate::math::Joints;
pub use ur5e::JointLimits;

/// What a kinematics call can report.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// A joint position is not finite.
    #[error("kinematics: joint {joint} position is {value}")]
    NotFinite {
        /// Joint index, 0 = base.
        joint: usize,
        /// The offending value.
        value: f64,
    },
    /// A joint position is outside its limit.
    #[error("kinematics: joint {joint} position {value:.6} rad is outside [{min:.6}, {max:.6}]")]
    JointOutOfLimit {
        /// Joint index, 0 = base.
        joint: usize,
        /// The offending value.
        value: f64,
        /// Lower limit.
        min: f64,
        /// Upper limit.
        max: f64,
    },
    /// An input (a pose, the current joints) is not finite.
    #[error("kinematics: invalid input: {what}")]
    InvalidInput {
        /// What was wrong.
        what: String,
    },
    /// No IK solution for a pose (out of reach, or every solution breaks a joint limit).
    #[error("kinematics: pose unreachable: {reason}")]
    Unreachable {
        /// Why.
        reason: String,
    },
}
