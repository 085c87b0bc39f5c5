//! The rapier3d scene: ground, a kinematic source cup with a lip, a dynamic receiver, and
//! spherical particles. The only file of the crate that touches rapier and its `f32` glam
//! types; everything it hands out is `f64`.
//!
//! Frames: `z` up, the ground's top at `z = 0`. The source cup's body frame has its origin
//! at the grip point (the pivot), `grasp` above the cup's outer bottom; the receiver's body
//! frame has its origin at the centre of its outer bottom.

use rand::{Rng, RngExt};
use rapier3d::prelude::*;

use crate::pour::config::PourConfig;
use crate::pour::cup::{self, open_box, v3};
use crate::pour::machine::GripperPose;

/// Where a particle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Place {
    /// Inside the source cup.
    Source,
    /// In the air (or anywhere else).
    Flowing,
    /// Inside the receiver.
    Receiver,
    /// On the ground outside both containers.
    Spilled,
}

/// Settled particle positions in the source cup's bottom frame (origin at the centre of the
/// cup's outer bottom, axes of the upright cup).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Snapshot {
    pub positions: Vec<[f64; 3]>,
}

/// The physics of one episode.
pub(crate) struct Scene {
    world: PhysicsWorld,
    source: RigidBodyHandle,
    receiver: RigidBodyHandle,
    particles: Vec<RigidBodyHandle>,
    config: PourConfig,
    grasp: f64,
}

fn to_f64(v: Vector) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

impl Scene {
    /// The lip tip in the source cup's frame for a grip `grasp` above the outer bottom.
    pub fn lip_tip(config: &PourConfig, grasp: f64) -> [f64; 3] {
        cup::lip_tip(&config.geometry, grasp)
    }

