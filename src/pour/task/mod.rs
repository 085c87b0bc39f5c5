//! [`PourTask`]: the pouring scene as a [`DecomposedTask`] of five processes.

mod observe;

use nalgebra::DVector;
use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::StandardNormal;

use crate::error::{Error, Result};
use crate::pour::config::PourConfig;
use crate::pour::error::{SimulationError, not_grasped, not_started};
use crate::pour::machine::{FlowStatus, GripperPose, Phase, StateMachine};
use crate::pour::outcome::SPILLED_PARTICLES;
use crate::pour::record::{EpisodeSummary, Frame, FrameContent};
use crate::pour::scene::{Place, Scene, Snapshot};
use crate::task::{ActionBounds, ClosureReward, QuadraticReward, Reward};
use crate::task::{DecomposedTask, check_action};

/// Grasp-height ratios the gripper can reach.
const GRASP_RANGE: (f64, f64) = (0.2, 0.9);
/// A stage that has not reached its phase after this long is a bug, not a slow pour.
const STAGE_TIME_LIMIT: f64 = 60.0;

/// The running state of one episode.
struct Episode {
    rng: Xoshiro256PlusPlus,
    stage: usize,
    receiver_start: [f64; 2],
    scene: Option<Scene>,
    machine: Option<StateMachine>,
    grasp_ratio: f64,
    status: FlowStatus,
    entered: Vec<bool>,
    peak_speed: f64,
    flow_sum: [f64; 3],
    flow_weight: f64,
    lip_at_flow: [f64; 3],
    corners_after_move: [[f64; 3]; 4],
    pour_height: Option<f64>,
    summary: EpisodeSummary,
}

/// The pouring simulation as a decomposed task (module docs of [`crate::pour`]).
pub struct PourTask {
    config: PourConfig,
    snapshot: Snapshot,
    bounds: Vec<ActionBounds>,
    movement_reward: QuadraticReward,
    outcome_reward: ClosureReward,
    episode: Option<Episode>,
    record_every: Option<usize>,
    frames: Vec<Frame>,
}

