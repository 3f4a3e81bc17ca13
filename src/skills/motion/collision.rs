//! # collision: the arm as capsules, the world as boxes (parry3d-f64)
//!
//! The UR5e links are capsules between consecutive DH frame origins (radii from the UR5e
//! datasheet's link diameters, rounded up), the gripper is a capsule body plus two finger boxes
//! whose spacing follows the opening, and a held item is a box fixed to the flange. World objects
//! (shelf boards, neighbouring items, the buffer) are oriented boxes. Self-collision is not
//! checked (the UR5e's joint limits and the grasp poses used here keep links apart).
//!
//! ```
//! use shelfbot::skills::motion::collision::{ArmModel, BoxObstacle, World};
//! use shelfbot::math::{Pose, Vector3};
//! let world = World { obstacles: vec![BoxObstacle::new("wall", Pose::translation(-0.5, 0.0, 0.3), Vector3::new(0.01, 1.0, 1.0))] };
//! let arm = ArmModel::default();
//! // At home the arm lies along -x through x = -0.5: it hits the wall.
//! let hit = world.check(&arm, &[0.0; 6], None).unwrap_err();
//! assert_eq!(hit.object, "wall");
//! ```
//!
//! May depend on: [`crate::kinematics`], [`crate::math`].

use crate::kinematics::ur5e;
use crate::math::{Joints, Point3, Pose, Vector3};
use parry3d_f64::query;
use parry3d_f64::shape::{Capsule, Cuboid};

/// An oriented box in the robot base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxObstacle {
    /// Name used in collision reports (e.g. `board_2`, `item_3`).
    pub name: String,
    /// Centre and orientation.
    pub pose: Pose,
    /// Half extents along the box axes (m).
    pub half_extents: Vector3<f64>,
}

impl BoxObstacle {
    /// A box named `name` at `pose` with `half_extents`.
    pub fn new(name: &str, pose: Pose, half_extents: Vector3<f64>) -> Self {
        Self {
            name: name.to_string(),
            pose,
            half_extents,
        }
    }
}

/// Collision objects of the world.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct World {
    /// The boxes.
    pub obstacles: Vec<BoxObstacle>,
}

/// Geometry of the arm and its parallel gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmModel {
    /// Capsule radius of each link segment: base-shoulder, upper arm, forearm, wrist 1, wrist 2,
    /// wrist 3 (m).
    pub link_radii: [f64; 6],
    /// Gripper body: a capsule along the tool axis from the flange to this length (m).
    pub gripper_body_length: f64,
    /// Gripper body radius (m).
    pub gripper_body_radius: f64,
    /// Distance from the flange to the tool centre point between the finger pads (m).
    pub tcp_offset: f64,
    /// Finger pad length along the tool axis, centred on the TCP (m).
    pub finger_length: f64,
    /// Finger thickness along the closing axis (m).
    pub finger_thickness: f64,
    /// Finger width across the closing axis (m).
    pub finger_width: f64,
    /// Extra clearance required around every shape (m).
    pub margin: f64,
}

impl Default for ArmModel {
    /// UR5e with a Robotiq 2F-85-like gripper: TCP 0.15 m from the flange, fingers 0.05 m long,
    /// 0.01 m thick, 0.022 m wide; body capsule r = 0.04 m ending 0.12 m from the flange; 5 mm margin.
    fn default() -> Self {
        Self {
            link_radii: [0.075, 0.06, 0.05, 0.045, 0.045, 0.045],
            gripper_body_length: 0.08,
            gripper_body_radius: 0.04,
            tcp_offset: 0.15,
            finger_length: 0.05,
            finger_thickness: 0.01,
            finger_width: 0.022,
            margin: 0.005,
        }
    }
}

impl ArmModel {
    /// The flange-to-TCP transform (along the tool z axis).
    pub fn tcp(&self) -> Pose {
        Pose::translation(0.0, 0.0, self.tcp_offset)
    }
}

/// An item held by the gripper: a box fixed to the flange.
#[derive(Debug, Clone, PartialEq)]
pub struct Attached {
    /// Name of the item.
    pub name: String,
    /// Item centre in the flange frame.
    pub in_flange: Pose,
    /// Half extents.
    pub half_extents: Vector3<f64>,
}

/// A reported collision.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    /// Robot part: `link_0`..`link_5`, `gripper_body`, `finger_left`, `finger_right`, or
    /// `held:<item>`.
    pub link: String,
    /// World object name.
    pub object: String,
}

/// What the gripper looks like during a check.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperState<'a> {
    /// Finger opening (m, inner pad distance).
    pub opening: f64,
    /// Held item, if any.
    pub attached: Option<&'a Attached>,
}

