//! # limits: joint limits, checked in one place
//!
//! Owns [`Limited`], a decorator over any [`Robot`] (in the style of openrr's wrappers) that
//! rejects a `move_j` whose target lies outside the joint limits before the backend sees it,
//! and the argument checks the backends share ([`check_joints`], [`check_motion_args`],
//! [`check_positive`], [`check_finite`]). The limits are the one UR5e table, [`JointLimits::UR5E`]; the RTDE
//! backends no longer check joints themselves. The simulated controller (`sim::ArmSim`, inside
//! the mock and `mock-ur`) still refuses targets outside the same table, as a real UR
//! controller refuses a `movej` beyond its joint limits.
//!
//! May depend on: [`crate::kinematics`], the drivers' [`Robot`] and [`Error`].
//!
//! ```
//! use shelfbot::drivers::limits::Limited;
//! use shelfbot::drivers::mock::MockRobot;
//! use shelfbot::drivers::{Error, Robot};
//! let mut robot = Limited::new(Box::new(MockRobot::new()) as Box<dyn Robot>);
//! let err = robot.move_j(&[0.0, 0.0, 3.5, 0.0, 0.0, 0.0], 1.0, 1.0).unwrap_err();
//! assert!(matches!(err, Error::OutOfLimit { joint: 2, .. }));
//! assert!(robot.move_j(&[0.0, -1.5, 1.5, -1.5, -1.5, 0.0], 1.0, 1.0).is_ok());
//! ```

use super::faults::Cell;
use super::items::{ItemWorld, PlacedItem};
use super::{BasePose, Error, GripperCommand, Joints, Robot, RobotState};
use crate::kinematics::{JointLimits, KinematicsError};
use nalgebra::Isometry3;
use std::time::Duration;

/// Every value of `values` (a pose, a velocity vector) must be finite; the first that is not
/// is reported as [`Error::InvalidArgument`] named `name`.
pub fn check_finite(name: &'static str, values: &[f64]) -> Result<(), Error> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(Error::InvalidArgument { name, value: *v }),
        None => Ok(()),
    }
}

/// `v` must be finite and positive (a speed, an acceleration, a deceleration).
pub fn check_positive(name: &'static str, v: f64) -> Result<(), Error> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidArgument { name, value: v })
    }
}

/// A motion's `speed` and `accel` must be finite and positive (speed checked first).
pub fn check_motion_args(speed: f64, accel: f64) -> Result<(), Error> {
    check_positive("speed", speed)?;
    check_positive("accel", accel)
}

/// Checks a joint vector against `limits`: [`Error::InvalidArgument`] for a joint that is not
/// finite, [`Error::OutOfLimit`] (with the upper limit; the UR5e's are symmetric) for one
/// outside its range, the first such joint from the base.
///
/// ```
/// use shelfbot::drivers::limits::check_joints;
/// use shelfbot::drivers::Error;
/// use shelfbot::kinematics::JointLimits;
/// assert!(check_joints(&JointLimits::UR5E, &[0.0; 6]).is_ok());
/// let err = check_joints(&JointLimits::UR5E, &[7.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap_err();
/// assert!(matches!(err, Error::OutOfLimit { joint: 0, .. }));
/// ```
pub fn check_joints(limits: &JointLimits, q: &Joints) -> Result<(), Error> {
    limits.check_position(q).map_err(|e| match e {
        KinematicsError::JointOutOfLimit {
            joint, value, max, ..
        } => Error::OutOfLimit {
            joint,
            position: value,
            limit: max,
        },
        KinematicsError::NotFinite { value, .. } => Error::InvalidArgument {
            name: "joint position",
            value,
        },
        other => Error::Rejected {
            command: "joint limit check".into(),
            reply: other.to_string(),
        },
    })
}

/// A [`Robot`] whose `move_j` targets are checked against joint limits (and whose speed and
/// acceleration must be finite and positive) before the wrapped robot sees them; every other
/// call passes through.
#[derive(Debug)]
pub struct Limited<R: Robot> {
    inner: R,
    limits: JointLimits,
}

impl<R: Robot> Limited<R> {
    /// `inner` inside the UR5e limits ([`JointLimits::UR5E`]).
    pub fn new(inner: R) -> Self {
        Self::with_limits(inner, JointLimits::UR5E)
    }