impl PourTask {
    /// Validates the configuration and settles the filled cup once.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a bad configuration.
    pub fn new(config: PourConfig) -> Result<Self> {
        config.validate()?;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5e771e);
        let snapshot = Scene::settle(&config, &mut rng).ok_or(SimulationError::NotSettled {
            particles: config.material.particles,
        })?;
        let movement_reward = config.task.movement_reward(config.states)?;
        let outcome_reward = config.task.outcome_reward()?;
        let bounds = vec![
            ActionBounds::from_pairs(&[GRASP_RANGE])?,
            ActionBounds::from_pairs(&[(-0.12, 0.08), (-0.08, 0.08)])?,
            ActionBounds::none(),
            ActionBounds::none(),
        ];
        Ok(PourTask {
            config,
            snapshot,
            bounds,
            movement_reward,
            outcome_reward,
            episode: None,
            record_every: None,
            frames: Vec::new(),
        })
    }

    /// Sets the grip point's height at the pouring location for the next move (stage 1) of
    /// the current episode, instead of `motion.pour_height`.
    ///
    /// # Errors
    /// A non-positive or non-finite height; no episode.
    pub fn set_pour_height(&mut self, height: f64) -> Result<()> {
        crate::check::positive("pour height", height)?;
        self.episode()?.pour_height = Some(height);
        Ok(())
    }

    /// Sets the flow control of the current episode (before stage 2), e.g. a shaking
    /// amplitude chosen by a planner.
    ///
    /// # Errors
    /// No episode, or the cup is not grasped yet (stage 0 not run).
    pub fn set_flow(&mut self, flow: crate::pour::FlowControl) -> Result<()> {
        let machine = self
            .episode()?
            .machine
            .as_mut()
            .ok_or_else(|| Error::state("pour task", "set the flow after the grasp"))?;
        machine.set_flow(flow);
        Ok(())
    }

    /// The receiver's displacement from where the episode placed it, now (`None` before the
    /// grasp).
    pub fn receiver_displacement(&self) -> Option<[f64; 2]> {
        let ep = self.episode.as_ref()?;
        let p = ep.scene.as_ref()?.receiver_position();
        Some([p[0] - ep.receiver_start[0], p[1] - ep.receiver_start[1]])
    }

    /// The lip tip of the source cup now (world frame; `None` before the grasp).
    pub fn lip_position(&self) -> Option<[f64; 3]> {
        Some(self.episode.as_ref()?.scene.as_ref()?.lip_position())
    }

    /// The configuration.
    pub fn config(&self) -> &PourConfig {
        &self.config
    }

    /// Records a [`Frame`] every `every` physics steps from the next episode on (`None`
    /// stops recording).
    pub fn record(&mut self, every: Option<usize>) {
        self.record_every = every.map(|e| e.max(1));
    }

    /// The frames recorded in the current episode.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// The summary of the current (or last) episode.
    pub fn summary(&self) -> Option<&EpisodeSummary> {
        self.episode.as_ref().map(|e| &e.summary)
    }

    /// Particle positions of the current episode's scene (world frame), once grasped.
    pub fn particle_positions(&self) -> Option<Vec<[f64; 3]>> {
        self.episode
            .as_ref()
            .and_then(|e| e.scene.as_ref())
            .map(|s| s.particle_positions())
    }

    fn episode(&mut self) -> Result<&mut Episode> {
        self.episode.as_mut().ok_or_else(not_started)
    }

    /// Steps the physics until `done(phase)`; returns an error if it never happens.
    fn run_until(&mut self, done: impl Fn(Phase) -> bool, stage: usize) -> Result<()> {
        let dt = self.config.solver.dt;
        let limit = (STAGE_TIME_LIMIT / dt) as usize;
        for _ in 0..limit {
            let phase = self
                .episode
                .as_ref()
                .and_then(|e| e.machine.as_ref())
                .map(|m| m.phase());
            if phase.is_some_and(&done) {
                return Ok(());
            }
            self.physics_step(phase == Some(Phase::Flow))?;
        }
        Err(SimulationError::StageTimeout {
            stage,
            limit_s: STAGE_TIME_LIMIT,
        }
        .into())
    }

    fn physics_step(&mut self, flowing: bool) -> Result<()> {
        let dt = self.config.solver.dt;
        let record = self.record_every;
        let ep = self.episode()?;
        let (Some(scene), Some(machine)) = (ep.scene.as_mut(), ep.machine.as_mut()) else {
            return Err(Error::state("pour task", "the scene is built by stage 0"));
        };
        let pose = machine.advance(dt, ep.status);
        scene.set_gripper(pose);
        scene.step();
        let places = scene.classify(&mut ep.entered);
        let missing = scene.predicted_misses(&places);
        let leaving = if machine.counts_leaving() {
            scene.leaving(&places)
        } else {
            0
        };
        let (mut poured, mut spilled, mut in_source, mut bounced) = (0, 0, 0, 0);
        let positions = scene.particle_positions();
        let origin = scene.receiver_position();
        let (mut sum, mut sq, mut count) = ([0.0; 2], [0.0; 2], 0.0);
        for (i, place) in places.iter().enumerate() {
            match place {
                Place::Receiver => poured += 1,
                Place::Spilled => spilled += 1,
                Place::Source => in_source += 1,
                Place::Flowing => {
                    for a in 0..2 {
                        let d = positions[i][a] - origin[a];
                        sum[a] += d;
                        sq[a] += d * d;
                    }
                    count += 1.0;
                }
            }
            if ep.entered[i] && *place == Place::Spilled {
                bounced += 1;
            }
        }
        if flowing && count > 0.0 {
            let mean = [sum[0] / count, sum[1] / count];
            let var = sq[0] / count - mean[0] * mean[0] + sq[1] / count - mean[1] * mean[1];
            ep.flow_sum[0] += mean[0] * count;
            ep.flow_sum[1] += mean[1] * count;
            ep.flow_sum[2] += var.max(0.0) * count;
            ep.flow_weight += count;
        }
        let v = scene.receiver_velocity();
        ep.peak_speed = ep.peak_speed.max((v[0] * v[0] + v[1] * v[1]).sqrt());
        ep.status = FlowStatus {
            poured,
            spilled,
            flowing: count as usize,
            missing,
            leaving,
        };
        let s = &mut ep.summary;
        (s.poured, s.spilled, s.in_source, s.bounced) = (poured, spilled, in_source, bounced);
        s.max_flowing = s.max_flowing.max(count as usize);
        s.steps += 1;
        s.sim_time += dt;
        s.flow_stop = machine.stop_reason();
        let step = s.steps;
        if record.is_some_and(|e| step % e == 0) {
            self.push_frame(pose, places, positions)?;
        }
        Ok(())
    }

    fn push_frame(
        &mut self,
        gripper: GripperPose,
        places: Vec<Place>,
        particles: Vec<[f64; 3]>,
    ) -> Result<()> {
        let ep = self.episode.as_ref().ok_or_else(not_started)?;
        let scene = ep.scene.as_ref().ok_or_else(not_grasped)?;
        let frame = Frame::new(
            &self.config,
            scene,
            ep.grasp_ratio,
            ep.summary.sim_time,
            FrameContent {
                gripper,
                receiver_mouth: self.mouth_corners(Some(scene), ep.receiver_start),
                places,
                particles,
            },
        );
        self.frames.push(frame);
        Ok(())
    }

    fn grasp(&mut self, ratio: f64) -> Result<()> {
        let height = self.config.geometry.source_inner[2] + self.config.geometry.wall;
        let slip = self.config.motion.grasp_slip;
        let config = self.config.clone();
        let snapshot = self.snapshot.clone();
        let ep = self.episode()?;
        // `slip z` with `z ~ N(0, 1)`: the draw `Normal::new(0, slip)` makes, without a
        // constructor that could fail.
        let noise = if slip > 0.0 {
            slip * ep.rng.sample::<f64, _>(StandardNormal)
        } else {
            0.0
        };
        ep.grasp_ratio = (ratio + noise).clamp(GRASP_RANGE.0, GRASP_RANGE.1);
        let grasp = ep.grasp_ratio * height;
        let scene = Scene::new(
            &config,
            grasp,
            ep.receiver_start,
            Some(&snapshot),
            &mut ep.rng,
        );
        let [sx, sy] = config.geometry.source_start;
        let start = GripperPose {
            position: [sx, sy, grasp],
            tilt: 0.0,
        };
        ep.machine = Some(StateMachine::new(
            config.motion,
            config.flow,
            &config.task,
            config.material.particles,
            start,
        ));
        ep.entered = vec![false; config.material.particles];
        ep.scene = Some(scene);
        Ok(())
    }

    fn start_move(&mut self, target: [f64; 2]) -> Result<()> {
        let config = self.config.clone();
        let ep = self.episode()?;
        let grasp = ep.grasp_ratio * (config.geometry.source_inner[2] + config.geometry.wall);
        let lip = Scene::lip_tip(&config, grasp);
        let pivot = [
            ep.receiver_start[0] + target[0] - lip[0],
            ep.receiver_start[1] + target[1],
            ep.pour_height.unwrap_or(config.motion.pour_height),
        ];
        ep.machine
            .as_mut()
            .ok_or_else(not_grasped)?
            .start_move(pivot);
        Ok(())
    }
}

