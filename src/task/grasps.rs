//! The grasps of a detected object the planner tries, as goals: the side grasp of the paper (the
//! detected face, its approach along the inward normal), pitched down by a few tilts, an upright
//! cylinder's side turned about its axis, and the hand's pre-shapes; then the other grasps of
//! its estimated shape (a box's other end face and its long faces, a cylinder's side all round,
//! top grasps closing across the top's narrow dimension); the lift that clears the neighbours.
//! Base frame, metres and radians; approach = the tcp's z axis at the grasp.

pub use super::outcome::{GraspChoice, GraspFace, GraspKind};
use super::perceive::TargetInfo;
use crate::math::{ObjectShape, Vec3};

/// Pitch of the grasp approach below the horizontal, degrees, tried in order: the paper's side
/// approach first; a low object whose side approach puts the wrist into the table is taken
/// from slightly above.
pub(super) const GRASP_TILTS_DEG: [f64; 3] = [0.0, 20.0, 35.0];

/// Proximal angles of the hand for the reach, rad, tried in order: the open hand of the
/// planner's model first; where every grasp with it touches a neighbour, the hand closed part
/// way (pre-shaped), which is narrower. Measured on the planner's model (a side grasp of an
/// upright cylinder from −x, 1 cm margin): the fingers keep clear of a target of radius 45 mm
/// up to 1.10 rad, and of one of 30 mm up to 1.40 rad; a neighbour 140 mm beside a 37.5 mm can
/// is cleared from 1.10 rad, 160 mm beside it from 0.75 rad, while the open hand needs more.
/// A pre-shaped plan is kept only if the fingers keep the planner's approach margin from the
/// target all along the final approach.
pub(super) const GRASP_PRESHAPES_RAD: [f64; 3] = [crate::kinematics::HandConfig::open().proximal[0], 0.8, 1.1];

/// Turns of a cylinder's grasped face beyond the detector's, degrees (each tried both ways).
pub(super) const GRASP_AZIMUTHS_DEG: [f64; 2] = [30.0, 60.0];

/// The side grasp of `t` with its approach −n pitched down by `tilt_deg` (same grasp point,
/// fingers still closing horizontally): a tilt lifts the wrist off the table for low objects.
/// `azimuth_rad` turns the grasped face about the object's vertical axis first (grasp point and
/// normal together); only an upright cylinder, whose side is the same all round, is turned.
pub(super) fn grasp_goal(t: &TargetInfo, tilt_deg: f64, azimuth_rad: f64) -> crate::planning::GraspGoal {
    let centre = t.base_centre + Vec3::new(0.0, 0.0, object_height(t) / 2.0);
    let (point, normal) = turned_face(t, &centre, azimuth_rad);
    let b = tilt_deg.to_radians();
    let approach = -normal * b.cos() - Vec3::z() * b.sin();
    let depth = (centre - point).dot(&approach).max(0.0);
    crate::planning::GraspGoal::new(point, approach, depth)
}

/// Grasp point and outward normal of `t`'s grasped face turned by `azimuth_rad` about the
/// vertical through `centre` (a box keeps its face: its other faces are other grasps).
pub(super) fn turned_face(t: &TargetInfo, centre: &Vec3, azimuth_rad: f64) -> (Vec3, Vec3) {
    match t.shape {
        crate::math::ObjectShape::Cylinder { .. } if azimuth_rad != 0.0 => {
            let r = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), azimuth_rad);
            (centre + r * (t.grasp_point - centre), r * t.normal)
        }
        _ => (t.grasp_point, t.normal),
    }
}

/// Azimuths of the grasped face to try, rad, in order: the detector's face (the paper's left
/// side) first; for an upright cylinder then the face turned by 30° and 60° each way, the turn
/// toward the robot's base first (the hand comes from the base: a face turned toward it needs
/// less wrist twist, and a face turned away from a neighbour beside the approach keeps the
/// fingers off it).
pub(super) fn grasp_azimuths(t: &TargetInfo) -> Vec<f64> {
    if !matches!(t.shape, crate::math::ObjectShape::Cylinder { .. }) {
        return vec![0.0];
    }
    // sign of the turn from the face normal to the direction from the object to the base
    let to_base = -t.base_centre;
    let cross = t.normal.x * to_base.y - t.normal.y * to_base.x;
    let s = if cross < 0.0 { -1.0 } else { 1.0 };
    std::iter::once(0.0).chain(GRASP_AZIMUTHS_DEG.iter().flat_map(|&a| [s * a, -s * a])).map(f64::to_radians).collect()
}

