//! Grasp geometry for shelf items: front grasps, pre-grasp and lift offsets, and analytic IK
//! chains (each solution nearest the previous one, so the arm never flips between stages).

use crate::drivers::Joints;
use crate::kinematics::ur5e;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A tucked arm pose for driving.
pub const STOW: Joints = [0.0, -2.2, 2.0, -1.37, -std::f64::consts::FRAC_PI_2, 0.0];
/// Where the arm's base sits on the mobile base (forward, left, up; metres).
pub const ARM_MOUNT: [f64; 3] = [0.0, 0.0, 0.55];
/// Flange to finger point of the parallel gripper (metres along the tool axis).
pub const TOOL_LENGTH: f64 = 0.15;
/// Pre-grasp distance back along the approach (m).
pub const PRE_GRASP: f64 = 0.12;
/// Lift after grasping (m).
pub const LIFT: f64 = 0.03;
/// Height above the board at which a placed item is released (m).
pub const HOVER: f64 = 0.01;

/// World pose of a front grasp at `centre`, approaching along `dir` (horizontal, unit), the
/// fingers closing horizontally across the item.
///
/// ```
/// let p = shelfbot::skills::store::geometry::grasp_pose([1.0, 2.0, 0.5], [0.0, 1.0]);
/// assert!((p.translation.z - 0.5).abs() < 1e-12);
/// // the tool z axis points along the approach
/// let z = p.rotation * nalgebra::Vector3::z();
/// assert!((z.y - 1.0).abs() < 1e-12);
/// ```
pub fn grasp_pose(centre: [f64; 3], dir: [f64; 2]) -> Isometry3<f64> {
    let z = Vector3::new(dir[0], dir[1], 0.0).normalize();
    let y = Vector3::new(0.0, 0.0, -1.0);
    let x = y.cross(&z);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::new(centre[0], centre[1], centre[2]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// `p` moved by `d` (world frame), same orientation.
pub fn offset(p: &Isometry3<f64>, d: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p.translation.vector + d), p.rotation)
}

/// `p` turned by `angle` about its own tool (approach) axis.
pub fn turn_about_tool(p: &Isometry3<f64>, angle: f64) -> Isometry3<f64> {
    p * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle)
}

/// Joint targets that put the finger point at each world pose in turn, for an arm whose base
/// is at `arm_base` (world frame), starting from `q0`. Each solution is the analytic solution
/// nearest the previous one. `Err` names the first unreachable pose.
pub fn ik_chain(
    arm_base: &Isometry3<f64>,
    poses: &[Isometry3<f64>],
    q0: &Joints,
) -> Result<Vec<Joints>, String> {
    let tool = Isometry3::translation(0.0, 0.0, TOOL_LENGTH);
    let mut q = *q0;
    let mut out = Vec::with_capacity(poses.len());
    for (k, p) in poses.iter().enumerate() {
        let target = arm_base.inverse() * p * tool.inverse();
        let sols = ur5e::ik(&target, &q);
        let Some(s) = sols.first() else {
            return Err(format!(
                "unreachable: no IK solution for stage {} (tool at ({:.3}, {:.3}, {:.3}) in the arm frame)",
                k + 1,
                target.translation.x,
                target.translation.y,
                target.translation.z
            ));
        };
        q = *s;
        out.push(q);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_reaches_a_shelf_front_and_fails_far_away() {
        let base = Isometry3::translation(0.0, 0.0, ARM_MOUNT[2]);
        let g = grasp_pose([0.6, 0.0, 0.8], [1.0, 0.0]);
        let back = offset(&g, Vector3::new(-PRE_GRASP, 0.0, 0.0));
        let qs = ik_chain(&base, &[back, g], &STOW).unwrap();
        assert_eq!(qs.len(), 2);
        let far = grasp_pose([3.0, 0.0, 0.8], [1.0, 0.0]);
        let e = ik_chain(&base, &[g, far], &STOW).unwrap_err();
        assert!(e.contains("stage 2"), "{e}");
    }
}
