//! The containers' shapes: the receiver, an open box, and the source cup, an open box whose
//! `+x` wall's rim is the pouring edge, optionally with a lip plate tilted outward on it.
//!
//! Frames: the source cup's origin is the grip point, `grasp` above the cup's outer bottom;
//! the receiver's is the centre of its outer bottom.

use rapier3d::prelude::*;

use crate::pour::config::Geometry;

pub(crate) fn v3(p: [f64; 3]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32, p[2] as f32)
}

fn cuboid(centre: [f64; 3], half: [f64; 3]) -> (Pose, SharedShape) {
    (
        Pose::from_translation(v3(centre)),
        SharedShape::cuboid(half[0] as f32, half[1] as f32, half[2] as f32),
    )
}

/// An open box (base and four walls) as a compound, base's underside at `z = bottom`.
pub(crate) fn open_box(inner: [f64; 3], wall: f64, bottom: f64) -> Vec<(Pose, SharedShape)> {
    let [ix, iy, _] = inner.map(|v| v * 0.5);
    let (t, h) = (wall * 0.5, (inner[2] + wall) * 0.5);
    let zc = bottom + h;
    vec![
        cuboid([0.0, 0.0, bottom + t], [ix + wall, iy + wall, t]),
        cuboid([ix + t, 0.0, zc], [t, iy + wall, h]),
        cuboid([-ix - t, 0.0, zc], [t, iy + wall, h]),
        cuboid([0.0, iy + t, zc], [ix, t, h]),
        cuboid([0.0, -iy - t, zc], [ix, t, h]),
    ]
}

/// The height of the source cup's rim above the grip point.
pub(crate) fn edge_height(g: &Geometry, grasp: f64) -> f64 {
    -grasp + g.wall + g.source_inner[2]
}

/// The lip tip in the source cup's frame for a grip `grasp` above the outer bottom.
pub(crate) fn lip_tip(g: &Geometry, grasp: f64) -> [f64; 3] {
    [
        0.5 * g.source_inner[0] + 0.5 * g.wall + g.lip_length * g.lip_angle.sin(),
        0.0,
        edge_height(g, grasp) + g.lip_length * g.lip_angle.cos(),
    ]
}

/// The source cup gripped `grasp` above its outer bottom, in its own frame.
pub(crate) fn source_shapes(g: &Geometry, grasp: f64) -> Vec<(Pose, SharedShape)> {
    let mut shapes = open_box(g.source_inner, g.wall, -grasp);
    let top = edge_height(g, grasp);
    let [ix, iy] = [0.5 * g.source_inner[0], 0.5 * g.source_inner[1]];
    let t = 0.5 * g.wall;
    if g.lip_length > 0.0 {
        let (sa, ca) = g.lip_angle.sin_cos();
        let base = [ix + t, 0.0, top];
        let centre = [
            base[0] + 0.5 * g.lip_length * sa,
            0.0,
            base[2] + 0.5 * g.lip_length * ca,
        ];
        let half_width = iy + g.wall;
        shapes.push((
            Pose::from_parts(v3(centre), Rotation::from_rotation_y(g.lip_angle as f32)),
            SharedShape::cuboid(t as f32, half_width as f32, (0.5 * g.lip_length) as f32),
        ));
    }
    shapes
}
