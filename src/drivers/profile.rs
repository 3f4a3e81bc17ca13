//! Jerk-limited (double-S) rest-to-rest profiles (Biagiotti & Melchiorri, "Trajectory
//! Planning for Automatic Machines and Robots", sec. 3.4, the symmetric case `v0 = v1 = 0`).
//!
//! May depend on: nothing else in the crate.

/// A symmetric rest-to-rest double-S profile over a distance `h >= 0`: jerk `+-j`, peak
/// acceleration `alim <= amax`, peak velocity `vlim <= vmax`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoubleS {
    h: f64,
    j: f64,
    tj: f64,
    ta: f64,
    tv: f64,
    alim: f64,
    vlim: f64,
}

impl DoubleS {
    /// The time-optimal profile for distance `h` under the limits. Non-positive or non-finite
    /// inputs give the empty profile (duration 0).
    pub fn new(h: f64, vmax: f64, amax: f64, jmax: f64) -> Self {
        let empty = Self {
            h: 0.0,
            j: 0.0,
            tj: 0.0,
            ta: 0.0,
            tv: 0.0,
            alim: 0.0,
            vlim: 0.0,
        };
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !(ok(h) && ok(vmax) && ok(amax) && ok(jmax)) {
            return empty;
        }
        let j = jmax;
        let (mut tj, mut ta);
        if vmax * jmax >= amax * amax {
            tj = amax / jmax;
            ta = tj + vmax / amax;
        } else {
            tj = (vmax / jmax).sqrt();
            ta = 2.0 * tj;
        }
        let mut alim = j * tj;
        let mut vlim = (ta - tj) * alim;
        let mut tv = h / vlim - ta;
        if tv < 0.0 {
            // vmax is not reached.
            tv = 0.0;
            tj = amax / jmax;
            let delta = amax.powi(4) / (jmax * jmax) + 4.0 * h * amax;
            ta = (amax * amax / jmax + delta.sqrt()) / (2.0 * amax);
            if ta < 2.0 * tj {
                // amax is not reached either.
                tj = (h / (2.0 * j)).cbrt();
                ta = 2.0 * tj;
            }
            alim = j * tj;
            vlim = (ta - tj) * alim;
        }
        Self {
            h,
            j,
            tj,
            ta,
            tv,
            alim,
            vlim,
        }
    }

    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        2.0 * self.ta + self.tv
    }

    /// Distance.
    pub fn distance(&self) -> f64 {
        self.h
    }

    /// Peak velocity.
    pub fn peak_velocity(&self) -> f64 {
        self.vlim
    }

    /// Peak acceleration.
    pub fn peak_acceleration(&self) -> f64 {
        self.alim
    }

    /// Position and velocity at time `t` (clamped to `[0, duration]`).
    pub fn sample(&self, t: f64) -> (f64, f64) {
        let total = self.duration();
        if t.is_nan() || t <= 0.0 || total <= 0.0 {
            return (0.0, 0.0);
        }
        if t >= total {
            return (self.h, 0.0);
        }
        if t > total / 2.0 {
            let (p, v) = self.first_half(total - t);
            return (self.h - p, v);
        }
        self.first_half(t)
    }

    fn first_half(&self, t: f64) -> (f64, f64) {
        let Self {
            j,
            tj,
            ta,
            alim,
            vlim,
            ..
        } = *self;
        if t < tj {
            (j * t.powi(3) / 6.0, j * t * t / 2.0)
        } else if t < ta - tj {
            (
                alim / 6.0 * (3.0 * t * t - 3.0 * tj * t + tj * tj),
                alim * (t - tj / 2.0),
            )
        } else if t < ta {
            let r = ta - t;
            (
                vlim * ta / 2.0 - vlim * r + j * r.powi(3) / 6.0,
                vlim - j * r * r / 2.0,
            )
        } else {
            (vlim * ta / 2.0 + vlim * (t - ta), vlim)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(h: f64, v: f64, a: f64, j: f64) {
        let p = DoubleS::new(h, v, a, j);
        let n = 20_000;
        let dt = p.duration() / n as f64;
        let (mut prev_p, mut prev_v) = (0.0, 0.0);
        for i in 1..=n {
            let (x, xd) = p.sample(i as f64 * dt);
            assert!(xd <= v + 1e-9, "velocity {xd} > {v}");
            assert!(x + 1e-12 >= prev_p, "position not monotone");
            // velocity is the derivative of position
            let fd = (x - prev_p) / dt;
            assert!(
                (fd - (xd + prev_v) / 2.0).abs() < 1e-3 * v.max(1.0),
                "fd {fd} vs {xd}"
            );
            let acc = (xd - prev_v) / dt;
            assert!(acc.abs() <= a * 1.001 + 1e-6, "acceleration {acc} > {a}");
            prev_p = x;
            prev_v = xd;
        }
        assert!((prev_p - h).abs() < 1e-12);
        assert!(prev_v.abs() < 1e-12);
    }

    #[test]
    fn all_cases_respect_limits_and_arrive() {
        check(2.0, 1.0, 2.0, 20.0); // cruise phase
        check(0.1, 1.0, 2.0, 20.0); // vmax not reached
        check(0.001, 1.0, 2.0, 20.0); // amax not reached
        check(1.0, 0.2, 4.0, 10.0); // vmax * j < amax^2
    }

    #[test]
    fn degenerate_inputs_are_empty() {
        assert_eq!(DoubleS::new(0.0, 1.0, 1.0, 1.0).duration(), 0.0);
        assert_eq!(DoubleS::new(1.0, f64::NAN, 1.0, 1.0).duration(), 0.0);
        assert_eq!(
            DoubleS::new(1.0, 1.0, 1.0, 1.0).sample(f64::NAN),
            (0.0, 0.0)
        );
    }
}
