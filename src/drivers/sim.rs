//! # sim: the simulated UR5e arm and mobile base
//!
//! Owns [`ArmSim`], a kinematic UR5e whose joints follow jerk-limited profiles toward targets
//! (moveJ, moveL, stopJ, servoJ, speedJ), and [`BaseSim`], a kinematic base along waypoints.
//! Shared by [`super::mock::MockRobot`] and the `mock-ur` controller. The arm moves with the
//! one UR5e model ([`crate::kinematics::ur5e`]: FK, and the analytic IK's branch rule for
//! moveL) and, as a UR controller does, refuses targets outside the joint limits
//! ([`JointLimits::UR5E`]).
//!
//! May depend on: [`crate::kinematics`], [`crate::math`], the drivers' profiles, limits and
//! errors.

use super::limits::{check_finite, check_joints, check_motion_args, check_positive};
use super::profile::DoubleS;
use super::{BasePose, Error, Joints};
use crate::kinematics::{ur5e, JointLimits};
use crate::math::{interpolate_pose, pose_from_ur, pose_to_ur, wrap_angle};
use nalgebra::Isometry3;

/// Jerk limit as a multiple of the acceleration limit (1/s): reaches full acceleration in
/// 50 ms, close to a UR controller's ramp.
pub const JERK_FACTOR: f64 = 20.0;

#[derive(Debug, Clone)]
enum Motion {
    Idle,
    Joint {
        from: Joints,
        to: Joints,
        dist: f64,
        prof: DoubleS,
        t: f64,
    },
    Linear {
        from: Isometry3<f64>,
        to: Isometry3<f64>,
        prof: DoubleS,
        t: f64,
    },
    Stop {
        v0: Joints,
        duration: f64,
        t: f64,
    },
    Servo {
        target: Joints,
        max_speed: f64,
        finish: bool,
    },
    Speed {
        qd: Joints,
        accel: f64,
    },
    Stalled,
}

/// A kinematic UR5e arm: positions, velocities and the motion under way.
#[derive(Debug, Clone)]
pub struct ArmSim {
    q: Joints,
    qd: Joints,
    motion: Motion,
    /// The controller's joint limits (the UR5e table).
    pub limits: JointLimits,
    /// Tool offset from the flange.
    pub tool: Isometry3<f64>,
}

impl Default for ArmSim {
    fn default() -> Self {
        use std::f64::consts::FRAC_PI_2;
        Self::new([0.0, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0])
    }
}

#[allow(clippy::needless_range_loop)] // six joints, several arrays in step
impl ArmSim {
    /// An arm at rest at `q`.
    pub fn new(q: Joints) -> Self {
        Self {
            q,
            qd: [0.0; 6],
            motion: Motion::Idle,
            limits: JointLimits::UR5E,
            tool: Isometry3::identity(),
        }
    }

    /// Joint positions.
    pub fn q(&self) -> Joints {
        self.q
    }

    /// Joint velocities.
    pub fn qd(&self) -> Joints {
        self.qd
    }

    /// A motion is under way.
    pub fn is_moving(&self) -> bool {
        !matches!(self.motion, Motion::Idle)
    }

    /// The TCP (flange times tool) in the arm's base frame.
    pub fn tcp(&self) -> Isometry3<f64> {
        ur5e::fk(&self.q) * self.tool
    }

    /// The TCP pose `[x, y, z, rx, ry, rz]`.
    pub fn tcp_pose(&self) -> [f64; 6] {
        pose_to_ur(&self.tcp())
    }

    /// The target of the motion under way (or the current position).
    pub fn target_q(&self) -> Joints {
        match &self.motion {
            Motion::Joint { to, .. } => *to,
            Motion::Servo { target, .. } => *target,
            _ => self.q,
        }
    }

    /// Puts the arm at rest at `q` (no limit check).
    pub fn set_q(&mut self, q: Joints) {
        self.q = q;
        self.qd = [0.0; 6];
        self.motion = Motion::Idle;
    }

    /// Checks a joint vector against the controller's limits.
    pub fn check_limits(&self, q: &Joints) -> Result<(), Error> {
        check_joints(&self.limits, q)
    }

