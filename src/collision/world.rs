//! [`CollisionWorld`]: the robot's shapes (from the URDF, posed by the tree FK) and the
//! obstacles, built once and queried (never mutated). Rigid bodies join links over fixed joints;
//! joint i's lever arm `r_i` bounds how far any point distal to it lies from its axis (metres).

use super::Carried;
use super::CollisionError;
use super::convert::{ParryPose, SharedShape, near, parry_shape, point_probe, pose_to_parry};
use super::hull::{Box3, Hull, bounding_radius};
use super::obstacle::{Obstacle, ObstacleId, PartKind, RobotPartInfo};
use crate::kinematics::{ArmModel, TreeJoint, TreeJointKind};
use crate::math::{ARM_DOF, JointVector, Pose, Vec3};
use std::sync::Arc;

/// One collision shape of the robot, with what the checks need to know of it.
#[derive(Clone)]
pub(super) struct RobotShape {
    pub(super) name: Arc<str>,
    /// Index into `ArmModel::tree`.
    pub(super) link: usize,
    /// Shape pose in the link frame (URDF origin, with parry's cylinder axis y turned to z).
    pub(super) local: Pose,
    pub(super) shape: SharedShape,
    pub(super) kind: PartKind,
    /// Rigid body (tree index of the body's root link).
    pub(super) body: usize,
    /// The link does not move with any arm joint (the base plate).
    pub(super) fixed: bool,
    /// Not checked against `mount` obstacles (base plate and first arm link).
    pub(super) on_mount: bool,
    /// Enclosing capsule in the shape's (parry) frame: segment ends and radius, m.
    pub(super) hull: Hull,
}

/// One obstacle, placed once: its parry pose and shape, its f64 box and hull.
#[derive(Clone)]
pub(super) struct ObstacleEntry {
    pub(super) name: Arc<str>,
    pub(super) pose: ParryPose,
    /// Pose of the parry shape in the obstacle frame (cylinder axis fix).
    pub(super) local: Pose,
    pub(super) world: Pose,
    pub(super) shape: SharedShape,
    pub(super) aabb: Box3,
    pub(super) mount: bool,
    /// Bounding radius about the obstacle's origin, metres.
    pub(super) radius: f64,
    /// Enclosing capsule, base frame.
    pub(super) hull_a: Vec3,
    pub(super) hull_b: Vec3,
    pub(super) hull: Hull,
    /// Inverse of the shape's (parry-frame) pose in the base frame.
    pub(super) inverse: Pose,
}

/// Robot + obstacles. Cheap to clone (shapes are shared).
#[derive(Clone)]
pub struct CollisionWorld {
    pub(super) arm: Arc<ArmModel>,
    pub(super) robot: Vec<RobotShape>,
    pub(super) obstacles: Vec<ObstacleEntry>,
    pub(super) self_pairs: Vec<(u16, u16)>,
    /// Lever arm bound of each joint over the robot's own shapes, metres.
    pub(super) lever: [f64; ARM_DOF],
    /// Chain distance bound from each joint's axis to the tcp origin, metres.
    pub(super) lever_tcp: [f64; ARM_DOF],
    pub(super) tcp_link: usize,
    /// Rigid body of the tcp (the last arm link, flange and palm).
    pub(super) tcp_body: usize,
    pub(super) fk: super::fast::TreeFk,
}

impl std::fmt::Debug for CollisionWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollisionWorld")
            .field("robot_shapes", &self.robot.len())
            .field("obstacles", &self.obstacles.iter().map(|o| o.name.as_ref()).collect::<Vec<_>>())
            .field("self_pairs", &self.self_pairs.len())
            .finish()
    }
}

