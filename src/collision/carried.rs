//! The object carried in the hand: an obstacle of the world that leaves the obstacles and
//! moves with the tcp, `T_base_object = T_base_tcp(q) · tcp_from_object`; checked against the
//! obstacles (but the surface it is lifted off) and the arm links off the hand's rigid body.

use super::CollisionWorld;
use super::check::{CheckConfig, Collision, Scratch};
use super::convert::{ParryPose, near, pose_to_parry};
use super::obstacle::{ObstacleId, PartKind};
use crate::math::Pose;

/// An obstacle of the world that is carried in the hand: it leaves the obstacles and moves
/// with the tcp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carried {
    /// Which obstacle (the grasped object's estimate).
    pub object: ObstacleId,
    /// Pose of that obstacle's shape in the tcp frame, fixed while carried.
    pub tcp_from_object: Pose,
    /// Where it may have slid to in the hand, checked too against some obstacles.
    pub slid: Option<Slid>,
}

/// A second pose of the carried object in the tcp frame, where it may have slid to in the
/// hand since the grasp: checked against the obstacles from `from` on (the objects on the
/// table, not the workcell's table it was lifted off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slid {
    /// Pose of the slid shape in the tcp frame.
    pub tcp_from_object: Pose,
    /// The first obstacle it is checked against; those before it are not.
    pub from: usize,
}

impl Carried {
    /// The same, also checked slid `down` metres (along the base frame's −z at the grasp pose
    /// `tcp`) against the obstacles from `from` on.
    pub fn with_slide(mut self, tcp: &Pose, down: f64, from: usize) -> Self {
        let drop = tcp.inverse().rotation * crate::math::Vec3::new(0.0, 0.0, -down);
        let mut slid = self.tcp_from_object;
        slid.translation.vector += drop;
        self.slid = Some(Slid { tcp_from_object: slid, from });
        self
    }
}

impl CollisionWorld {
    /// The [`Carried`] for obstacle `object` held at the tcp pose `tcp` (the pose at the grasp):
    /// `tcp_from_object = tcp⁻¹ · T_base_object`.
    pub fn carry(&self, object: ObstacleId, tcp: &Pose) -> Carried {
        Carried { object, tcp_from_object: tcp.inverse() * self.obstacles[object.0].world, slid: None }
    }

