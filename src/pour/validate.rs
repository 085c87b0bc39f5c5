//! [`PourConfig::validate`]: every value of a pouring configuration checked in one place
//! before a scene is built, including that kinematic walls move less than their thickness
//! per step.

use crate::check::{Interval, at_least, at_most, in_range, non_negative, positive};
use crate::error::{Error, Result};
use crate::pour::config::{FlowControl, MAX_PARTICLES, MAX_STEPS_PER_PHASE, PourConfig};

impl PourConfig {
    /// Checks every value, including that the particles fit into the source cup.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad value.
    pub fn validate(&self) -> Result<()> {
        self.validate_geometry()?;
        self.validate_material()?;
        self.validate_solver()?;
        self.validate_motion()
    }

    fn validate_geometry(&self) -> Result<()> {
        let g = &self.geometry;
        for (i, v) in g.source_inner.iter().enumerate() {
            positive(&format!("geometry.source_inner[{i}]"), *v)?;
        }
        for (i, v) in g.receiver_inner.iter().enumerate() {
            positive(&format!("geometry.receiver_inner[{i}]"), *v)?;
        }
        positive("geometry.wall", g.wall)?;
        non_negative("geometry.lip_length", g.lip_length)?;
        in_range(
            "geometry.lip_angle",
            g.lip_angle,
            Interval::closed_open(0.0, 1.5),
        )?;
        let r = &g.receiver_region;
        if r.iter().any(|v| !v.is_finite()) || r[0] > r[1] || r[2] > r[3] {
            return Err(Error::invalid(
                "geometry.receiver_region",
                "needs finite x_min ≤ x_max, y_min ≤ y_max",
            ));
        }
        Ok(())
    }

    fn validate_material(&self) -> Result<()> {
        let m = &self.material;
        at_least("material.particles", m.particles, 1)?;
        at_most("material.particles", m.particles, MAX_PARTICLES)?;
        positive("material.radius", m.radius)?;
        in_range(
            "material.radius_spread",
            m.radius_spread,
            Interval::closed_open(0.0, 0.5),
        )?;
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
        in_range(
            "material.restitution",
            m.restitution,
            Interval::closed(0.0, 1.0),
        )?;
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
        Ok(())
    }

    fn validate_solver(&self) -> Result<()> {
        let s = &self.solver;
        positive("solver.dt", s.dt)?;
        positive("solver.length_unit", s.length_unit)?;
        positive("solver.gravity", s.gravity)?;
        non_negative("solver.soft_ccd", s.soft_ccd)?;
        non_negative("solver.settle_time", s.settle_time)?;
        at_least("solver.iterations", s.iterations, 1)?;
        at_most("solver.iterations", s.iterations, 100)?;
        in_range("solver.dt", s.dt, Interval::closed(1e-4, 0.1))?;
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
        Ok(())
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
                in_range(
                    "flow.hold_fraction",
                    hold_fraction,
                    Interval::closed(0.0, 1.0),
                )?;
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
        non_negative("flow.amplitude", amplitude)?;
        non_negative("flow.frequency", frequency)?;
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