    /// Builds the scene: the cup gripped `grasp` above its bottom at its start place, the
    /// receiver at `receiver_xy`, and the particles at `snapshot` (or on a grid if `None`)
    /// with a random velocity of at most `jitter` each.
    pub fn new(
        config: &PourConfig,
        grasp: f64,
        receiver_xy: [f64; 2],
        snapshot: Option<&Snapshot>,
        rng: &mut impl Rng,
    ) -> Scene {
        let mut world = PhysicsWorld::default();
        let s = &config.solver;
        world.gravity = Vector::new(0.0, 0.0, -s.gravity as f32);
        world.integration_parameters.dt = s.dt as f32;
        world.integration_parameters.num_solver_iterations = s.iterations;
        world.integration_parameters.length_unit = s.length_unit as f32;
        let m = &config.material;
        let g = &config.geometry;
        world.insert(
            RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.05)),
            ColliderBuilder::cuboid(2.0, 2.0, 0.05).friction(m.ground_friction as f32),
        );
        let cup_shapes = cup::source_shapes(g, grasp);
        let start = [g.source_start[0], g.source_start[1], grasp];
        let (source, _) = world.insert(
            RigidBodyBuilder::kinematic_position_based().translation(v3(start)),
            ColliderBuilder::compound(cup_shapes).friction(m.friction as f32),
        );
        let (receiver, _) = world.insert(
            RigidBodyBuilder::dynamic().translation(v3([receiver_xy[0], receiver_xy[1], 0.0])),
            ColliderBuilder::compound(open_box(g.receiver_inner, g.wall, 0.0))
                .density(m.receiver_density as f32)
                .friction(m.ground_friction as f32),
        );
        let positions = match snapshot {
            Some(s) => s.positions.clone(),
            None => grid_positions(config),
        };
        let mut particles = Vec::with_capacity(positions.len());
        for (i, p) in positions.into_iter().enumerate() {
            let at = [p[0] + start[0], p[1] + start[1], p[2]];
            let vel = [0, 1, 2].map(|_| {
                if m.jitter > 0.0 {
                    rng.random_range(-m.jitter..=m.jitter)
                } else {
                    0.0
                }
            });
            let (h, _) = world.insert(
                RigidBodyBuilder::dynamic()
                    .translation(v3(at))
                    .linvel(v3(vel))
                    .angular_damping(m.angular_damping as f32)
                    .linear_damping(m.linear_damping as f32)
                    .soft_ccd_prediction(s.soft_ccd as f32),
                ColliderBuilder::ball(config.particle_radius(i) as f32)
                    .density(m.density as f32)
                    .friction(m.friction as f32)
                    .restitution(m.restitution as f32),
            );
            particles.push(h);
        }
        Scene {
            world,
            source,
            receiver,
            particles,
            config: config.clone(),
            grasp,
        }
    }

    /// Fills the cup on a grid (in a cup made tall enough for the grid), lets it settle for
    /// the configured time, and records the particles in the cup's bottom frame; `None` if
    /// any particle settled above the real cup's rim or outside it.
    pub fn settle(config: &PourConfig, rng: &mut impl Rng) -> Option<Snapshot> {
        let mut tall = config.clone();
        let grid = grid_positions(config);
        let top = grid.iter().map(|p| p[2]).fold(0.0, f64::max);
        let inner = &mut tall.geometry.source_inner[2];
        *inner = inner.max(top + 2.0 * config.material.radius);
        let mut scene = Scene::new(&tall, 0.0, [1.0, 1.0], None, rng);
        let steps = (config.solver.settle_time / config.solver.dt).ceil() as usize;
        for _ in 0..steps {
            scene.step();
        }
        let [sx, sy] = config.geometry.source_start;
        let g = &config.geometry;
        let rim = g.wall + g.source_inner[2];
        let positions: Vec<[f64; 3]> = scene
            .particle_positions()
            .into_iter()
            .map(|p| [p[0] - sx, p[1] - sy, p[2]])
            .collect();
        let inside = positions.iter().all(|p| {
            p[0].abs() <= 0.5 * g.source_inner[0]
                && p[1].abs() <= 0.5 * g.source_inner[1]
                && p[2] <= rim
        });
        inside.then_some(Snapshot { positions })
    }

    /// Sets the cup's pose for the next step.
    pub fn set_gripper(&mut self, pose: GripperPose) {
        let target = Pose::from_parts(
            v3(pose.position),
            Rotation::from_rotation_y(pose.tilt as f32),
        );
        self.world.bodies[self.source].set_next_kinematic_position(target);
    }

    /// One physics step.
    pub fn step(&mut self) {
        self.world.step();
    }

    /// Particle centres, world frame.
    pub fn particle_positions(&self) -> Vec<[f64; 3]> {
        self.particles
            .iter()
            .map(|h| to_f64(self.world.bodies[*h].translation()))
            .collect()
    }

    /// The receiver's origin (centre of its outer bottom), world frame.
    pub fn receiver_position(&self) -> [f64; 3] {
        to_f64(self.world.bodies[self.receiver].translation())
    }

    /// The receiver's linear velocity.
    pub fn receiver_velocity(&self) -> [f64; 3] {
        to_f64(self.world.bodies[self.receiver].linvel())
    }

    /// A point given in the receiver's body frame, in the world frame.
    pub fn receiver_point(&self, local: [f64; 3]) -> [f64; 3] {
        to_f64(
            self.world.bodies[self.receiver]
                .position()
                .transform_point(v3(local)),
        )
    }

    /// The lip tip, world frame.
    pub fn lip_position(&self) -> [f64; 3] {
        let local = Scene::lip_tip(&self.config, self.grasp);
        to_f64(
            self.world.bodies[self.source]
                .position()
                .transform_point(v3(local)),
        )
    }

    /// Where every particle is. The source region is the cup's inner box widened by a radius,
    /// and over its `+x` wall up to the lip's reach, so particles resting on the lip or the
    /// rim still count as in the cup.
    ///
    /// Also sets `reached[i]` for every particle over the receiver's footprint (walls
    /// included) and below its rim plus two radii (landing in it, or hitting its rim); the
    /// caller keeps the flags across steps to count what bounces out.
    pub fn classify(&self, reached: &mut [bool]) -> Vec<Place> {
        let g = &self.config.geometry;
        let r = self.config.material.radius;
        let src = *self.world.bodies[self.source].position();
        let rcv = *self.world.bodies[self.receiver].position();
        let s_bottom = -self.grasp + g.wall - r;
        let s_top = cup::edge_height(g, self.grasp) + g.lip_length + r;
        let s_front = 0.5 * g.source_inner[0] + g.wall + g.lip_length + r;
        let s_back = -0.5 * g.source_inner[0] - r;
        let s_side = 0.5 * g.source_inner[1] + r;
        let (r_x, r_y) = (0.5 * g.receiver_inner[0], 0.5 * g.receiver_inner[1]);
        let (r_bottom, r_top) = (g.wall - r, g.wall + g.receiver_inner[2] + r);
        let (f_x, f_y) = (r_x + g.wall, r_y + g.wall);
        let rim = g.wall + g.receiver_inner[2] + 2.0 * r;
        self.particles
            .iter()
            .zip(reached.iter_mut())
            .map(|(h, reached)| {
                let p = self.world.bodies[*h].translation();
                let lr = to_f64(rcv.inverse_transform_point(p));
                *reached |= lr[0].abs() <= f_x && lr[1].abs() <= f_y && lr[2] <= rim;
                let l = to_f64(src.inverse_transform_point(p));
                if l[0] >= s_back
                    && l[0] <= s_front
                    && l[1].abs() <= s_side
                    && l[2] >= s_bottom
                    && l[2] <= s_top
                {
                    return Place::Source;
                }
                let l = lr;
                if l[0].abs() <= r_x && l[1].abs() <= r_y && l[2] >= r_bottom && l[2] <= r_top {
                    Place::Receiver
                } else if (p.z as f64) < 3.0 * r {
                    Place::Spilled
                } else {
                    Place::Flowing
                }
            })
            .collect()
    }
}

