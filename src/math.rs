//! # math: the geometry types shared by kinematics, grasping and navigation
//!
//! One set of aliases so signatures read as concrete geometry: [`Pose`] is a rigid transform
//! (metres, radians), [`Joints`] the six UR5e joint angles in radians, [`Point3`] / [`Vector3`]
//! points and directions. Everything is `f64`.
//!
//! Poses cross the UR controller boundary as `[x, y, z, rx, ry, rz]`: position in metres and a
//! rotation vector (axis times angle, radians), the format of `actual_TCP_pose`; see
//! [`pose_from_ur`] and [`pose_to_ur`].
//!
//! May depend on: nothing else in the crate (nalgebra only).

pub use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// A rigid transform: rotation then translation, in metres and radians.
pub type Pose = Isometry3<f64>;

/// Six joint angles in radians (base, shoulder, elbow, wrist 1, wrist 2, wrist 3 for the UR5e).
pub type Joints = [f64; 6];

/// Builds a [`Pose`] from the UR controller format `[x, y, z, rx, ry, rz]` (rotation vector).
///
/// ```
/// use shelfbot::math::{pose_from_ur, pose_to_ur};
/// let p = pose_from_ur(&[0.1, 0.2, 0.3, 0.0, 0.0, std::f64::consts::FRAC_PI_2]);
/// // A quarter turn about z maps x onto y.
/// let x = p.rotation * nalgebra::Vector3::x();
/// assert!((x - nalgebra::Vector3::y()).norm() < 1e-12);
/// let back = pose_to_ur(&p);
/// assert!((back[5] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
/// ```
pub fn pose_from_ur(v: &[f64; 6]) -> Pose {
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(v[3], v[4], v[5])),
    )
}

/// The UR controller format `[x, y, z, rx, ry, rz]` of a [`Pose`]; the rotation angle is in
/// `[0, pi]`.
///
/// A half turn has two rotation vectors, `v` and `-v`; which one rounding picks would depend
/// on the last bit of the rotation, so within [`HALF_TURN_TOL`] of pi the vector whose first
/// non-zero component is positive is returned: the same rotation gives the same six numbers.
///
/// ```
/// use shelfbot::math::{pose_from_ur, pose_to_ur};
/// let down = [0.4, 0.1, 0.3, 2.221441469079183, -2.221441469079183, 0.0];
/// let v = pose_to_ur(&pose_from_ur(&down));
/// assert!(v[3] > 0.0 && v[4] < 0.0);
/// let flipped = pose_to_ur(&pose_from_ur(&[0.4, 0.1, 0.3, -2.221441469079183, 2.221441469079183, 0.0]));
/// assert!((flipped[3] - v[3]).abs() < 1e-12 && (flipped[4] - v[4]).abs() < 1e-12);
/// ```
pub fn pose_to_ur(p: &Pose) -> [f64; 6] {
    let t = p.translation.vector;
    let mut r = p.rotation.scaled_axis();
    let first = r.iter().copied().find(|c| c.abs() > 1e-9).unwrap_or(0.0);
    if r.norm() > std::f64::consts::PI - HALF_TURN_TOL && first < 0.0 {
        r = -r;
    }
    [t.x, t.y, t.z, r.x, r.y, r.z]
}

/// How close to pi (rad) a rotation angle must be for [`pose_to_ur`] to treat it as a half
/// turn.
pub const HALF_TURN_TOL: f64 = 1e-9;

/// Distance between two poses: `(translation in m, rotation angle in rad)`.
///
/// The angle is computed as `2 atan2(|v|, |w|)` of the relative quaternion, which stays accurate
/// for tiny angles (an `acos` of the trace loses half the digits there).
///
/// ```
/// use shelfbot::math::{pose_error, Pose};
/// let a = Pose::translation(1.0, 0.0, 0.0);
/// let b = Pose::translation(1.0, 0.0, 1e-10);
/// let (dt, dr) = pose_error(&a, &b);
/// assert!((dt - 1e-10).abs() < 1e-20 && dr == 0.0);
/// ```
pub fn pose_error(a: &Pose, b: &Pose) -> (f64, f64) {
    let dt = (a.translation.vector - b.translation.vector).norm();
    let q = a.rotation.inverse() * b.rotation;
    let dr = 2.0 * q.imag().norm().atan2(q.w.abs());
    (dt, dr)
}

/// Wraps an angle to `[-pi, pi)`: the one angle wrap of the crate (headings, joint angles).
///
/// An angle already in range is returned unchanged; a half turn is `-pi`, so a base told to
/// turn by exactly half a turn turns clockwise.
///
/// ```
/// use shelfbot::math::wrap_angle;
/// use std::f64::consts::PI;
/// assert_eq!(wrap_angle(PI), -PI);
/// assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
/// assert_eq!(wrap_angle(0.5), 0.5);
/// ```
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    if (-PI..PI).contains(&a) {
        return a;
    }
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// The pose a fraction `s` of the way from `a` to `b`: translation linearly, rotation by
/// slerp (at a half turn, where slerp has no unique path, the rotation of `b`).
///
/// ```
/// use shelfbot::math::{interpolate_pose, Pose};
/// let m = interpolate_pose(&Pose::translation(0.0, 0.0, 0.0), &Pose::translation(1.0, 2.0, 0.0), 0.5);
/// assert!((m.translation.vector - nalgebra::Vector3::new(0.5, 1.0, 0.0)).norm() < 1e-15);
/// ```
pub fn interpolate_pose(a: &Pose, b: &Pose, s: f64) -> Pose {
    let t = a.translation.vector.lerp(&b.translation.vector, s);
    let r = a
        .rotation
        .try_slerp(&b.rotation, s, 1e-9)
        .unwrap_or(b.rotation);
    Pose::from_parts(t.into(), r)
}

/// Largest absolute per-joint difference.
pub fn joints_max_diff(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