/// Widest span the fingers close across, m: a box's face is a candidate only where the box's
/// dimension across the closing fingers is at most this (the widest box the hand holds, see
/// [`super::objects::MAX_BOX_GRASP_WIDTH`]); a cylinder's top, where its diameter is at most
/// the widest cylinder.
pub const MAX_CLOSING_SPAN_M: f64 = super::objects::MAX_BOX_GRASP_WIDTH;

/// Turns of a cylinder's side beyond the paper's list, degrees from the detector's face: the
/// rest of the circle in 30° steps.
const MORE_AZIMUTHS_DEG: [f64; 7] = [90.0, -90.0, 120.0, -120.0, 150.0, -150.0, 180.0];

/// Closing directions of a top grasp of a cylinder, degrees from the direction from the arm's
/// base to the object (0: the fingers close across the line of reach).
const TOP_CLOSINGS_DEG: [f64; 4] = [90.0, 0.0, 45.0, 135.0];

/// Where the tcp of a top grasp is put, m above the object's top, in order: 1 cm below it (the
/// palm face, 1.5 cm behind the tcp, just above the top), then 3 cm above it, for an object so
/// low that the closing fingers would otherwise reach the table.
const TOP_GRASP_RAISES_M: [f64; 2] = [-0.01, 0.03];

/// A grasp the planner may take: what it is, and its goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspCandidate {
    /// Side or top.
    pub kind: GraspKind,
    /// The face taken.
    pub face: GraspFace,
    /// Azimuth of the face's outward normal (side) or of the closing direction (top) in the
    /// base frame, degrees.
    pub azimuth_deg: f64,
    /// Pitch of the approach below the horizontal, degrees (90 for a top grasp).
    pub tilt_deg: f64,
    /// The goal.
    pub goal: crate::planning::GraspGoal,
}

fn azimuth_deg(v: &Vec3) -> f64 {
    v.y.atan2(v.x).to_degrees()
}

fn side(t: &TargetInfo, face: GraspFace, tilt_deg: f64, azimuth_rad: f64) -> GraspCandidate {
    let goal = grasp_goal(t, tilt_deg, azimuth_rad);
    let n = -goal.approach;
    let n = Vec3::new(n.x, n.y, 0.0);
    GraspCandidate { kind: GraspKind::Side, face, azimuth_deg: azimuth_deg(&n), tilt_deg, goal }
}

/// The paper's grasps of `t`, in the order they are tried: the detector's face, then (an
/// upright cylinder) that face turned about the axis, each at every tilt.
pub(super) fn paper_candidates(t: &TargetInfo) -> Vec<GraspCandidate> {
    let face = if matches!(t.shape, ObjectShape::Cylinder { .. }) { GraspFace::Round } else { GraspFace::End };
    grasp_azimuths(t).into_iter().flat_map(|a| GRASP_TILTS_DEG.map(|tilt| side(t, face, tilt, a))).collect()
}

/// The side grasp of a box's face with outward horizontal normal `n` at distance `half` from
/// the centre, pitched down by `tilt_deg`.
fn box_face(t: &TargetInfo, face: GraspFace, n: Vec3, half: f64, tilt_deg: f64) -> GraspCandidate {
    let centre = t.base_centre + Vec3::new(0.0, 0.0, object_height(t) / 2.0);
    let b = tilt_deg.to_radians();
    let approach = -n * b.cos() - Vec3::z() * b.sin();
    let point = centre + n * half;
    let depth = (centre - point).dot(&approach).max(0.0);
    let goal = crate::planning::GraspGoal::new(point, approach, depth);
    GraspCandidate { kind: GraspKind::Side, face, azimuth_deg: azimuth_deg(&n), tilt_deg, goal }
}

/// A top grasp of `t`, the fingers closing along the horizontal `closing`, the tcp `raise` m
/// above the top.
fn top(t: &TargetInfo, closing: Vec3, raise: f64) -> GraspCandidate {
    let h = object_height(t);
    let centre = t.base_centre + Vec3::new(0.0, 0.0, h / 2.0);
    let point = t.base_centre + Vec3::new(0.0, 0.0, h + raise);
    let goal = crate::planning::GraspGoal::new(point, -Vec3::z(), (point - centre).z.max(0.0)).with_closing(closing);
    GraspCandidate {
        kind: GraspKind::Top,
        face: GraspFace::Top,
        azimuth_deg: azimuth_deg(&closing),
        tilt_deg: 90.0,
        goal,
    }
}