impl Scene {
    /// How many of the particles in the source cup (`places[i] == Source`) are past the
    /// inner face of its front wall, on the wall's top or the lip: on their way out.
    pub fn leaving(&self, places: &[Place]) -> usize {
        let front = 0.5 * self.config.geometry.source_inner[0];
        let src = *self.world.bodies[self.source].position();
        self.particles
            .iter()
            .zip(places)
            .filter(|(_, place)| **place == Place::Source)
            .filter(|(h, _)| {
                let l = to_f64(src.inverse_transform_point(self.world.bodies[**h].translation()));
                l[0] > front
            })
            .count()
    }

    /// How many of the particles in flight (`places[i] == Flowing`) will miss the
    /// receiver: on a ballistic path (gravity only) from their position and velocity, where
    /// they come down through the height of the receiver's rim, measured in its frame, lies
    /// outside its mouth (or they are below the rim already and outside its walls).
    pub fn predicted_misses(&self, places: &[Place]) -> usize {
        let g = &self.config.geometry;
        let gravity = self.config.solver.gravity;
        let rcv = *self.world.bodies[self.receiver].position();
        let (m_x, m_y) = (0.5 * g.receiver_inner[0], 0.5 * g.receiver_inner[1]);
        let (f_x, f_y) = (m_x + g.wall, m_y + g.wall);
        let rim = g.wall + g.receiver_inner[2];
        self.particles
            .iter()
            .zip(places)
            .filter(|(_, place)| **place == Place::Flowing)
            .filter(|(h, _)| {
                let body = &self.world.bodies[**h];
                let p = to_f64(rcv.inverse_transform_point(body.translation()));
                let v = to_f64(rcv.inverse_transform_vector(body.linvel()));
                if p[2] <= rim {
                    return p[0].abs() > f_x || p[1].abs() > f_y;
                }
                // z(t) = p_z + v_z t − g t²/2 = rim, the later root.
                let t = (v[2] + (v[2] * v[2] + 2.0 * gravity * (p[2] - rim)).sqrt()) / gravity;
                let (x, y) = (p[0] + v[0] * t, p[1] + v[1] * t);
                x.abs() > m_x || y.abs() > m_y
            })
            .count()
    }
}

/// A simple-cubic grid at the largest diameter filling the cup from the bottom (bottom
/// frame; it may rise above the rim), slightly jittered.
fn grid_positions(config: &PourConfig) -> Vec<[f64; 3]> {
    let g = &config.geometry;
    let r = config.material.radius;
    let d = 2.0 * r * (1.0 + config.material.radius_spread);
    let count = |len: f64| ((len / d).floor() as usize).max(1);
    let (nx, ny) = (count(g.source_inner[0]), count(g.source_inner[1]));
    let off = |n: usize, len: f64, i: usize| {
        -0.5 * len + 0.5 * d + (len - n as f64 * d) * 0.5 + i as f64 * d
    };
    (0..config.material.particles)
        .map(|k| {
            let (i, j, l) = (k % nx, (k / nx) % ny, k / (nx * ny));
            let wobble = 0.02 * r * (((k * 7919) % 13) as f64 / 13.0 - 0.5);
            [
                off(nx, g.source_inner[0], i) + wobble,
                off(ny, g.source_inner[1], j) - wobble,
                g.wall + 0.5 * d + l as f64 * d * 1.05,
            ]
        })
        .collect()
}
