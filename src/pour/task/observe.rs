//! What [`PourTask`] observes after each stage: the five states of the module docs of
//! [`crate::pour`], in either layout.

use nalgebra::DVector;

use crate::error::Result;

use crate::pour::outcome::StateLayout;
use crate::pour::scene::Scene;
use crate::pour::task::PourTask;

impl PourTask {
    pub(super) fn mouth_corners(&self, scene: Option<&Scene>, start: [f64; 2]) -> [[f64; 3]; 4] {
        let g = &self.config.geometry;
        let (hx, hy, z) = (
            0.5 * g.receiver_inner[0],
            0.5 * g.receiver_inner[1],
            g.wall + g.receiver_inner[2],
        );
        let local = [[hx, hy, z], [-hx, hy, z], [-hx, -hy, z], [hx, -hy, z]];
        local.map(|l| match scene {
            Some(s) => s.receiver_point(l),
            None => [start[0] + l[0], start[1] + l[1], l[2]],
        })
    }

    /// The receiver reference point (`x, y`): its position, or its mouth's centre.
    fn receiver_reference(
        &self,
        corners: &[[f64; 3]; 4],
        scene: Option<&Scene>,
        start: [f64; 2],
    ) -> [f64; 2] {
        match (self.config.states, scene) {
            (StateLayout::Redundant, _) => corners
                .iter()
                .fold([0.0; 2], |a, p| [a[0] + 0.25 * p[0], a[1] + 0.25 * p[1]]),
            (StateLayout::Compact, Some(s)) => {
                let p = s.receiver_position();
                [p[0], p[1]]
            }
            (StateLayout::Compact, None) => start,
        }
    }

    pub(super) fn observe(&self, stage: usize) -> Result<DVector<f64>> {
        let ep = self
            .episode
            .as_ref()
            .ok_or_else(crate::pour::error::not_started)?;
        let scene = ep.scene.as_ref();
        let corners = self.mouth_corners(scene, ep.receiver_start);
        let reference = self.receiver_reference(&corners, scene, ep.receiver_start);
        let flat: Vec<f64> = corners.iter().flatten().copied().collect();
        let receiver: Vec<f64> = match self.config.states {
            StateLayout::Compact => reference.to_vec(),
            StateLayout::Redundant => flat,
        };
        let values: Vec<f64> = match stage {
            0 => receiver,
            1 => [receiver, vec![ep.grasp_ratio]].concat(),
            2 => {
                let scene = scene.ok_or_else(crate::pour::error::not_grasped)?;
                let lip = scene.lip_position();
                let rel = [lip[0] - reference[0], lip[1] - reference[1]];
                match self.config.states {
                    StateLayout::Compact => {
                        let d = ep.summary.receiver_displacement;
                        vec![d[0], d[1], ep.peak_speed, rel[0], rel[1]]
                    }
                    StateLayout::Redundant => {
                        let start = self.mouth_corners(None, ep.receiver_start);
                        let moved: Vec<f64> = ep
                            .corners_after_move
                            .iter()
                            .flatten()
                            .zip(start.iter().flatten())
                            .map(|(now, was)| now - was)
                            .collect();
                        [moved, vec![ep.peak_speed, rel[0], rel[1], lip[1]]].concat()
                    }
                }
            }
            3 => {
                let lip = ep.lip_at_flow;
                if ep.flow_weight > 0.0 {
                    let w = ep.flow_weight;
                    let offset = self.reference_offset(scene, &reference);
                    vec![
                        ep.flow_sum[0] / w - offset[0],
                        ep.flow_sum[1] / w - offset[1],
                        ep.flow_sum[2] / w,
                        lip[2],
                    ]
                } else {
                    vec![lip[0] - reference[0], lip[1] - reference[1], 0.0, lip[2]]
                }
            }
            _ => {
                let t = &self.config.task;
                vec![
                    ep.summary.poured as f64 * t.amount_per_particle,
                    ep.summary.spilled as f64 * t.spill_per_particle,
                ]
            }
        };
        Ok(DVector::from_vec(values))
    }

    /// Flow statistics are accumulated relative to the receiver's origin; this is the
    /// state's reference point relative to that origin (zero in the compact layout).
    fn reference_offset(&self, scene: Option<&Scene>, reference: &[f64; 2]) -> [f64; 2] {
        match scene {
            Some(s) => {
                let o = s.receiver_position();
                [reference[0] - o[0], reference[1] - o[1]]
            }
            None => [0.0, 0.0],
        }
    }
}