/// The other grasps of `t`'s estimated shape, beyond [`paper_candidates`], unranked: a box's
/// far end face and its long faces where the fingers span the box across them, a cylinder's
/// side all round, and top grasps across the top's narrow dimension (and its wide one where
/// the fingers span it), each side grasp at every tilt, each top grasp at every raise.
pub(super) fn more_candidates(t: &TargetInfo) -> Vec<GraspCandidate> {
    let mut out = Vec::new();
    let flat = |v: Vec3| Vec3::new(v.x, v.y, 0.0).try_normalize(1e-9).unwrap_or_else(Vec3::x);
    let n = flat(t.normal);
    match t.shape {
        ObjectShape::Box { size: [length, width, _] } => {
            let m = Vec3::new(-n.y, n.x, 0.0);
            if width <= MAX_CLOSING_SPAN_M {
                out.extend(GRASP_TILTS_DEG.map(|b| box_face(t, GraspFace::FarEnd, -n, length / 2.0, b)));
            }
            if length <= MAX_CLOSING_SPAN_M {
                for s in [1.0, -1.0] {
                    out.extend(GRASP_TILTS_DEG.map(|b| box_face(t, GraspFace::Long, m * s, width / 2.0, b)));
                }
            }
            for (closing, across) in [(m, width), (n, length)] {
                if across <= MAX_CLOSING_SPAN_M {
                    out.extend(TOP_GRASP_RAISES_M.map(|r| top(t, closing, r)));
                }
            }
        }
        ObjectShape::Cylinder { radius, .. } => {
            for a in MORE_AZIMUTHS_DEG {
                out.extend(GRASP_TILTS_DEG.map(|b| side(t, GraspFace::Round, b, a.to_radians())));
            }
            if 2.0 * radius <= super::objects::MAX_CYLINDER_GRASP_DIAMETER {
                let reach = flat(t.base_centre);
                for a in TOP_CLOSINGS_DEG {
                    let closing = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), a.to_radians()) * reach;
                    out.extend(TOP_GRASP_RAISES_M.map(|r| top(t, closing, r)));
                }
            }
        }
    }
    out
}

/// How far the base of an object is lifted above the top of a neighbour beside it, m.
pub(super) const LIFT_CLEARANCE_M: f64 = 0.03;

/// How far an object may slide down in the hand from where it was grasped, m: the closing
/// and the lift's pull move it, so the planner also checks it this much lower against the
/// objects on the table, and lifts it this much higher over a neighbour beside it. Measured
/// by the scorer's `lift_shift_m` (the object's centre in the tcp frame, grasp point to
/// carry): over 40 default trials at seed 77, the
/// cylinders moved 12-25 mm (median 13 mm) and the boxes 2-23 mm; a canned jar moved 32.5 mm,
/// 28.5 mm of it down. Unmodelled, that slide let a carried jar graze a neighbour that the
/// plan kept 2.7 cm away (`trials --replay 6095049316843790563`).
pub const CARRY_SLIDE_M: f64 = 0.035;

/// Highest lift asked for, m (a lift the wrist cannot make in full is made in part).
pub(super) const MAX_LIFT_M: f64 = 0.30;

/// Horizontal gap within which a neighbour counts as beside the carried object, m: its
/// footprint's bounding circle comes this close to the carried one's.
pub(super) const BESIDE_GAP_M: f64 = 0.08;

/// The lift, m, at least `min_dz`, that takes the base of `carried` 3 cm (`LIFT_CLEARANCE_M`)
/// above the top of every object of `others` beside it (bounding circles closer than 8 cm,
/// `BESIDE_GAP_M`), at most 30 cm (`MAX_LIFT_M`).
pub fn lift_height(carried: &TargetInfo, others: &[TargetInfo], min_dz: f64) -> f64 {
    let reach = |t: &TargetInfo| match t.shape {
        crate::math::ObjectShape::Box { size } => 0.5 * (size[0] * size[0] + size[1] * size[1]).sqrt(),
        crate::math::ObjectShape::Cylinder { radius, .. } => radius,
    };
    let c = carried.base_centre;
    others
        .iter()
        .filter(|o| o.id != carried.id)
        .filter(|o| (o.base_centre - c).xy().norm() < reach(carried) + reach(o) + BESIDE_GAP_M)
        .map(|o| o.base_centre.z + object_height(o) + LIFT_CLEARANCE_M + CARRY_SLIDE_M - c.z)
        .fold(min_dz, f64::max)
        .min(MAX_LIFT_M.max(min_dz))
}

