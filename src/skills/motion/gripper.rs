//! # gripper: a parallel-jaw gripper in the spirit of the Robotiq 2F-85
//!
//! The fingers move at a set speed towards the commanded width; when they meet an object the grip
//! force rises with the contact stiffness until it reaches the force limit, where they stop and
//! the gripper reports [`GripStatus::ObjectDetected`] (Robotiq's `gOBJ = 2`). Reaching the target
//! width without contact reports [`GripStatus::AtPosition`] (`gOBJ = 3`): after a close command,
//! an empty gripper.
//!
//! ```
//! use shelfbot::skills::motion::gripper::{ParallelGripper, GripStatus};
//! let g = ParallelGripper::default();
//! let r = g.close(0.085, Some(0.06));
//! assert!(matches!(r.status, GripStatus::ObjectDetected));
//! // Stops once 40 N builds up at 20,000 N/m: 2 mm of squeeze past the 60 mm object.
//! assert!((r.width - 0.058).abs() < 1e-12);
//! let e = g.close(0.085, None);
//! assert!(matches!(e.status, GripStatus::AtPosition) && e.width == 0.0);
//! ```

/// Gripper parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParallelGripper {
    /// Largest opening (m); the 2F-85 opens 85 mm.
    pub max_opening: f64,
    /// Finger speed (m/s); the 2F-85 moves at 20-150 mm/s.
    pub speed: f64,
    /// Grip force limit (N); the 2F-85 grips with 20-235 N.
    pub force_limit: f64,
    /// Combined stiffness of pads and object (N/m).
    pub contact_stiffness: f64,
}

impl Default for ParallelGripper {
    /// 85 mm stroke, 0.1 m/s, 40 N, 20,000 N/m.
    fn default() -> Self {
        Self {
            max_opening: 0.085,
            speed: 0.1,
            force_limit: 40.0,
            contact_stiffness: 20_000.0,
        }
    }
}

/// How a gripper motion ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripStatus {
    /// Stopped on the force limit: an object is held.
    ObjectDetected,
    /// Reached the commanded width without contact (after a close: nothing in the gripper).
    AtPosition,
}

/// Result of a gripper motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripReport {
    /// How it ended.
    pub status: GripStatus,
    /// Final opening (m).
    pub width: f64,
    /// Final grip force (N).
    pub force: f64,
    /// Time taken (s).
    pub duration: f64,
}

/// A gripper command, as a motion segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperCommand {
    /// Open to a width (m).
    Open {
        /// Target width.
        width: f64,
    },
    /// Close until contact at the force limit, or fully.
    Close {
        /// Force limit (N).
        force: f64,
    },
}

impl ParallelGripper {
    /// Closes from `from_width` on an object of width `object` (`None` = nothing between the
    /// fingers).
    pub fn close(&self, from_width: f64, object: Option<f64>) -> GripReport {
        self.move_to(from_width, 0.0, object)
    }

    /// Opens from `from_width` to `to_width` (clamped to the stroke); never detects an object.
    pub fn open(&self, from_width: f64, to_width: f64) -> GripReport {
        let from = from_width.clamp(0.0, self.max_opening);
        let to = to_width.clamp(0.0, self.max_opening);
        GripReport {
            status: GripStatus::AtPosition,
            width: to,
            force: 0.0,
            duration: (to - from).abs() / self.speed.max(1e-9),
        }
    }

    /// Moves the fingers from `from` towards `to`, stopping on the force limit against `object`.
    pub fn move_to(&self, from: f64, to: f64, object: Option<f64>) -> GripReport {
        let from = from.clamp(0.0, self.max_opening);
        let to = to.clamp(0.0, self.max_opening);
        let speed = self.speed.max(1e-9);
        if let Some(w) = object.filter(|w| *w > to && *w <= from && w.is_finite()) {
            let squeeze = self.force_limit / self.contact_stiffness.max(1e-9);
            let stop = (w - squeeze).max(to);
            let force = self.contact_stiffness * (w - stop);
            if force >= self.force_limit - 1e-9 {
                return GripReport {
                    status: GripStatus::ObjectDetected,
                    width: stop,
                    force,
                    duration: (from - stop) / speed,
                };
            }
            // The target width is reached before the force limit: contact, but at position.
            return GripReport {
                status: GripStatus::AtPosition,
                width: to,
                force,
                duration: (from - to) / speed,
            };
        }
        GripReport {
            status: GripStatus::AtPosition,
            width: to,
            force: 0.0,
            duration: (from - to).abs() / speed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_wider_than_the_opening_is_not_detected() {
        let g = ParallelGripper::default();
        // The fingers start at 50 mm, the object is 60 mm: nothing between them.
        let r = g.close(0.05, Some(0.06));
        assert_eq!(r.status, GripStatus::AtPosition);
        assert_eq!(r.width, 0.0);
    }

    #[test]
    fn open_takes_stroke_over_speed() {
        let g = ParallelGripper::default();
        let r = g.open(0.0, 1.0);
        assert_eq!(r.width, 0.085);
        assert!((r.duration - 0.85).abs() < 1e-12);
    }
}
