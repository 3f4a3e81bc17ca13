//! # trajectory: jerk-limited joint moves (rsruckig) and Cartesian straight lines
//!
//! [`plan_joint_move`] computes a time-optimal, time-synchronised, jerk-limited move between two
//! joint states with `rsruckig` (`Ruckig<6, ThrowErrorHandler>`, position limits passed through,
//! so the trajectory never leaves them). [`plan_cartesian_line`] follows a straight flange line
//! by dense analytic IK (one IK every 2 mm / 0.01 rad), refuses a line on which the IK branch
//! would flip or a joint would jump, and times the path with a one-DoF Ruckig profile on the path
//! parameter whose limits are scaled so that every joint stays within its limits.
//!
//! ```
//! use shelfbot::skills::motion::{plan_joint_move, JointLimits};
//! let limits = JointLimits::default();
//! let t = plan_joint_move(&[0.0; 6], &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &limits).unwrap();
//! // 1 rad at a = 1.4 rad/s^2, j = 5.6 rad/s^3: the velocity limit is never reached.
//! assert!(t.duration() > 1.0 && t.duration() < 2.5);
//! let (q, qd, _) = t.at_time(t.duration());
//! assert!((q[0] - 1.0).abs() < 1e-12 && qd[0].abs() < 1e-12);
//! ```
//!
//! May depend on: [`crate::kinematics`], [`crate::math`], the motion error.

use super::error::MotionError;
use crate::kinematics::{ur5e, JointLimits};
use crate::math::{interpolate_pose, joints_max_diff, pose_error, Joints, Pose};
use rsruckig::prelude::*;

/// A joint state: positions, velocities, accelerations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Positions (rad).
    pub q: Joints,
    /// Velocities (rad/s).
    pub qd: Joints,
    /// Accelerations (rad/s^2).
    pub qdd: Joints,
}

impl JointState {
    /// A state at rest.
    pub fn at_rest(q: Joints) -> Self {
        Self {
            q,
            ..Default::default()
        }
    }
}

/// A timed joint-space trajectory: a Ruckig move or a timed Cartesian line.
#[derive(Debug, Clone)]
pub struct JointTrajectory {
    kind: Kind,
}

#[derive(Debug, Clone)]
enum Kind {
    Ruckig(Box<Trajectory<6>>, JointState),
    Path(Box<PathTiming>),
}

/// A joint path `waypoints` over s in [0, 1] (one analytic IK per step of the flange line from
/// `from` to `to`), timed by a one-DoF profile s(t). Positions between waypoints are solved
/// exactly on the line (IK nearest to the interpolated joints); velocities and higher
/// derivatives use the waypoint slopes.
#[derive(Debug, Clone)]
struct PathTiming {
    waypoints: Vec<Joints>,
    timing: Box<Trajectory<1>>,
    from: Pose,
    to: Pose,
    limits: JointLimits,
}