/// Name of a detected object's obstacle in the planner's world.
pub(super) fn obstacle_name(id: usize) -> String {
    match id.checked_sub(super::machine::REGION_ID_BASE) {
        Some(k) => format!("unrecognised_{k}"),
        None => format!("object_{id}"),
    }
}

/// The detector's estimate of an object as an obstacle.
pub(super) fn as_obstacle(t: &TargetInfo) -> crate::collision::Obstacle {
    use crate::collision::Obstacle;
    let (c, z) = (t.base_centre, t.base_centre.z);
    match t.shape {
        crate::math::ObjectShape::Box { size } => Obstacle::upright_box(&obstacle_name(t.id), c.x, c.y, z, size, t.yaw),
        crate::math::ObjectShape::Cylinder { radius, height } => {
            Obstacle::upright_cylinder(&obstacle_name(t.id), c.x, c.y, z, radius, height)
        }
    }
}

pub(super) fn object_height(t: &TargetInfo) -> f64 {
    match t.shape {
        crate::math::ObjectShape::Box { size } => size[2],
        crate::math::ObjectShape::Cylinder { height, .. } => height,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// An upright can of radius 4 cm and height 12 cm centred at `p`, seen from +x.
    pub(crate) fn can_at(id: usize, p: Vec3) -> TargetInfo {
        TargetInfo {
            id,
            grasp_point: p + Vec3::new(0.04, 0.0, 0.0),
            normal: Vec3::x(),
            shape: crate::math::ObjectShape::Cylinder { radius: 0.04, height: 0.12 },
            base_centre: p - Vec3::new(0.0, 0.0, 0.06),
            yaw: 0.0,
        }
    }

    #[test]
    fn a_cylinder_is_grasped_from_turned_sides_a_box_from_its_face_only() {
        // a can at -y of the base: its face (+x) turns toward the base (+y) first
        let can = can_at(1, Vec3::new(-0.6, -0.3, 0.59));
        let az = grasp_azimuths(&can);
        assert_eq!(az.len(), 5);
        assert_eq!(az[0], 0.0);
        let first = grasp_goal(&can, 0.0, az[1]);
        assert!(first.grasp_point.y > -0.3 + 0.01, "turned toward the base: {:?}", first.grasp_point);
        for &a in &az {
            let g = grasp_goal(&can, 0.0, a);
            // on the can's side at its radius, approaching its axis horizontally
            let c = Vec3::new(-0.6, -0.3, 0.59);
            assert!(((g.grasp_point - c).xy().norm() - 0.04).abs() < 1e-12);
            assert!((g.feature_point - c).norm() < 1e-12 && g.approach.z.abs() < 1e-12);
        }
        let mut box_ = can.clone();
        box_.shape = crate::math::ObjectShape::Box { size: [0.16, 0.06, 0.12] };
        assert_eq!(grasp_azimuths(&box_), vec![0.0]);
        assert_eq!(grasp_goal(&box_, 0.0, 0.5).grasp_point, box_.grasp_point);
    }

    #[test]
    fn the_lift_clears_the_neighbours_beside_the_carried_object_only() {
        let carried = can_at(1, Vec3::new(-0.6, 0.0, 0.59)); // base at 0.53, 0.12 tall
        let mut tall = can_at(2, Vec3::new(-0.6, 0.10, 0.645));
        tall.shape = crate::math::ObjectShape::Cylinder { radius: 0.0375, height: 0.23 };
        tall.base_centre = Vec3::new(-0.6, 0.10, 0.53);
        // alone, or with the tall can far away: the minimum
        assert_eq!(lift_height(&carried, &[], 0.10), 0.10);
        let mut far = tall.clone();
        far.base_centre = Vec3::new(-0.6, 0.40, 0.53);
        assert_eq!(lift_height(&carried, &[far], 0.10), 0.10);
        // beside it: the base 3 cm above the tall can's top, and the slide allowance more
        assert!((lift_height(&carried, &[tall.clone()], 0.10) - (0.26 + CARRY_SLIDE_M)).abs() < 1e-12);
        // never above the cap, and the carried object is not its own neighbour
        let mut tower = tall.clone();
        tower.shape = crate::math::ObjectShape::Cylinder { radius: 0.0375, height: 0.6 };
        assert_eq!(lift_height(&carried, &[tower], 0.10), MAX_LIFT_M);
        assert_eq!(lift_height(&carried, std::slice::from_ref(&carried), 0.10), 0.10);
    }
}