impl CollisionWorld {
    /// Builds the world from the arm model (its link shapes) and the obstacles (static workcell
    /// and detected objects, in that order: [`ObstacleId`]s index this list).
    pub fn new(arm: &ArmModel, obstacles: &[Obstacle]) -> Result<Self, CollisionError> {
        let tree = &arm.tree;
        let body = rigid_bodies(tree);
        let moved_by = moved_by(tree);
        let robot = robot_shapes(arm, &body, &moved_by);
        let self_pairs = checked_self_pairs(tree, &body, &robot);
        let tcp_link = arm.link_index("tcp").unwrap_or(tree.len() - 1);
        let (lever, lever_tcp) = joint_lever_arms(arm, &moved_by, tcp_link);
        let entries = obstacle_entries(obstacles)?;
        Ok(Self {
            arm: Arc::new(arm.clone()),
            robot,
            obstacles: entries,
            self_pairs,
            lever,
            lever_tcp,
            tcp_link,
            tcp_body: body[tcp_link],
            fk: super::fast::TreeFk::new(arm),
        })
    }

    /// The workcell file's static obstacles followed by `objects` (the detector's estimates):
    /// the usual world of the table-clearing task. Object ids start at the workcell's count.
    pub fn from_workcell(
        arm: &ArmModel,
        workcell: impl AsRef<std::path::Path>,
        objects: &[Obstacle],
    ) -> Result<Self, CollisionError> {
        let mut all = super::load_workcell(workcell)?;
        all.extend_from_slice(objects);
        Self::new(arm, &all)
    }

    /// The arm model the world was built from.
    pub fn arm(&self) -> &ArmModel {
        &self.arm
    }

    /// Obstacle id by name.
    pub fn obstacle_id(&self, name: &str) -> Option<ObstacleId> {
        self.obstacles.iter().position(|o| o.name.as_ref() == name).map(ObstacleId)
    }

    /// Name of an obstacle.
    pub fn obstacle_name(&self, id: ObstacleId) -> &str {
        &self.obstacles[id.0].name
    }

    /// Pose of an obstacle's shape in the base frame.
    pub fn obstacle_pose(&self, id: ObstacleId) -> Pose {
        self.obstacles[id.0].world
    }

    /// Number of obstacles.
    pub fn obstacle_count(&self) -> usize {
        self.obstacles.len()
    }

    /// The robot's shapes, in check order.
    pub fn robot_parts(&self) -> Vec<RobotPartInfo> {
        self.robot.iter().map(|r| RobotPartInfo { link: r.name.to_string(), kind: r.kind }).collect()
    }

    /// The self-collision pairs that are checked, as link names.
    pub fn self_pairs(&self) -> Vec<(String, String)> {
        self.self_pairs
            .iter()
            .map(|&(a, b)| (self.robot[a as usize].name.to_string(), self.robot[b as usize].name.to_string()))
            .collect()
    }

    /// True when `p` (base frame, m) lies inside an obstacle or closer than `margin` to it;
    /// returns the obstacle's name.
    pub fn point_in_obstacle(&self, p: &Vec3, margin: f64) -> Option<&str> {
        let (pp, ball) = point_probe(p);
        self.obstacles
            .iter()
            .find(|o| near(&pp, &ball, &o.pose, o.shape.as_ref(), margin.max(1e-6) as f32).is_some())
            .map(|o| o.name.as_ref())
    }

    /// Lever-arm bound of each joint (metres): no point of the robot (with `carried`, when
    /// given) moves more than `Σ_i |Δq_i| · r_i` for a joint change Δq.
    pub fn lever_arms(&self, carried: Option<&Carried>) -> [f64; ARM_DOF] {
        let mut r = self.lever;
        if let Some(c) = carried {
            let o = &self.obstacles[c.object.0];
            let reach = |p: &Pose| p.translation.vector.norm();
            let extra = reach(&c.tcp_from_object).max(c.slid.map_or(0.0, |s| reach(&s.tcp_from_object))) + o.radius;
            for i in 0..ARM_DOF {
                r[i] = r[i].max(self.lever_tcp[i] + extra);
            }
        }
        r
    }

    /// Upper bound on how far any point of the robot moves between `q0` and `q1` along the
    /// straight joint-space segment, metres.
    pub fn motion_bound(&self, q0: &JointVector, q1: &JointVector, carried: Option<&Carried>) -> f64 {
        let r = self.lever_arms(carried);
        (0..ARM_DOF).map(|i| (q1[i] - q0[i]).abs() * r[i]).sum()
    }
}