    /// `inner` inside `limits`.
    pub fn with_limits(inner: R, limits: JointLimits) -> Self {
        Self { inner, limits }
    }

    /// The wrapped robot.
    pub fn inner(&self) -> &R {
        &self.inner
    }

    /// The wrapped robot, mutably.
    pub fn inner_mut(&mut self) -> &mut R {
        &mut self.inner
    }

    /// The wrapped robot, unwrapped.
    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R: Robot> Robot for Limited<R> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn state(&mut self) -> Result<RobotState, Error> {
        self.inner.state()
    }
    fn move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        check_motion_args(speed, accel)?;
        check_joints(&self.limits, target)?;
        self.inner.move_j(target, speed, accel)
    }
    fn move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        self.inner.move_l(pose, speed, accel)
    }
    fn stop_j(&mut self, decel: f64) -> Result<(), Error> {
        self.inner.stop_j(decel)
    }
    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), Error> {
        self.inner.gripper(cmd)
    }
    fn move_base(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error> {
        self.inner.move_base(waypoints, speed)
    }
    fn wait(&mut self, dt: Duration) -> Result<(), Error> {
        self.inner.wait(dt)
    }
    fn recover(&mut self) -> Result<(), Error> {
        self.inner.recover()
    }
    fn link_retry_delay(&self) -> Duration {
        self.inner.link_retry_delay()
    }
}

/// A limited simulation still answers what only it knows (the items), unchanged.
impl<R: Robot + ItemWorld> ItemWorld for Limited<R> {
    fn arm_base_pose(&mut self) -> Result<Isometry3<f64>, Error> {
        self.inner.arm_base_pose()
    }
    fn finger_pose(&mut self) -> Result<Isometry3<f64>, Error> {
        self.inner.finger_pose()
    }
    fn item_centre(&self, id: &str) -> Option<[f64; 3]> {
        self.inner.item_centre(id)
    }
    fn held_item(&mut self) -> Option<String> {
        self.inner.held_item()
    }
    fn set_items(&mut self, items: &[PlacedItem], held: Option<&str>) {
        self.inner.set_items(items, held)
    }
    fn reshape_item(&mut self, id: &str, size: [f64; 3]) {
        self.inner.reshape_item(id, size)
    }
    fn action_started(&mut self, action: usize) {
        self.inner.action_started(action)
    }
    fn grasp_started(&mut self, item: &str, attempt: usize) {
        self.inner.grasp_started(item, attempt)
    }
    fn cell_blocked(&self, cell: Cell, action: usize) -> bool {
        self.inner.cell_blocked(cell, action)
    }
    fn sync_held(&mut self, candidates: &[String]) {
        self.inner.sync_held(candidates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drivers::mock::MockRobot;

    #[test]
    fn limited_rejects_before_the_backend_moves() {
        let mut r = Limited::new(MockRobot::new());
        let before = r.state().unwrap().q;
        let err = r
            .move_j(&[0.0, 0.0, -3.2, 0.0, 0.0, 0.0], 1.0, 1.0)
            .unwrap_err();
        assert!(
            matches!(err, Error::OutOfLimit { joint: 2, limit, .. } if limit == std::f64::consts::PI),
            "{err}"
        );
        let err = r
            .move_j(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0], 1.0, 1.0)
            .unwrap_err();
        assert!(matches!(
            err,
            Error::InvalidArgument {
                name: "joint position",
                ..
            }
        ));
        let err = r.move_j(&[9.0; 6], -1.0, 1.0).unwrap_err();
        assert!(matches!(err, Error::InvalidArgument { name: "speed", .. }));
        assert_eq!(r.state().unwrap().q, before);
        assert!(!r.state().unwrap().moving);
    }

    #[test]
    fn narrower_limits_are_honoured() {
        let mut l = JointLimits::UR5E;
        l.max_position[0] = 1.0;
        l.min_position[0] = -1.0;
        let mut r = Limited::with_limits(MockRobot::new(), l);
        let err = r
            .move_j(&[1.5, -1.5, 1.5, -1.5, -1.5, 0.0], 1.0, 1.0)
            .unwrap_err();
        assert!(matches!(err, Error::OutOfLimit { joint: 0, .. }), "{err}");
        assert!(r
            .move_j(&[0.5, -1.5, 1.5, -1.5, -1.5, 0.0], 1.0, 1.0)
            .is_ok());
    }
}