    /// Starts a synchronised joint move: the leading axis follows a double-S profile with
    /// `speed` and `accel`; the others are scaled to arrive at the same time.
    pub fn move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        check_motion_args(speed, accel)?;
        self.check_limits(target)?;
        let dist = target
            .iter()
            .zip(self.q.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let prof = DoubleS::new(dist, speed, accel, accel * JERK_FACTOR);
        self.motion = Motion::Joint {
            from: self.q,
            to: *target,
            dist,
            prof,
            t: 0.0,
        };
        Ok(())
    }

    /// The joint solution of a TCP pose nearest `seed` (the UR5e model's branch rule, no
    /// limits: the caller checks them).
    pub fn ik(&self, pose: &Isometry3<f64>, seed: &Joints) -> Option<Joints> {
        ur5e::ik_near(&(pose * self.tool.inverse()), seed)
    }

    /// Starts a linear TCP move (position interpolated, orientation slerped) with a double-S
    /// profile over the path length (m; radians for a pure rotation). The whole path is checked
    /// for reachability and joint limits before the arm moves.
    pub fn move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        check_motion_args(speed, accel)?;
        check_finite("pose", pose)?;
        let from = self.tcp();
        let to = pose_from_ur(pose);
        let dist = path_length(&from, &to);
        // Check the path at 100 points.
        let mut q = self.q;
        for i in 1..=100 {
            let s = i as f64 / 100.0;
            q = self
                .ik(&interpolate_pose(&from, &to, s), &q)
                .ok_or(Error::Unreachable { pose: *pose })?;
            self.check_limits(&q)?;
        }
        let prof = DoubleS::new(dist, speed, accel, accel * JERK_FACTOR);
        self.motion = Motion::Linear {
            from,
            to,
            prof,
            t: 0.0,
        };
        Ok(())
    }

    /// Decelerates to a stop at `decel` (rad/s^2 on the fastest joint).
    pub fn stop_j(&mut self, decel: f64) -> Result<(), Error> {
        check_positive("decel", decel)?;
        if matches!(self.motion, Motion::Servo { finish: true, .. }) {
            return Ok(());
        }
        let vmax = self.qd.iter().map(|v| v.abs()).fold(0.0, f64::max);
        self.motion = if vmax < 1e-12 {
            self.qd = [0.0; 6];
            Motion::Idle
        } else {
            Motion::Stop {
                v0: self.qd,
                duration: vmax / decel,
                t: 0.0,
            }
        };
        Ok(())
    }

    /// Servo toward `target` (UR `servoj`): tracks it with at most `max_speed` rad/s per joint.
    pub fn servo_j(&mut self, target: &Joints, max_speed: f64) -> Result<(), Error> {
        check_positive("max_speed", max_speed)?;
        self.check_limits(target)?;
        self.motion = Motion::Servo {
            target: *target,
            max_speed,
            finish: false,
        };
        Ok(())
    }

    /// Ends servoing: the arm finishes tracking to the last servo target, then stops there.
    /// Other motions decelerate at `decel` as with [`ArmSim::stop_j`].
    pub fn servo_stop(&mut self, decel: f64) -> Result<(), Error> {
        match &mut self.motion {
            Motion::Servo { finish, .. } => {
                *finish = true;
                Ok(())
            }
            _ => self.stop_j(decel),
        }
    }

    /// Joint speed control (UR `speedj`): velocities approach `qd` at `accel`.
    pub fn speed_j(&mut self, qd: &Joints, accel: f64) -> Result<(), Error> {
        check_positive("accel", accel)?;
        check_finite("qd", qd)?;
        self.motion = Motion::Speed { qd: *qd, accel };
        Ok(())
    }

    /// Stops at once (a protective or emergency stop): velocities go to zero.
    pub fn halt(&mut self) {
        self.qd = [0.0; 6];
        self.motion = Motion::Idle;
    }

    /// Freezes the arm in a motion that never completes (fault injection).
    pub fn stall(&mut self) {
        self.qd = [0.0; 6];
        self.motion = Motion::Stalled;
    }

    /// Advances the arm by `dt` seconds.
    pub fn step(&mut self, dt: f64) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let mut motion = std::mem::replace(&mut self.motion, Motion::Idle);
        let keep = match &mut motion {
            Motion::Idle | Motion::Stalled => {
                self.qd = [0.0; 6];
                true
            }
            Motion::Joint {
                from,
                to,
                dist,
                prof,
                t,
            } => self.step_joint(from, to, *dist, prof, t, dt),
            Motion::Linear { from, to, prof, t } => self.step_linear(from, to, prof, t, dt),
            Motion::Stop { v0, duration, t } => self.step_stop(v0, *duration, t, dt),
            Motion::Servo {
                target,
                max_speed,
                finish,
            } => self.step_servo(target, *max_speed, *finish, dt),
            Motion::Speed { qd, accel } => {
                self.step_speed(qd, *accel, dt);
                true
            }
        };
        if keep {
            self.motion = motion;
        } else {
            self.halt();
        }
    }

    /// One step of a synchronised joint move; `false` when it arrived.
    fn step_joint(
        &mut self,
        from: &Joints,
        to: &Joints,
        dist: f64,
        prof: &DoubleS,
        t: &mut f64,
        dt: f64,
    ) -> bool {
        *t += dt;
        let (p, v) = prof.sample(*t);
        let done = *t >= prof.duration();
        for i in 0..6 {
            let frac = if dist > 0.0 {
                (to[i] - from[i]) / dist
            } else {
                0.0
            };
            self.q[i] = from[i] + frac * p;
            self.qd[i] = frac * v;
        }
        if done {
            self.q = *to;
        }
        !done
    }

    /// One step of a linear TCP move, tracked with the IK; `false` when it arrived or the IK
    /// lost track.
    fn step_linear(
        &mut self,
        from: &Isometry3<f64>,
        to: &Isometry3<f64>,
        prof: &DoubleS,
        t: &mut f64,
        dt: f64,
    ) -> bool {
        *t += dt;
        let (p, _) = prof.sample(*t);
        let total = prof.distance();
        let done = *t >= prof.duration();
        let s = if total > 0.0 { p / total } else { 1.0 };
        let pose = interpolate_pose(from, to, if done { 1.0 } else { s });
        let Some(q) = self.ik(&pose, &self.q) else {
            tracing::trace!("move_l: IK lost track; halting");
            return false;
        };
        for i in 0..6 {
            self.qd[i] = (q[i] - self.q[i]) / dt;
        }
        self.q = q;
        !done
    }

    /// One step of a stop at constant deceleration; `false` when stopped.
    fn step_stop(&mut self, v0: &Joints, duration: f64, t: &mut f64, dt: f64) -> bool {
        let t0 = *t;
        *t = (*t + dt).min(duration);
        let f = |t: f64| t - t * t / (2.0 * duration);
        let ds = f(*t) - f(t0);
        for i in 0..6 {
            self.q[i] += v0[i] * ds;
            self.qd[i] = v0[i] * (1.0 - *t / duration);
        }
        *t < duration
    }

    /// One step of servo tracking; `false` when a finishing servo reached its target.
    fn step_servo(&mut self, target: &Joints, max_speed: f64, finish: bool, dt: f64) -> bool {
        let step = max_speed * dt;
        for i in 0..6 {
            let d = (target[i] - self.q[i]).clamp(-step, step);
            self.q[i] += d;
            self.qd[i] = d / dt;
        }
        // A servo stays "moving" until stopped, as on a UR (servoj is streamed).
        !(finish && self.q == *target)
    }

    /// One step of joint speed control.
    fn step_speed(&mut self, qd: &Joints, accel: f64, dt: f64) {
        let dv = accel * dt;
        for i in 0..6 {
            let v = self.qd[i] + (qd[i] - self.qd[i]).clamp(-dv, dv);
            self.q[i] += (self.qd[i] + v) / 2.0 * dt;
            self.qd[i] = v;
        }
    }
}