/// Rigid bodies: a link joined to its parent by a fixed joint belongs to the parent's body
/// (tree index of the body's root link, per link).
fn rigid_bodies(tree: &[TreeJoint]) -> Vec<usize> {
    let mut body = vec![0usize; tree.len()];
    for (k, t) in tree.iter().enumerate() {
        body[k] = match (t.parent, &t.kind) {
            (Some(p), TreeJointKind::Fixed) => body[p],
            _ => k,
        };
    }
    body
}

/// Which arm joints move each link (all false: the link does not move).
fn moved_by(tree: &[TreeJoint]) -> Vec<[bool; ARM_DOF]> {
    let mut moved_by = vec![[false; ARM_DOF]; tree.len()];
    for (k, t) in tree.iter().enumerate() {
        if let Some(p) = t.parent {
            moved_by[k] = moved_by[p];
        }
        if let TreeJointKind::Arm(i) = t.kind {
            moved_by[k][i] = true;
        }
    }
    moved_by
}

/// Every link's shapes, in tree order.
fn robot_shapes(arm: &ArmModel, body: &[usize], moved_by: &[[bool; ARM_DOF]]) -> Vec<RobotShape> {
    let first_arm_link = arm.arm_links[0];
    let mut robot = Vec::new();
    for (k, t) in arm.tree.iter().enumerate() {
        for s in &t.shapes {
            let (shape, fix) = parry_shape(&s.kind);
            robot.push(RobotShape {
                name: Arc::from(t.link.as_str()),
                link: k,
                local: s.origin * fix,
                shape,
                kind: PartKind::of_link(&t.link),
                body: body[k],
                fixed: !moved_by[k].iter().any(|&m| m),
                on_mount: !moved_by[k].iter().any(|&m| m) || body[k] == body[first_arm_link],
                hull: Hull::of(&s.kind),
            });
        }
    }
    robot
}

/// The self-collision pairs: shapes of different bodies that are not adjacent (one body the
/// nearest shape-carrying ancestor of the other) and not both of the hand.
fn checked_self_pairs(tree: &[TreeJoint], body: &[usize], robot: &[RobotShape]) -> Vec<(u16, u16)> {
    // The nearest ancestor body that carries shapes ("shape parent"), for adjacency.
    let has_shapes = |b: usize| robot.iter().any(|r| r.body == b);
    let shape_parent = |b: usize| -> Option<usize> {
        let mut cur = tree[b].parent.map(|p| body[p]);
        while let Some(c) = cur {
            if has_shapes(c) {
                return Some(c);
            }
            cur = tree[c].parent.map(|p| body[p]);
        }
        None
    };
    let mut self_pairs = Vec::new();
    for a in 0..robot.len() {
        for b in (a + 1)..robot.len() {
            let (ra, rb) = (&robot[a], &robot[b]);
            let same = ra.body == rb.body;
            let adjacent = shape_parent(ra.body) == Some(rb.body) || shape_parent(rb.body) == Some(ra.body);
            let hand_internal = ra.kind.is_hand() && rb.kind.is_hand();
            if !(same || adjacent || hand_internal) {
                self_pairs.push((a as u16, b as u16));
            }
        }
    }
    self_pairs
}

/// Lever arms: distance bound from joint i's axis to every point distal to it, as the sum of
/// the joint offsets along the tree path (configuration independent); over the robot's shapes,
/// and to the tcp origin.
fn joint_lever_arms(arm: &ArmModel, moved_by: &[[bool; ARM_DOF]], tcp_link: usize) -> ([f64; ARM_DOF], [f64; ARM_DOF]) {
    let tree = &arm.tree;
    let chain_dist = |from_link: usize, to_link: usize| -> Option<f64> {
        let mut d = 0.0;
        let mut cur = to_link;
        while cur != from_link {
            d += tree[cur].origin.translation.vector.norm();
            cur = tree[cur].parent?;
        }
        Some(d)
    };
    let mut lever = [0.0; ARM_DOF];
    let mut lever_tcp = [0.0; ARM_DOF];
    for i in 0..ARM_DOF {
        let li = arm.arm_links[i];
        for (k, t) in tree.iter().enumerate() {
            if !moved_by[k][i] {
                continue;
            }
            let Some(d) = chain_dist(li, k) else { continue };
            for s in &t.shapes {
                let r = d + s.origin.translation.vector.norm() + bounding_radius(&s.kind);
                lever[i] = f64::max(lever[i], r);
            }
        }
        lever_tcp[i] = chain_dist(li, tcp_link).unwrap_or(0.0);
    }
    (lever, lever_tcp)
}

