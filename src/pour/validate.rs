//! [`PourConfig::validate`]: every value of a pouring configuration checked in one place
//! before a scene is built, including that kinematic walls move less than their thickness
//! per step.

use crate::error::check_positive as positive;
use crate::error::{Error, Result};
use crate::pour::config::{FlowControl, MAX_PARTICLES, MAX_STEPS_PER_PHASE, PourConfig};

fn non_negative(name: &str, v: f64) -> Result<()> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("{v} must be a finite, non-negative number"),
        ))
    }
}

impl PourConfig {
    /// Checks every value, including that the particles fit into the source cup.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad value.
    pub fn validate(&self) -> Result<()> {
        let g = &self.geometry;
        for (i, v) in g.source_inner.iter().enumerate() {
            positive(&format!("geometry.source_inner[{i}]"), *v)?;
        }
        for (i, v) in g.receiver_inner.iter().enumerate() {
            positive(&format!("geometry.receiver_inner[{i}]"), *v)?;
        }
        positive("geometry.wall", g.wall)?;
        non_negative("geometry.lip_length", g.lip_length)?;
        if !(0.0..1.5).contains(&g.lip_angle) {
            return Err(Error::invalid(
                "geometry.lip_angle",
                "must be in [0, 1.5) rad",
            ));
        }
        let r = &g.receiver_region;
        if r.iter().any(|v| !v.is_finite()) || r[0] > r[1] || r[2] > r[3] {
            return Err(Error::invalid(
                "geometry.receiver_region",
                "needs finite x_min ≤ x_max, y_min ≤ y_max",
            ));
        }
        let m = &self.material;
        if m.particles == 0 || m.particles > MAX_PARTICLES {
            return Err(Error::invalid(
                "material.particles",
                format!("{} is not in 1..={MAX_PARTICLES}", m.particles),
            ));
        }
        positive("material.radius", m.radius)?;
        if !(0.0..0.5).contains(&m.radius_spread) {
            return Err(Error::invalid(
                "material.radius_spread",
                format!("{} is not in [0, 0.5)", m.radius_spread),
            ));
        }
        positive("material.density", m.density)?;
        positive("material.receiver_density", m.receiver_density)?;
        for (name, v) in [
            ("material.friction", m.friction),
            ("material.angular_damping", m.angular_damping),
            ("material.linear_damping", m.linear_damping),
            ("material.ground_friction", m.ground_friction),
            ("material.jitter", m.jitter),
        ] {
            non_negative(name, v)?;
        }
        if !(0.0..=1.0).contains(&m.restitution) {
            return Err(Error::invalid("material.restitution", "must be in [0, 1]"));
        }
        let capacity = self.source_capacity();
        if m.particles > capacity {
            return Err(Error::invalid(
                "material.particles",
                format!(
                    "{} particles do not fit the source cup (at most {capacity} at radius {})",
                    m.particles, m.radius
                ),
            ));
        }
        let s = &self.solver;
        positive("solver.dt", s.dt)?;
        positive("solver.length_unit", s.length_unit)?;
        positive("solver.gravity", s.gravity)?;
        non_negative("solver.soft_ccd", s.soft_ccd)?;
        non_negative("solver.settle_time", s.settle_time)?;
        if s.iterations == 0 || s.iterations > 100 {
            return Err(Error::invalid("solver.iterations", "must be in 1..=100"));
        }
        if !(1e-4..=0.1).contains(&s.dt) {
            return Err(Error::invalid(
                "solver.dt",
                format!("{} s is not in [1e-4, 0.1] s", s.dt),
            ));
        }
        let longest = s
            .settle_time
            .max(self.task.timeout)
            .max(self.motion.settle_time);
        if longest / s.dt > MAX_STEPS_PER_PHASE as f64 {
            return Err(Error::invalid(
                "solver.dt",
                format!(
                    "{longest} s of a phase at {} s per step is more than {MAX_STEPS_PER_PHASE} steps",
                    s.dt
                ),
            ));
        }
        self.validate_motion()
    }

    fn validate_motion(&self) -> Result<()> {
        let mo = &self.motion;
        positive("motion.speed", mo.speed)?;
        positive("motion.acceleration", mo.acceleration)?;
        positive("motion.return_speed", mo.return_speed)?;
        non_negative("motion.settle_time", mo.settle_time)?;
        non_negative("motion.grasp_slip", mo.grasp_slip)?;
        positive("motion.pour_height", mo.pour_height)?;
        non_negative("motion.approach", mo.approach)?;
        if mo.travel_height < mo.pour_height {
            return Err(Error::invalid(
                "motion.travel_height",
                "must be at least the pour height",
            ));
        }
        // A kinematic wall must move less than its thickness per step.
        let reach =
            self.geometry.source_inner[2] + self.geometry.lip_length + 2.0 * self.geometry.wall;
        let angular = match self.flow {
            FlowControl::Tipping {
                speed,
                pour_speed,
                back_speed,
                max_angle,
                hold_fraction,
                slow_from,
                vibration_amplitude,
                vibration_frequency,
            } => {
                positive("flow.speed", speed)?;
                positive("flow.pour_speed", pour_speed)?;
                positive("flow.back_speed", back_speed)?;
                positive("flow.max_angle", max_angle)?;
                non_negative("flow.slow_from", slow_from)?;
                if !(0.0..=1.0).contains(&hold_fraction) {
                    return Err(Error::invalid("flow.hold_fraction", "must be in [0, 1]"));
                }
                self.check_shake(vibration_amplitude, vibration_frequency)?;
                speed.max(pour_speed).max(back_speed)
            }
            FlowControl::Shaking {
                angle,
                amplitude,
                frequency,
                tilt_speed,
            } => {
                positive("flow.angle", angle)?;
                positive("flow.tilt_speed", tilt_speed)?;
                self.check_shake(amplitude, frequency)?;
                tilt_speed
            }
        };
        let linear = mo.speed * self.solver.dt;
        let turning = angular.max(mo.return_speed) * reach * self.solver.dt;
        for (what, travel) in [("motion.speed", linear), ("angular speed", turning)] {
            if travel >= self.geometry.wall {
                return Err(Error::invalid(
                    what,
                    format!(
                        "moves the cup {travel:.4} m per step, more than the wall thickness {}",
                        self.geometry.wall
                    ),
                ));
            }
        }
        self.task.validate(self.material.particles)
    }

    /// A shake (or vibration) of `amplitude` at `frequency` must move the cup less than a
    /// wall thickness per step.
    fn check_shake(&self, amplitude: f64, frequency: f64) -> Result<()> {
        non_negative("flow amplitude", amplitude)?;
        non_negative("flow frequency", frequency)?;
        let shake = amplitude * 2.0 * std::f64::consts::PI * frequency * self.solver.dt;
        if shake >= self.geometry.wall {
            return Err(Error::invalid(
                "flow",
                "the shaking moves the cup more than a wall thickness per step",
            ));
        }
        Ok(())
    }
}