impl JointTrajectory {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        match &self.kind {
            Kind::Ruckig(t, _) => t.get_duration(),
            Kind::Path(p) => p.timing.get_duration(),
        }
    }

    /// State `(q, qd, qdd)` at time `t`, clamped to `[0, duration]`; at the end it is exactly the
    /// target state.
    pub fn at_time(&self, t: f64) -> (Joints, Joints, Joints) {
        let s = self.state_at(t);
        (s.0, s.1, s.2)
    }

    /// State and jerk `(q, qd, qdd, qddd)` at time `t` (clamped).
    pub fn state_at(&self, t: f64) -> (Joints, Joints, Joints, Joints) {
        let t = t.clamp(0.0, self.duration());
        match &self.kind {
            Kind::Ruckig(_, target) if t >= self.duration() => {
                (target.q, target.qd, target.qdd, [0.0; 6])
            }
            Kind::Ruckig(tr, _) => {
                let [p, v, a, j] = sample(tr, t);
                (p, v, a, j)
            }
            Kind::Path(pt) => {
                let (s, sd, sdd, sddd) = sample1(&pt.timing, t);
                let n = pt.waypoints.len() - 1;
                let x = (s.clamp(0.0, 1.0)) * n as f64;
                let i = (x.floor() as usize).min(n.saturating_sub(1));
                let f = x - i as f64;
                let (a, b) = (&pt.waypoints[i], &pt.waypoints[(i + 1).min(n)]);
                let mut out = ([0.0; 6], [0.0; 6], [0.0; 6], [0.0; 6]);
                for k in 0..6 {
                    let slope = (b[k] - a[k]) * n as f64; // dq/ds
                    out.0[k] = a[k] + f * (b[k] - a[k]);
                    out.1[k] = slope * sd;
                    out.2[k] = slope * sdd;
                    out.3[k] = slope * sddd;
                }
                if s >= 1.0 {
                    out.0 = pt.waypoints[n];
                } else if f > 0.0 {
                    let pose = interpolate_pose(&pt.from, &pt.to, s);
                    if let Some(q) = ur5e::ik_with_limits(&pose, &out.0, &pt.limits).first()
                        && joints_max_diff(q, &out.0) < 1e-3
                    {
                        out.0 = *q;
                    }
                }
                out
            }
        }
    }

    /// Start positions.
    pub fn start(&self) -> Joints {
        self.at_time(0.0).0
    }

    /// End positions (exactly the target for a Ruckig move; the last IK step of a line).
    pub fn end(&self) -> Joints {
        self.at_time(self.duration()).0
    }

    /// Positions sampled every `dt` seconds, the end included.
    pub fn sample_positions(&self, dt: f64) -> Vec<(f64, Joints)> {
        let d = self.duration();
        let n = if dt > 0.0 {
            (d / dt).ceil() as usize
        } else {
            1
        };
        (0..=n)
            .map(|i| {
                let t = (i as f64 * dt).min(d);
                (t, self.at_time(t).0)
            })
            .collect()
    }

    /// Checks position, velocity, acceleration and jerk limits at samples every `dt`, with an
    /// absolute tolerance `tol`.
    pub fn check_limits(&self, limits: &JointLimits, dt: f64, tol: f64) -> Result<(), MotionError> {
        let d = self.duration();
        let n = if dt > 0.0 {
            (d / dt).ceil() as usize
        } else {
            1
        };
        for i in 0..=n {
            let t = (i as f64 * dt).min(d);
            let (q, v, a, j) = self.state_at(t);
            for k in 0..6 {
                let checks = [
                    (
                        "position",
                        q[k],
                        limits.min_position[k],
                        limits.max_position[k],
                    ),
                    (
                        "velocity",
                        v[k],
                        -limits.max_velocity[k],
                        limits.max_velocity[k],
                    ),
                    (
                        "acceleration",
                        a[k],
                        -limits.max_acceleration[k],
                        limits.max_acceleration[k],
                    ),
                    ("jerk", j[k], -limits.max_jerk[k], limits.max_jerk[k]),
                ];
                for (quantity, value, lo, hi) in checks {
                    if value < lo - tol || value > hi + tol {
                        return Err(MotionError::LimitViolation {
                            joint: k,
                            quantity,
                            value,
                            limit: if value < lo { lo } else { hi },
                            t,
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

/// Position, velocity, acceleration and jerk of an rsruckig trajectory at `t`.
fn sample<const N: usize>(tr: &Trajectory<N>, t: f64) -> [[f64; N]; 4] {
    let mut p = DataArrayOrVec::<f64, N>::new(None, 0.0);
    let mut v = DataArrayOrVec::<f64, N>::new(None, 0.0);
    let mut a = DataArrayOrVec::<f64, N>::new(None, 0.0);
    let mut j = DataArrayOrVec::<f64, N>::new(None, 0.0);
    let mut sec = None;
    tr.at_time(
        t,
        &mut Some(&mut p),
        &mut Some(&mut v),
        &mut Some(&mut a),
        &mut Some(&mut j),
        &mut sec,
    );
    [p, v, a, j].map(|d| std::array::from_fn(|i| d[i]))
}

/// [`sample`] of the one-dimensional path timing.
fn sample1(tr: &Trajectory<1>, t: f64) -> (f64, f64, f64, f64) {
    let [[p], [v], [a], [j]] = sample(tr, t);
    (p, v, a, j)
}

/// A general 6-DoF state-to-state request with explicit limits (the `shelfbot traj` input).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MoveRequest {
    /// Start state.
    pub start: JointState,
    /// Target state.
    pub target: JointState,
    /// Velocity limits.
    pub max_velocity: Joints,
    /// Acceleration limits.
    pub max_acceleration: Joints,
    /// Jerk limits.
    pub max_jerk: Joints,
    /// Optional position limits `(min, max)`; the trajectory stays inside them.
    pub position_limits: Option<(Joints, Joints)>,
}

fn check_finite(name: &str, v: &Joints) -> Result<(), MotionError> {
    if let Some((j, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(MotionError::InvalidInput {
            what: format!("{name}[{j}] is {x}"),
        });
    }
    Ok(())
}

/// Computes a time-optimal, time-synchronised jerk-limited trajectory for `req` with rsruckig.
///
/// ```
/// use shelfbot::skills::motion::trajectory::{plan_move, MoveRequest, JointState};
/// let req = MoveRequest {
///     start: JointState::at_rest([0.0; 6]),
///     target: JointState::at_rest([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
///     max_velocity: [1.0; 6],
///     max_acceleration: [1.0; 6],
///     max_jerk: [1.0; 6],
///     position_limits: None,
/// };
/// // Classic 1-DoF rest-to-rest with v = a = j = 1 over 1 rad: T = 2 * 2^(2/3) = 3.1748 s.
/// let t = plan_move(&req).unwrap();
/// assert!((t.duration() - 2.0 * 2f64.powf(2.0 / 3.0)).abs() < 1e-9);
/// ```
pub fn plan_move(req: &MoveRequest) -> Result<JointTrajectory, MotionError> {
    for (n, v) in [
        ("q0", &req.start.q),
        ("v0", &req.start.qd),
        ("a0", &req.start.qdd),
        ("q1", &req.target.q),
        ("v1", &req.target.qd),
        ("a1", &req.target.qdd),
        ("vmax", &req.max_velocity),
        ("amax", &req.max_acceleration),
        ("jmax", &req.max_jerk),
    ] {
        check_finite(n, v)?;
    }
    let mut input = InputParameter::<6>::new(None);
    for i in 0..6 {
        input.current_position[i] = req.start.q[i];
        input.current_velocity[i] = req.start.qd[i];
        input.current_acceleration[i] = req.start.qdd[i];
        input.target_position[i] = req.target.q[i];
        input.target_velocity[i] = req.target.qd[i];
        input.target_acceleration[i] = req.target.qdd[i];
        input.max_velocity[i] = req.max_velocity[i];
        input.max_acceleration[i] = req.max_acceleration[i];
        input.max_jerk[i] = req.max_jerk[i];
    }
    if let Some((lo, hi)) = &req.position_limits {
        let mut a = DataArrayOrVec::<f64, 6>::new(None, 0.0);
        let mut b = DataArrayOrVec::<f64, 6>::new(None, 0.0);
        for i in 0..6 {
            a[i] = lo[i];
            b[i] = hi[i];
        }
        input.min_position = Some(a);
        input.max_position = Some(b);
    }
    let mut otg = Ruckig::<6, ThrowErrorHandler>::new(None, 0.001);
    let mut traj = Trajectory::<6>::new(None);
    let res = otg
        .calculate(&input, &mut traj)
        .map_err(|e| MotionError::Trajectory {
            message: e.to_string(),
        })?;
    match res {
        RuckigResult::Working | RuckigResult::Finished => Ok(JointTrajectory {
            kind: Kind::Ruckig(Box::new(traj), req.target),
        }),
        other => Err(MotionError::Trajectory {
            message: format!("rsruckig returned {other:?}"),
        }),
    }
}

/// A rest-to-rest joint move from `q0` to `q1` at `limits` (positions checked first).
///
/// See the [module docs](self) for an example.
pub fn plan_joint_move(
    q0: &Joints,
    q1: &Joints,
    limits: &JointLimits,
) -> Result<JointTrajectory, MotionError> {
    limits.check_position(q0)?;
    limits.check_position(q1)?;
    plan_move(&MoveRequest {
        start: JointState::at_rest(*q0),
        target: JointState::at_rest(*q1),
        max_velocity: limits.max_velocity,
        max_acceleration: limits.max_acceleration,
        max_jerk: limits.max_jerk,
        position_limits: Some((limits.min_position, limits.max_position)),
    })
}

/// Limits of the flange along a Cartesian line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianLimits {
    /// Linear speed (m/s).
    pub max_speed: f64,
    /// Linear acceleration (m/s^2).
    pub max_acceleration: f64,
    /// Linear jerk (m/s^3).
    pub max_jerk: f64,
    /// Angular speed (rad/s).
    pub max_angular_speed: f64,
    /// Largest joint change between two 2 mm IK steps before the line is refused (rad).
    pub max_joint_step: f64,
}

impl Default for CartesianLimits {
    /// 0.25 m/s, 1 m/s^2, 5 m/s^3, 1 rad/s (URScript `movel` defaults are 0.25 m/s, 1.2 m/s^2).
    fn default() -> Self {
        Self {
            max_speed: 0.25,
            max_acceleration: 1.0,
            max_jerk: 5.0,
            max_angular_speed: 1.0,
            max_joint_step: 0.05,
        }
    }
}

/// The joint path of a straight flange line from `fk(q0)` to `target`, one IK every 2 mm or
/// 0.01 rad, staying on the start's IK branch.
///
/// Fails with [`MotionError::CartesianPathBroken`] where the IK has no solution, the branch would
/// flip (a singularity on the way) or a joint would jump more than `max_joint_step`.
pub fn cartesian_path(
    q0: &Joints,
    target: &Pose,
    climits: &CartesianLimits,
    limits: &JointLimits,
) -> Result<Vec<Joints>, MotionError> {
    limits.check_position(q0)?;
    let start = ur5e::fk(q0);
    let (dist, ang) = pose_error(&start, target);
    if !dist.is_finite() || !ang.is_finite() {
        return Err(MotionError::InvalidInput {
            what: "target pose is not finite".into(),
        });
    }
    let n = ((dist / 0.002).max(ang / 0.01).ceil() as usize).max(1);
    let branch = ur5e::branch_of(q0);
    let mut path = Vec::with_capacity(n + 1);
    path.push(*q0);
    let mut prev = *q0;
    for i in 1..=n {
        let s = i as f64 / n as f64;
        let p = interpolate_pose(&start, target, s);
        let sols = ur5e::ik_with_limits(&p, &prev, limits);
        let Some(q) = sols.first().copied() else {
            return Err(MotionError::CartesianPathBroken {
                fraction: s,
                reason: "no IK solution within the joint limits".into(),
            });
        };
        if ur5e::branch_of(&q) != branch {
            return Err(MotionError::CartesianPathBroken {
                fraction: s,
                reason: "the IK branch would flip (singularity on the line)".into(),
            });
        }
        let jump = joints_max_diff(&q, &prev);
        if jump > climits.max_joint_step {
            return Err(MotionError::CartesianPathBroken {
                fraction: s,
                reason: format!(
                    "joint jump of {jump:.4} rad over one step exceeds {:.4} rad",
                    climits.max_joint_step
                ),
            });
        }
        path.push(q);
        prev = q;
    }
    Ok(path)
}

/// A straight flange line from `fk(q0)` to `target`, timed so that the Cartesian limits and every
/// joint limit hold (rest to rest).
///
/// The path parameter s in [0, 1] gets a one-DoF Ruckig profile whose velocity, acceleration and
/// jerk limits are the smallest of the Cartesian limits divided by the line length (and angle)
/// and of each joint limit divided by the largest |dq/ds| on the path, so joint velocity,
/// acceleration and jerk (`dq/ds` times the derivatives of s) stay within the limits.
///
/// ```
/// use shelfbot::skills::motion::{trajectory::*, JointLimits};
/// use shelfbot::kinematics::ur5e;
/// let q0 = [0.0, -1.5, 1.5, -1.57, -1.57, 0.0];
/// let target = ur5e::fk(&q0) * shelfbot::math::Pose::translation(0.0, 0.0, 0.1); // 10 cm along the tool axis
/// let t = plan_cartesian_line(&q0, &target, &CartesianLimits::default(), &JointLimits::default()).unwrap();
/// let (dt, _) = shelfbot::math::pose_error(&ur5e::fk(&t.end()), &target);
/// assert!(dt < 1e-9);
/// ```
pub fn plan_cartesian_line(
    q0: &Joints,
    target: &Pose,
    climits: &CartesianLimits,
    limits: &JointLimits,
) -> Result<JointTrajectory, MotionError> {
    let path = cartesian_path(q0, target, climits, limits)?;
    let n = (path.len() - 1) as f64;
    let (dist, ang) = pose_error(&ur5e::fk(q0), target);
    let mut max_slope = [0.0f64; 6];
    for w in path.windows(2) {
        for k in 0..6 {
            max_slope[k] = max_slope[k].max(((w[1][k] - w[0][k]) * n).abs());
        }
    }
    let mut vs = f64::INFINITY;
    let mut as_ = f64::INFINITY;
    let mut js = f64::INFINITY;
    if dist > 0.0 {
        vs = vs.min(climits.max_speed / dist);
        as_ = as_.min(climits.max_acceleration / dist);
        js = js.min(climits.max_jerk / dist);
    }
    if ang > 0.0 {
        vs = vs.min(climits.max_angular_speed / ang);
    }
    for (k, &slope) in max_slope.iter().enumerate() {
        if slope > 0.0 {
            vs = vs.min(limits.max_velocity[k] / slope);
            as_ = as_.min(limits.max_acceleration[k] / slope);
            js = js.min(limits.max_jerk[k] / slope);
        }
    }
    if !vs.is_finite() {
        // Zero-length line: a trivial path.
        vs = 1.0;
        as_ = 1.0;
        js = 1.0;
    }
    let mut input = InputParameter::<1>::new(None);
    input.current_position[0] = 0.0;
    input.target_position[0] = 1.0;
    input.max_velocity[0] = vs;
    input.max_acceleration[0] = as_;
    input.max_jerk[0] = js;
    let mut otg = Ruckig::<1, ThrowErrorHandler>::new(None, 0.001);
    let mut timing = Trajectory::<1>::new(None);
    otg.calculate(&input, &mut timing)
        .map_err(|e| MotionError::Trajectory {
            message: e.to_string(),
        })?;
    Ok(JointTrajectory {
        kind: Kind::Path(Box::new(PathTiming {
            waypoints: path,
            timing: Box::new(timing),
            from: ur5e::fk(q0),
            to: *target,
            limits: *limits,
        })),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_to_rest_is_exact_and_within_limits() {
        let l = JointLimits::default();
        let q0 = [0.1, -1.0, 1.0, -1.0, -1.5, 0.0];
        let q1 = [2.0, -2.0, 0.5, 1.0, 1.5, 3.0];
        let t = plan_joint_move(&q0, &q1, &l).unwrap();
        assert_eq!(t.end(), q1);
        assert_eq!(t.start(), q0);
        t.check_limits(&l, 0.001, 1e-9).unwrap();
    }

    #[test]
    fn out_of_limit_target_is_named() {
        let l = JointLimits::default();
        let e = plan_joint_move(&[0.0; 6], &[0.0, 0.0, 4.0, 0.0, 0.0, 0.0], &l).unwrap_err();
        assert!(
            matches!(e, MotionError::JointOutOfLimit { joint: 2, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("joint 2"));
    }

    #[test]
    fn cartesian_line_through_wrist_singularity_is_refused() {
        // q5 = 0.05 rad: moving the flange so that q5 passes 0 flips the wrist branch.
        let q0 = [0.0, -1.5, 1.5, -1.57, 0.05, 0.0];
        let l = JointLimits::default();
        let start = ur5e::fk(&q0);
        let q_other = [0.0, -1.5, 1.5, -1.57, -0.05, 0.0];
        let target = ur5e::fk(&q_other);
        let _ = start;
        let r = plan_cartesian_line(&q0, &target, &CartesianLimits::default(), &l);
        assert!(
            matches!(r, Err(MotionError::CartesianPathBroken { .. })),
            "{r:?}"
        );
    }

    #[test]
    fn cartesian_line_respects_joint_limits() {
        let q0 = [0.0, -1.5, 1.5, -1.57, -1.57, 0.0];
        let l = JointLimits::default();
        let target = ur5e::fk(&q0) * Pose::translation(0.05, 0.0, 0.15);
        let t = plan_cartesian_line(&q0, &target, &CartesianLimits::default(), &l).unwrap();
        t.check_limits(&l, 0.001, 1e-9).unwrap();
        // Every sample lies on the line.
        let a = ur5e::fk(&q0).translation.vector;
        let b = target.translation.vector;
        let dir = (b - a).normalize();
        for (_, q) in t.sample_positions(0.01) {
            let p = ur5e::fk(&q).translation.vector - a;
            let off = (p - dir * p.dot(&dir)).norm();
            assert!(off < 1e-9, "off the line by {off}");
        }
    }
}