enum Part {
    Capsule(Capsule),
    Box(Pose, Cuboid),
}

impl World {
    /// Checks the arm at `q` (with the gripper open at 0.085 m, or as `gripper` says) against
    /// every obstacle; `Err(hit)` names the first collision.
    pub fn check(
        &self,
        arm: &ArmModel,
        q: &Joints,
        gripper: Option<&GripperState<'_>>,
    ) -> Result<(), Hit> {
        self.check_except(arm, q, gripper, &[])
    }

    /// Like [`World::check`], ignoring obstacles named in `ignore` (the item being grasped).
    pub fn check_except(
        &self,
        arm: &ArmModel,
        q: &Joints,
        gripper: Option<&GripperState<'_>>,
        ignore: &[&str],
    ) -> Result<(), Hit> {
        let parts = robot_parts(arm, q, gripper);
        for ob in &self.obstacles {
            if ignore.contains(&ob.name.as_str()) {
                continue;
            }
            let cub = Cuboid::new(ob.half_extents);
            for (name, part) in &parts {
                let d = match part {
                    Part::Capsule(c) => query::distance(&Pose::identity(), c, &ob.pose, &cub),
                    Part::Box(p, b) => query::distance(p, b, &ob.pose, &cub),
                };
                // Unsupported cannot happen for capsule/cuboid pairs; treat it as a collision.
                if d.map(|d| d <= arm.margin).unwrap_or(true) {
                    return Err(Hit {
                        link: name.clone(),
                        object: ob.name.clone(),
                    });
                }
            }
        }
        Ok(())
    }
}

fn robot_parts(
    arm: &ArmModel,
    q: &Joints,
    gripper: Option<&GripperState<'_>>,
) -> Vec<(String, Part)> {
    let f = ur5e::fk_frames(q);
    let mut out = Vec::with_capacity(10);
    // Link capsules between frame origins. Frame 3 -> 4 is the d4 offset along z3, so the wrist
    // capsules chain 3-4-5-6; the base capsule spans base to shoulder.
    for i in 0..6 {
        let a = Point3::from(f[i].translation.vector);
        let b = Point3::from(f[i + 1].translation.vector);
        out.push((
            format!("link_{i}"),
            Part::Capsule(Capsule::new(a, b, arm.link_radii[i])),
        ));
    }
    let flange = f[6];
    let z = flange.rotation * Vector3::z();
    let o = flange.translation.vector;
    out.push((
        "gripper_body".to_string(),
        Part::Capsule(Capsule::new(
            Point3::from(o + z * arm.gripper_body_radius),
            Point3::from(o + z * arm.gripper_body_length),
            arm.gripper_body_radius,
        )),
    ));
    let opening = gripper.map(|g| g.opening).unwrap_or(0.085);
    let finger_centre_z = arm.tcp_offset;
    let half = Vector3::new(
        arm.finger_width * 0.5,
        arm.finger_thickness * 0.5,
        arm.finger_length * 0.5,
    );
    for (name, side) in [("finger_left", 1.0), ("finger_right", -1.0)] {
        let y = side * (opening * 0.5 + arm.finger_thickness * 0.5);
        let p = flange * Pose::translation(0.0, y, finger_centre_z);
        out.push((name.to_string(), Part::Box(p, Cuboid::new(half))));
    }
    if let Some(att) = gripper.and_then(|g| g.attached) {
        out.push((
            format!("held:{}", att.name),
            Part::Box(flange * att.in_flange, Cuboid::new(att.half_extents)),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_space_is_free_and_fingers_follow_the_opening() {
        let arm = ArmModel::default();
        let q = [0.0, -1.5, 1.5, -1.57, -1.57, 0.0];
        let world = World::default();
        assert!(world.check(&arm, &q, None).is_ok());
        // A thin post exactly between the fingers: free when open, hit when closed.
        let tcp = ur5e::fk(&q) * arm.tcp();
        let post = World {
            obstacles: vec![BoxObstacle::new(
                "post",
                tcp,
                Vector3::new(0.005, 0.005, 0.005),
            )],
        };
        let open = GripperState {
            opening: 0.085,
            attached: None,
        };
        assert!(post.check_except(&arm, &q, Some(&open), &[]).is_ok());
        let closed = GripperState {
            opening: 0.0,
            attached: None,
        };
        let hit = post.check(&arm, &q, Some(&closed)).unwrap_err();
        assert!(hit.link.starts_with("finger"));
        assert!(post
            .check_except(&arm, &q, Some(&closed), &["post"])
            .is_ok());
    }
}