/// The obstacles validated (finite, positive sizes, unique names) and placed.
fn obstacle_entries(obstacles: &[Obstacle]) -> Result<Vec<ObstacleEntry>, CollisionError> {
    let mut entries = Vec::with_capacity(obstacles.len());
    for o in obstacles {
        o.validate("caller")?;
        if entries.iter().any(|e: &ObstacleEntry| e.name.as_ref() == o.name) {
            return Err(CollisionError::DuplicateName { origin: "caller".into(), name: o.name.clone() });
        }
        entries.push(ObstacleEntry::new(o));
    }
    Ok(entries)
}

impl ObstacleEntry {
    fn new(o: &Obstacle) -> Self {
        let (shape, fix) = parry_shape(&o.kind);
        let world = o.pose * fix;
        let pose = pose_to_parry(&world);
        let hull = Hull::of(&o.kind);
        let (aabb, hull_a, hull_b) = hull.place(&world, 0.0);
        Self {
            hull_a,
            hull_b,
            hull,
            inverse: world.inverse(),
            name: Arc::from(o.name.as_str()),
            pose,
            local: fix,
            world: o.pose,
            shape,
            aabb,
            mount: o.mount,
            radius: bounding_radius(&o.kind),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::arm;
    use super::*;
    use crate::kinematics::HandConfig;

    #[test]
    fn adjacent_and_hand_pairs_are_excluded() {
        let a = arm();
        let w = CollisionWorld::new(&a, &[]).expect("world");
        let pairs = w.self_pairs();
        let has = |x: &str, y: &str| pairs.iter().any(|(p, q)| (p == x && q == y) || (p == y && q == x));
        assert!(!has("arm_2_link", "arm_3_link"), "adjacent");
        assert!(!has("arm_7_link", "bh_base"), "same rigid body via the flange");
        assert!(!has("bh_base", "bh_f1_proximal") && !has("bh_f1_distal", "bh_f3_distal"), "hand internal");
        assert!(has("arm_3_link", "arm_5_link") && has("arm_2_link", "bh_base") && has("arm_1_link", "bh_f3_distal"));
    }

    #[test]
    fn lever_arms_bound_real_motion() {
        use rand::{Rng, SeedableRng};
        let a = arm();
        let w = CollisionWorld::new(&a, &[]).expect("world");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let hand = HandConfig::open();
        for _ in 0..300 {
            let q0 = JointVector::from_fn(|i, _| rng.random_range(a.joints[i].lower..a.joints[i].upper));
            let dq = JointVector::from_fn(|_, _| rng.random_range(-0.05..0.05));
            let q1 = q0 + dq;
            let bound = w.motion_bound(&q0, &q1, None);
            let p0 = a.link_poses(&q0, &hand);
            let p1 = a.link_poses(&q1, &hand);
            // sample the shapes' extreme points: corners of boxes, cylinder/capsule end caps
            for r in &w.robot {
                let t0 = p0[r.link] * r.local;
                let t1 = p1[r.link] * r.local;
                let ab = r.shape.compute_local_aabb();
                for c in 0..8 {
                    let v = Vec3::new(
                        if c & 1 == 0 { ab.mins.x } else { ab.maxs.x } as f64,
                        if c & 2 == 0 { ab.mins.y } else { ab.maxs.y } as f64,
                        if c & 4 == 0 { ab.mins.z } else { ab.maxs.z } as f64,
                    );
                    let m = (t1 * nalgebra::Point3::from(v) - t0 * nalgebra::Point3::from(v)).norm();
                    assert!(m <= bound + 1e-9, "{}: moved {m} > bound {bound}", r.name);
                }
            }
        }
    }
}
