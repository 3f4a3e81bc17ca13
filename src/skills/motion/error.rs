//! [`MotionError`]: every way a motion request can fail (the kinematics model's
//! [`KinematicsError`] converts into it).
//!
//! May depend on: [`crate::kinematics`] (its error type).

use crate::kinematics::KinematicsError;

/// What went wrong in a motion request. Messages name the joint, the value and the limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MotionError {
    /// An input was not finite or otherwise malformed (caller error reported as data).
    #[error("motion: invalid input: {what}")]
    InvalidInput {
        /// What was wrong.
        what: String,
    },
    /// A joint position is outside its limit.
    #[error("motion: joint {joint} position {value:.6} rad is outside [{min:.6}, {max:.6}]")]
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
    /// A sampled trajectory state exceeds a limit.
    #[error(
        "motion: joint {joint} {quantity} {value:.9} exceeds limit {limit:.9} at t = {t:.4} s"
    )]
    LimitViolation {
        /// Joint index.
        joint: usize,
        /// "position", "velocity", "acceleration" or "jerk".
        quantity: &'static str,
        /// The offending value.
        value: f64,
        /// The limit it breaks.
        limit: f64,
        /// Time on the trajectory.
        t: f64,
    },
    /// No IK solution for a pose (out of reach, or every solution breaks a joint limit).
    #[error("motion: pose unreachable: {reason}")]
    Unreachable {
        /// Why.
        reason: String,
    },
    /// The numeric IK did not converge within its budget.
    #[error("motion: numeric IK did not converge after {restarts} restarts in {elapsed_us} us")]
    NumericIkFailed {
        /// Restarts tried.
        restarts: usize,
        /// Time spent.
        elapsed_us: u64,
    },
    /// The trajectory generator (rsruckig) rejected the input or failed.
    #[error("motion: trajectory generation failed: {message}")]
    Trajectory {
        /// rsruckig's message (names the DoF, value and limit).
        message: String,
    },
    /// A Cartesian straight line cannot be followed in joint space.
    #[error("motion: Cartesian line broken at {fraction:.3} of its length: {reason}")]
    CartesianPathBroken {
        /// Where along the line (0..1).
        fraction: f64,
        /// Why (no IK, branch flip, joint jump).
        reason: String,
    },
    /// A configuration or trajectory sample collides with the world.
    #[error("motion: collision of {link} with {object} ({context})")]
    Collision {
        /// Which robot part.
        link: String,
        /// Which world object.
        object: String,
        /// Where (segment name, time).
        context: String,
    },
    /// No grasp candidate is feasible; one reason per candidate.
    #[error("motion: no feasible grasp for {item}: {}", reasons.join("; "))]
    NoFeasibleGrasp {
        /// Item name.
        item: String,
        /// `candidate: reason` for every candidate tried.
        reasons: Vec<String>,
    },
    /// The map is malformed.
    #[error("motion: invalid map: {what}")]
    InvalidMap {
        /// What was wrong.
        what: String,
    },
    /// No collision-free base path.
    #[error("motion: no base path from {from:?} to {to:?}")]
    NoPath {
        /// Start cell.
        from: (usize, usize),
        /// Goal cell.
        to: (usize, usize),
    },
    /// No base placement lets the arm reach the target.
    #[error("motion: no base placement reaches {target}: {reason}")]
    NoBasePlacement {
        /// Target description.
        target: String,
        /// Why.
        reason: String,
    },
}

impl From<KinematicsError> for MotionError {
    /// The model's errors as motion errors, with the messages the motion layer always gave.
    fn from(e: KinematicsError) -> Self {
        match e {
            KinematicsError::NotFinite { joint, value } => MotionError::InvalidInput {
                what: format!("joint {joint} position is {value}"),
            },
            KinematicsError::JointOutOfLimit {
                joint,
                value,
                min,
                max,
            } => MotionError::JointOutOfLimit {
                joint,
                value,
                min,
                max,
            },
            KinematicsError::InvalidInput { what } => MotionError::InvalidInput { what },
            KinematicsError::Unreachable { reason } => MotionError::Unreachable { reason },
        }
    }
}