    /// The first pair of the carried object (placed from the scratch's tcp pose) closer than the
    /// margin: against the obstacles, then against the arm.
    #[inline]
    pub(super) fn carried_collision(&self, cfg: &CheckConfig, margin: f64, s: &Scratch) -> Option<Collision> {
        let c = cfg.carried?;
        let m_obstacles = cfg.carried_margin.map_or(margin, |m| m.max(margin));
        let (m32, mo32) = (margin as f32, m_obstacles as f32);
        let co = &self.obstacles[c.object.0];
        // the object at the base-frame pose `w` (`p` in parry's types), against the obstacles
        // from `from` on
        let against_obstacles = |w: &Pose, p: &ParryPose, from: usize| {
            let bb = co.hull.world_aabb(w, m_obstacles);
            self.obstacles.iter().enumerate().skip(from).find_map(|(j, o)| {
                if j == c.object.0 || cfg.carried_support == Some(ObstacleId(j)) || !bb.intersects(&o.aabb) {
                    return None;
                }
                near(p, co.shape.as_ref(), &o.pose, o.shape.as_ref(), mo32).map(|d| Collision {
                    a: co.name.clone(),
                    b: o.name.clone(),
                    distance: d,
                })
            })
        };
        let at = |tcp_from_object: &Pose| s.poses[self.tcp_link] * tcp_from_object * co.local;
        let w = at(&c.tcp_from_object);
        let cp = pose_to_parry(&w);
        if let Some(hit) = against_obstacles(&w, &cp, 0) {
            return Some(hit);
        }
        if let Some(sl) = c.slid {
            let ws = at(&sl.tcp_from_object);
            if let Some(hit) = against_obstacles(&ws, &pose_to_parry(&ws), sl.from) {
                return Some(hit);
            }
        }
        let cbb = co.hull.world_aabb(&w, margin);
        for (i, r) in self.robot.iter().enumerate() {
            // the hand's rigid body (flange, last link) holds the object: never checked
            if r.kind != PartKind::Arm || r.body == self.tcp_body || !cbb.intersects(&s.bb[i]) {
                continue;
            }
            if let Some(d) = near(&cp, co.shape.as_ref(), &pose_to_parry(&s.iso[i]), r.shape.as_ref(), m32) {
                return Some(Collision { a: co.name.clone(), b: r.name.clone(), distance: d });
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::super::Obstacle;
    use super::super::testing::arm;
    use super::*;
    use crate::kinematics::HandConfig;
    use crate::math::JointVector;

    #[test]
    fn grasp_target_may_touch_fingers_only_and_carried_object_is_checked() {
        let a = arm();
        let q = JointVector::zeros();
        let tcp = crate::kinematics::fk(&a, &q);
        // a small box between the open fingers, just in front of the tcp
        let p = tcp.translation.vector;
        let obj = Obstacle::upright_box("obj", p.x, p.y + 0.058, p.z - 0.01, [0.03, 0.02, 0.03], 0.0);
        let w = CollisionWorld::new(&a, &[obj]).expect("world");
        let id = w.obstacle_id("obj").expect("id");
        let mut cfg = CheckConfig::new(HandConfig::open()).with_margin(0.0);
        let c = w.check(&q, &cfg).expect("touches a finger");
        assert!(c.a.starts_with("bh_f"), "{c}");
        cfg.grasp_target = Some(id);
        assert_eq!(w.check(&q, &cfg), None);
        // carried far out in front: collides with nothing; carried into the upper arm: reported
        cfg.grasp_target = None;
        cfg.carried = Some(Carried { object: id, tcp_from_object: Pose::translation(0.0, 0.0, 0.05), slid: None });
        assert_eq!(w.check(&q, &cfg), None);
        cfg.carried = Some(Carried { object: id, tcp_from_object: Pose::translation(0.0, 0.0, -0.7), slid: None });
        let c = w.check(&q, &cfg).expect("carried object in the arm");
        assert_eq!(c.a.as_ref(), "obj");
    }

    /// The slid pose is checked against the obstacles from `from` on, and only those: a box
    /// 2.5 cm below the carried one keeps the 1 cm margin from it as held, not from it slid
    /// 3.5 cm down.
    #[test]
    fn the_slid_carried_object_is_checked_against_the_objects_only() {
        let a = arm();
        let q = JointVector::zeros();
        let tcp = crate::kinematics::fk(&a, &q);
        let held = Obstacle::upright_box("held", 0.3, 0.0, 0.98, [0.04; 3], 0.0);
        let below = Obstacle::upright_box("below", 0.3, 0.0, 0.90, [0.04, 0.04, 0.055], 0.0); // top 0.955
        let w = CollisionWorld::new(&a, &[held, below]).expect("world");
        let id = w.obstacle_id("held").expect("id");
        let mut cfg = CheckConfig::new(HandConfig::open()).with_margin(0.01);
        cfg.carried = Some(w.carry(id, &tcp));
        assert_eq!(w.check(&q, &cfg), None, "as held it keeps the margin");
        cfg.carried = Some(w.carry(id, &tcp).with_slide(&tcp, 0.035, 0));
        let c = w.check(&q, &cfg).expect("slid, it reaches the box below");
        assert_eq!((c.a.as_ref(), c.b.as_ref()), ("held", "below"));
        cfg.carried = Some(w.carry(id, &tcp).with_slide(&tcp, 0.035, 2));
        assert_eq!(w.check(&q, &cfg), None, "the box below is before `from`");
        // the slid pose moves the bound on how far the carried object sweeps
        let slid = w.carry(id, &tcp).with_slide(&tcp, 0.035, 0);
        assert!(w.lever_arms(Some(&slid)) >= w.lever_arms(Some(&w.carry(id, &tcp))));
    }
}