impl DecomposedTask for PourTask {
    fn state_dims(&self) -> &[usize] {
        self.config.states.dims()
    }

    fn action_bounds(&self) -> &[ActionBounds] {
        &self.bounds
    }

    fn reward(&self, k: usize) -> Option<&dyn Reward> {
        match k {
            2 => Some(&self.movement_reward),
            4 => Some(&self.outcome_reward),
            _ => None,
        }
    }

    /// The outcome `x4 = (a_rcv, a_spill)`: amounts, never negative.
    fn state_range(&self, k: usize) -> Option<crate::StateRange> {
        (k == 4).then(|| crate::StateRange::non_negative(2))
    }

    fn reset(&mut self, seed: u64) -> Result<DVector<f64>> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let r = self.config.geometry.receiver_region;
        let pick = |lo: f64, hi: f64, rng: &mut Xoshiro256PlusPlus| {
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        };
        let receiver_start = [pick(r[0], r[1], &mut rng), pick(r[2], r[3], &mut rng)];
        self.frames.clear();
        self.episode = Some(Episode {
            rng,
            stage: 0,
            receiver_start,
            scene: None,
            machine: None,
            grasp_ratio: 0.0,
            status: FlowStatus::default(),
            entered: Vec::new(),
            peak_speed: 0.0,
            flow_sum: [0.0; 3],
            flow_weight: 0.0,
            lip_at_flow: [0.0; 3],
            corners_after_move: [[0.0; 3]; 4],
            pour_height: None,
            summary: EpisodeSummary::default(),
        });
        self.observe(0)
    }

    fn execute(&mut self, action: &DVector<f64>) -> Result<DVector<f64>> {
        let stage = self.episode()?.stage;
        if stage >= 4 {
            return Err(Error::state("pour task", "the episode is over; call reset"));
        }
        check_action(stage, &self.bounds[stage], action)?;
        match stage {
            0 => self.grasp(action[0])?,
            1 => {
                self.start_move([action[0], action[1]])?;
                self.run_until(|p| p == Phase::Flow, 1)?;
                let corners = self
                    .episode
                    .as_ref()
                    .map(|ep| self.mouth_corners(ep.scene.as_ref(), ep.receiver_start))
                    .ok_or_else(not_started)?;
                let ep = self.episode()?;
                ep.corners_after_move = corners;
                let scene = ep.scene.as_ref().ok_or_else(not_grasped)?;
                let p = scene.receiver_position();
                ep.summary.receiver_displacement =
                    [p[0] - ep.receiver_start[0], p[1] - ep.receiver_start[1]];
                ep.lip_at_flow = scene.lip_position();
            }
            2 => self.run_until(|p| p != Phase::Flow, 2)?,
            _ => {
                self.run_until(|p| p == Phase::Done, 3)?;
                let ep = self.episode()?;
                let p = ep
                    .scene
                    .as_ref()
                    .ok_or_else(not_grasped)?
                    .receiver_position();
                ep.summary.final_displacement =
                    [p[0] - ep.receiver_start[0], p[1] - ep.receiver_start[1]];
            }
        }
        let observed = self.observe(stage + 1)?;
        self.episode()?.stage += 1;
        Ok(observed)
    }

    fn outcome(&self) -> Vec<(String, f64)> {
        let Some(s) = self.summary() else {
            return Vec::new();
        };
        let t = &self.config.task;
        let d = s.receiver_displacement;
        let spilled = s.spilled as f64 * t.spill_per_particle;
        vec![
            ("poured".into(), s.poured as f64 * t.amount_per_particle),
            ("spilled".into(), spilled),
            ("spill_penalty".into(), t.spill_penalty(spilled)),
            ("poured_particles".into(), s.poured as f64),
            (SPILLED_PARTICLES.into(), s.spilled as f64),
            ("bounced_particles".into(), s.bounced as f64),
            (
                "receiver_movement".into(),
                (d[0] * d[0] + d[1] * d[1]).sqrt(),
            ),
            ("sim_time".into(), s.sim_time),
        ]
    }
}
