//! What an episode records: its [`EpisodeSummary`] and, when asked, [`Frame`]s for pictures.

use serde::{Deserialize, Serialize};

use crate::pour::config::PourConfig;
use crate::pour::machine::{FlowStop, GripperPose};
use crate::pour::scene::{Place, Scene};

/// One recorded instant of an episode (for pictures).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Simulated time.
    pub time: f64,
    /// The gripper pose.
    pub gripper: GripperPose,
    /// The source cup's outline in its symmetry plane: top-left, bottom-left, bottom-right,
    /// top-right, lip tip (world frame).
    pub cup_outline: Vec<[f64; 3]>,
    /// The source cup's outer half width in `y`.
    pub cup_half_width: f64,
    /// The receiver's 4 mouth corners.
    pub receiver_mouth: [[f64; 3]; 4],
    /// The receiver's 4 bottom corners.
    pub receiver_bottom: [[f64; 3]; 4],
    /// Particle centres.
    pub particles: Vec<[f64; 3]>,
    /// Where each particle is.
    pub places: Vec<Place>,
}

/// What happened in the last episode.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// Particles in the receiver at the end.
    pub poured: usize,
    /// Particles spilled at the end.
    pub spilled: usize,
    /// Particles still in the source cup.
    pub in_source: usize,
    /// Spilled particles that had reached the receiver (landed in it or hit its rim) and
    /// bounced out.
    pub bounced: usize,
    /// Receiver displacement at the end of the move `(dx, dy)`.
    pub receiver_displacement: [f64; 2],
    /// Receiver displacement at the end of the episode.
    pub final_displacement: [f64; 2],
    /// Why the flow stopped.
    pub flow_stop: Option<FlowStop>,
    /// The most particles in flight (out of the source, in neither container nor spilled)
    /// at any step.
    #[serde(default)]
    pub max_flowing: usize,
    /// Simulated seconds.
    pub sim_time: f64,
    /// Physics steps.
    pub steps: usize,
}

/// The parts of a frame that the episode knows.
pub(crate) struct FrameContent {
    pub gripper: GripperPose,
    pub receiver_mouth: [[f64; 3]; 4],
    pub places: Vec<Place>,
    pub particles: Vec<[f64; 3]>,
}

impl Frame {
    /// A frame of `scene` at `time`, the cup gripped at `grasp_ratio` of its height.
    pub(crate) fn new(
        config: &PourConfig,
        scene: &Scene,
        grasp_ratio: f64,
        time: f64,
        content: FrameContent,
    ) -> Frame {
        let g = &config.geometry;
        let (hx, hy) = (
            0.5 * g.receiver_inner[0] + g.wall,
            0.5 * g.receiver_inner[1] + g.wall,
        );
        let receiver_bottom = [
            [hx, hy, 0.0],
            [-hx, hy, 0.0],
            [-hx, -hy, 0.0],
            [hx, -hy, 0.0],
        ]
        .map(|l| scene.receiver_point(l));
        let grasp = grasp_ratio * (g.source_inner[2] + g.wall);
        let (ox, top) = (
            0.5 * g.source_inner[0] + g.wall,
            -grasp + g.wall + g.source_inner[2],
        );
        let lip = Scene::lip_tip(config, grasp);
        let gripper = content.gripper;
        let (sn, cs) = gripper.tilt.sin_cos();
        let p = gripper.position;
        let cup_outline = [
            [-ox, top],
            [-ox, -grasp],
            [ox, -grasp],
            [ox, top],
            [lip[0], lip[2]],
        ]
        .iter()
        .map(|&[x, z]| [p[0] + x * cs + z * sn, p[1], p[2] - x * sn + z * cs])
        .collect();
        Frame {
            time,
            gripper,
            cup_outline,
            cup_half_width: 0.5 * g.source_inner[1] + g.wall,
            receiver_mouth: content.receiver_mouth,
            receiver_bottom,
            particles: content.particles,
            places: content.places,
        }
    }
}