#[derive(Debug, Clone)]
struct BaseMotion {
    waypoints: Vec<BasePose>,
    next: usize,
    speed: f64,
    seg_start: BasePose,
    /// Path length covered along the current segment (m; 0.25 m per radian of turning).
    done: f64,
}

/// A kinematic mobile base: follows a polyline of waypoints at a constant speed, turning
/// toward each waypoint's heading along the segment (0.25 m of path per radian when turning
/// on the spot).
#[derive(Debug, Clone, Default)]
pub struct BaseSim {
    pose: BasePose,
    motion: Option<BaseMotion>,
}

impl BaseSim {
    /// A base at rest at `pose`.
    pub fn new(pose: BasePose) -> Self {
        Self { pose, motion: None }
    }

    /// The pose.
    pub fn pose(&self) -> BasePose {
        self.pose
    }

    /// Puts the base at rest at `pose`.
    pub fn set_pose(&mut self, pose: BasePose) {
        self.pose = pose;
        self.motion = None;
    }

    /// Whether it is following waypoints.
    pub fn is_moving(&self) -> bool {
        self.motion.is_some()
    }

    /// Starts along `waypoints` at `speed` (m/s); an empty list stops.
    pub fn start(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error> {
        check_positive("speed", speed)?;
        for w in waypoints {
            for v in [w.x, w.y, w.theta] {
                if !v.is_finite() {
                    return Err(Error::InvalidArgument {
                        name: "waypoint",
                        value: v,
                    });
                }
            }
        }
        self.motion = (!waypoints.is_empty()).then(|| BaseMotion {
            waypoints: waypoints.to_vec(),
            next: 0,
            speed,
            seg_start: self.pose,
            done: 0.0,
        });
        Ok(())
    }

    /// Stops at once.
    pub fn halt(&mut self) {
        self.motion = None;
    }

    /// Keeps the motion but never advances it (fault injection).
    pub fn stall(&mut self) {
        if let Some(m) = &mut self.motion {
            m.speed = 0.0;
        }
    }

    /// Jumps to the last waypoint.
    pub fn finish(&mut self) {
        if let Some(m) = self.motion.take()
            && let Some(last) = m.waypoints.last()
        {
            self.pose = *last;
        }
    }

    /// Advances by `dt` seconds.
    pub fn step(&mut self, dt: f64) {
        let Some(m) = &mut self.motion else { return };
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let mut budget = m.speed * dt;
        while budget > 0.0 {
            let Some(goal) = m.waypoints.get(m.next).copied() else {
                break;
            };
            let seg_dth = wrap_angle(goal.theta - m.seg_start.theta);
            let seg_lin =
                ((goal.x - m.seg_start.x).powi(2) + (goal.y - m.seg_start.y).powi(2)).sqrt();
            let seg_len = seg_lin.max(seg_dth.abs() * 0.25);
            // progress is counted along the segment, not read back from the pose: a segment
            // that is mostly a turn over a tiny distance would otherwise never advance
            let left = (seg_len - m.done).max(0.0);
            if left <= budget {
                budget -= left;
                self.pose = goal;
                m.seg_start = goal;
                m.next += 1;
                m.done = 0.0;
            } else {
                m.done += budget;
                let f = (m.done / seg_len).min(1.0);
                self.pose.x = m.seg_start.x + (goal.x - m.seg_start.x) * f;
                self.pose.y = m.seg_start.y + (goal.y - m.seg_start.y) * f;
                self.pose.theta = wrap_angle(m.seg_start.theta + seg_dth * f);
                budget = 0.0;
            }
        }
        if m.next >= m.waypoints.len() {
            self.motion = None;
        }
    }
}

/// The profile length of a Cartesian move: metres, or radians for a pure rotation.
fn path_length(from: &Isometry3<f64>, to: &Isometry3<f64>) -> f64 {
    let lin = (to.translation.vector - from.translation.vector).norm();
    if lin > 1e-6 {
        lin
    } else {
        from.rotation.angle_to(&to.rotation)
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn run(arm: &mut ArmSim, seconds: f64) {
        let n = (seconds / 0.002).round() as usize;
        for _ in 0..n {
            arm.step(0.002);
        }
    }

    #[test]
    fn a_turn_over_a_tiny_distance_finishes() {
        // a waypoint a nanometre away but turned by 3 rad: 0.75 m of turning at 0.5 m/s
        let start = BasePose {
            x: 6.0,
            y: 5.7,
            theta: 0.0,
        };
        let mut base = BaseSim::new(start);
        let goal = BasePose {
            x: 6.0 + 1e-9,
            y: 5.7,
            theta: 3.0,
        };
        let next = BasePose {
            x: 5.0,
            y: 5.7,
            theta: 3.0,
        };
        base.start(&[goal, next], 0.5).unwrap();
        let mut t: f64 = 0.0;
        while base.is_moving() && t < 10.0 {
            base.step(0.01);
            t += 0.01;
        }
        assert!(
            !base.is_moving(),
            "still moving after {t:.2} s at {:?}",
            base.pose()
        );
        // 0.75 m of turning and 1 m of driving
        assert!((t - 3.5).abs() < 0.05, "{t}");
        assert!((base.pose().x - 5.0).abs() < 1e-9);
    }

    #[test]
    fn move_j_arrives_exactly_and_respects_speed() {
        let mut arm = ArmSim::default();
        let target = [0.5, -1.2, 1.0, -1.0, -1.5, 0.3];
        arm.move_j(&target, 1.0, 2.0).unwrap();
        let mut vmax: f64 = 0.0;
        for _ in 0..2000 {
            arm.step(0.002);
            vmax = vmax.max(arm.qd().iter().map(|v| v.abs()).fold(0.0, f64::max));
        }
        assert!(!arm.is_moving());
        assert_eq!(arm.q(), target);
        assert!(vmax <= 1.0 + 1e-9 && vmax > 0.3, "{vmax}");
    }

    #[test]
    fn move_j_rejects_out_of_limit() {
        let mut arm = ArmSim::default();
        let err = arm
            .move_j(&[0.0, 0.0, 3.5, 0.0, 0.0, 0.0], 1.0, 1.0)
            .unwrap_err();
        assert!(matches!(err, Error::OutOfLimit { joint: 2, .. }), "{err}");
        assert!(matches!(
            arm.move_j(&[0.0; 6], -1.0, 1.0),
            Err(Error::InvalidArgument { .. })
        ));
    }

    #[test]
    fn move_l_goes_straight() {
        let mut arm = ArmSim::default();
        let start = arm.tcp_pose();
        let mut goal = start;
        goal[0] += 0.1;
        goal[2] -= 0.05;
        arm.move_l(&goal, 0.25, 1.2).unwrap();
        let mut off_line: f64 = 0.0;
        for _ in 0..2000 {
            arm.step(0.002);
            let p = arm.tcp_pose();
            // distance from the line start-goal in the x-z plane, and y constant
            let (dx, dz) = (goal[0] - start[0], goal[2] - start[2]);
            let n = (dx * dx + dz * dz).sqrt();
            let d = ((p[0] - start[0]) * dz - (p[2] - start[2]) * dx).abs() / n;
            off_line = off_line.max(d).max((p[1] - start[1]).abs());
        }
        assert!(!arm.is_moving());
        let p = arm.tcp_pose();
        for i in 0..6 {
            assert!((p[i] - goal[i]).abs() < 1e-6, "{p:?} vs {goal:?}");
        }
        assert!(off_line < 1e-6, "{off_line}");
    }

    #[test]
    fn move_l_ends_on_the_branch_the_skills_plan_with() {
        // The arm tracks a line with the model's branch rule, so it ends where the skills'
        // analytic IK (nearest the start) says it would.
        let mut arm = ArmSim {
            tool: Isometry3::translation(0.0, 0.0, 0.15),
            ..ArmSim::default()
        };
        let start = arm.q();
        let mut goal = arm.tcp_pose();
        goal[0] += 0.08;
        goal[1] -= 0.05;
        arm.move_l(&goal, 0.25, 1.2).unwrap();
        run(&mut arm, 3.0);
        assert!(!arm.is_moving());
        let flange = pose_from_ur(&goal) * arm.tool.inverse();
        let planned = ur5e::ik(&flange, &start)[0];
        for i in 0..6 {
            assert!(
                (arm.q()[i] - planned[i]).abs() < 1e-9,
                "{:?} vs {planned:?}",
                arm.q()
            );
        }
    }

    #[test]
    fn move_l_unreachable_is_an_error() {
        let mut arm = ArmSim::default();
        let err = arm
            .move_l(&[3.0, 0.0, 0.0, 0.0, 3.1, 0.0], 0.25, 1.2)
            .unwrap_err();
        assert!(
            matches!(err, Error::Unreachable { .. } | Error::OutOfLimit { .. }),
            "{err}"
        );
        assert!(!arm.is_moving());
    }

    #[test]
    fn stop_j_decelerates() {
        let mut arm = ArmSim::default();
        arm.move_j(&[2.0, -1.57, 1.57, -1.57, -1.57, 0.0], 1.0, 2.0)
            .unwrap();
        run(&mut arm, 1.0);
        let v = arm.qd()[0];
        assert!(v > 0.9, "{v}");
        arm.stop_j(2.0).unwrap();
        run(&mut arm, 0.2);
        assert!((arm.qd()[0] - (v - 0.4)).abs() < 0.01, "{:?}", arm.qd());
        run(&mut arm, 1.0);
        assert!(!arm.is_moving());
        assert!(arm.q()[0] < 2.0);
    }
}
