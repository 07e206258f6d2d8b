//! [`CollisionWorld`]: the robot's shapes (from the URDF, posed by `link_poses`) and the
//! obstacles, queried (never mutated) with a [`CheckConfig`] that says how the hand is posed,
//! which margin applies, what is carried and what may be touched.

use super::CollisionError;
use super::convert::{pose_to_parry, vec_from_parry};
use crate::kinematics::{ArmModel, HandConfig, ShapeKind, TreeJointKind};
use crate::math::{ARM_DOF, JointVector, Pose, Vec3};
use parry3d::query::ClosestPoints;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, Shape};
use std::sync::Arc;

/// Default safety margin, metres.
pub const DEFAULT_MARGIN: f64 = 0.01;
/// Smallest edge-check resolution, metres (used when the margin is below it, e.g. 0).
const MIN_RESOLUTION: f64 = 0.002;

/// Which part of the robot a shape belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartKind {
    /// Arm links, the base plate and the flange.
    Arm,
    /// The BarrettHand's palm (link `bh_base`).
    Palm,
    /// A finger link (links `bh_f*`).
    Finger,
    /// The object carried in the hand.
    Carried,
}

/// An obstacle: a static workcell part or an object as the detector estimated it.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Unique name (reported in collisions).
    pub name: String,
    /// Pose of the shape in the base frame (cylinders and capsules along its local z).
    pub pose: Pose,
    /// The primitive.
    pub kind: ShapeKind,
    /// The arm is mounted on it: the base link and the first arm link are not checked against it.
    pub mount: bool,
}

impl Obstacle {
    /// An upright cylinder standing on `z_bottom` with its axis through (x, y); metres.
    pub fn upright_cylinder(name: &str, x: f64, y: f64, z_bottom: f64, radius: f64, height: f64) -> Self {
        Self {
            name: name.to_string(),
            pose: Pose::translation(x, y, z_bottom + height / 2.0),
            kind: ShapeKind::Cylinder { radius, half_length: height / 2.0 },
            mount: false,
        }
    }

    /// An upright box standing on `z_bottom`, centred on (x, y), of full `size` (m), turned by
    /// `yaw` (rad) about the vertical.
    pub fn upright_box(name: &str, x: f64, y: f64, z_bottom: f64, size: [f64; 3], yaw: f64) -> Self {
        Self {
            name: name.to_string(),
            pose: Pose::from_parts(
                nalgebra::Translation3::new(x, y, z_bottom + size[2] / 2.0),
                nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            ),
            kind: ShapeKind::Box { half: [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0] },
            mount: false,
        }
    }

    fn validate(&self, origin: &str) -> Result<(), CollisionError> {
        let bad = |field: &'static str, message: &str| CollisionError::BadObstacle {
            origin: origin.to_string(),
            name: self.name.clone(),
            field,
            message: message.to_string(),
        };
        let t = self.pose.translation.vector;
        let r = self.pose.rotation;
        if !crate::math::all_finite(&[t.x, t.y, t.z, r.w, r.i, r.j, r.k]) {
            return Err(bad("pose", "must be finite"));
        }
        let ok = |x: f64| x.is_finite() && x > 0.0;
        let sizes_ok = match self.kind {
            ShapeKind::Box { half } => half.iter().all(|&h| ok(h)),
            ShapeKind::Cylinder { radius, half_length } | ShapeKind::Capsule { radius, half_length } => {
                ok(radius) && ok(half_length)
            }
            ShapeKind::Sphere { radius } => ok(radius),
        };
        if !sizes_ok {
            return Err(bad("kind", "sizes must be finite and > 0 (metres)"));
        }
        Ok(())
    }
}

/// Index of an obstacle in a [`CollisionWorld`] (the order they were given in).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ObstacleId(pub usize);

/// An obstacle of the world that is carried in the hand: it leaves the obstacles and moves
/// with the tcp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carried {
    /// Which obstacle (the grasped object's estimate).
    pub object: ObstacleId,
    /// Pose of that obstacle's shape in the tcp frame, fixed while carried.
    pub tcp_from_object: Pose,
}

/// How one check is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckConfig {
    /// Hand joint angles used to pose the palm and fingers.
    pub hand: HandConfig,
    /// Safety margin, metres: a pair closer than this collides.
    pub margin: f64,
    /// The object being grasped: the fingers may touch it (palm and arm may not).
    pub grasp_target: Option<ObstacleId>,
    /// The object carried in the hand.
    pub carried: Option<Carried>,
    /// An obstacle the carried object may touch (the surface it is lifted off).
    pub carried_support: Option<ObstacleId>,
}

impl CheckConfig {
    /// Hand `hand`, the default margin, nothing grasped or carried.
    pub fn new(hand: HandConfig) -> Self {
        Self { hand, margin: DEFAULT_MARGIN, grasp_target: None, carried: None, carried_support: None }
    }

    /// The same with another margin, metres.
    pub fn with_margin(mut self, margin: f64) -> Self {
        self.margin = margin;
        self
    }
}

/// A colliding pair: the names of both parts and their distance.
#[derive(Debug, Clone, PartialEq)]
pub struct Collision {
    /// The robot part (a link name, or the carried object's name).
    pub a: Arc<str>,
    /// The other part: an obstacle or another link.
    pub b: Arc<str>,
    /// Distance between them, metres (0 when they intersect), below the margin.
    pub distance: f64,
}

impl std::fmt::Display for Collision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} x {} ({:.4} m apart)", self.a, self.b, self.distance)
    }
}

/// Public description of one robot shape (for tests and reports).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotPartInfo {
    /// Link name.
    pub link: String,
    /// Part kind.
    pub kind: PartKind,
}

#[derive(Clone)]
struct RobotShape {
    name: Arc<str>,
    /// Index into `ArmModel::tree`.
    link: usize,
    /// Shape pose in the link frame (URDF origin, with parry's cylinder axis y turned to z).
    local: Pose,
    shape: Arc<dyn Shape>,
    kind: PartKind,
    /// Rigid body (tree index of the body's root link).
    body: usize,
    /// The link does not move with any arm joint (the base plate).
    fixed: bool,
    /// Not checked against `mount` obstacles (base plate and first arm link).
    on_mount: bool,
    /// Enclosing capsule in the shape's (parry) frame: segment ends and radius, m.
    hull: Hull,
}

#[derive(Clone)]
struct ObstacleEntry {
    name: Arc<str>,
    pose: parry3d::math::Pose,
    /// Pose of the parry shape in the obstacle frame (cylinder axis fix).
    local: Pose,
    world: Pose,
    shape: Arc<dyn Shape>,
    aabb: Box3,
    mount: bool,
    /// Bounding radius about the obstacle's origin, metres.
    radius: f64,
    /// Enclosing capsule, base frame.
    hull_a: Vec3,
    hull_b: Vec3,
    hull: Hull,
    /// Inverse of the shape's (parry-frame) pose in the base frame.
    inverse: Pose,
}

/// An axis-aligned box, base frame, m: the first test of every pair. In f64, so the hot path
/// converts nothing to parry's f32 types.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Box3 {
    lo: Vec3,
    hi: Vec3,
}

impl Box3 {
    /// True when the boxes overlap or touch (closed boxes, as parry's `Aabb::intersects`).
    #[inline]
    fn intersects(&self, o: &Box3) -> bool {
        self.lo.x <= o.hi.x
            && o.lo.x <= self.hi.x
            && self.lo.y <= o.hi.y
            && o.lo.y <= self.hi.y
            && self.lo.z <= o.hi.z
            && o.lo.z <= self.hi.z
    }
}

/// A capsule that encloses a shape (segment a–b, radius r), `exact` when it is the shape.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hull {
    a: Vec3,
    b: Vec3,
    r: f64,
    exact: bool,
    /// (radius, half length) of a cylinder (axis y of the parry frame).
    cylinder: Option<(f64, f64)>,
    /// Half extents of a box.
    cuboid: Option<[f64; 3]>,
    /// Radius of the ball about the segment's midpoint that holds the hull, m.
    reach: f64,
}

impl Hull {
    /// In the parry frame of the shape (cylinders along y, capsules along z).
    fn of(kind: &ShapeKind) -> Self {
        // the segment's half e, the radius about it, and whether the capsule is the shape
        let (e, r, exact) = match *kind {
            ShapeKind::Box { half } => {
                let k = (0..3).max_by(|&i, &j| half[i].total_cmp(&half[j])).unwrap_or(0);
                let mut e = Vec3::zeros();
                e[k] = half[k];
                (e, (0..3).filter(|&i| i != k).map(|i| half[i] * half[i]).sum::<f64>().sqrt(), false)
            }
            ShapeKind::Cylinder { radius, half_length } => (Vec3::new(0.0, half_length, 0.0), radius, false),
            ShapeKind::Capsule { radius, half_length } => (Vec3::new(0.0, 0.0, half_length), radius, true),
            ShapeKind::Sphere { radius } => (Vec3::zeros(), radius, true),
        };
        let cylinder = match *kind {
            ShapeKind::Cylinder { radius, half_length } => Some((radius, half_length)),
            _ => None,
        };
        let cuboid = match *kind {
            ShapeKind::Box { half } => Some(half),
            _ => None,
        };
        Self { a: -e, b: e, r, exact, cylinder, cuboid, reach: e.norm() + r }
    }
}

impl Hull {
    /// The axis-aligned box, grown by `margin`, of the shape this hull was made of with its
    /// parry frame at `w`, and the hull's segment ends there, from one rotation matrix. The box
    /// in closed form: a cylinder of radius ρ and half length h along the unit axis a has half
    /// extents `h|a_i| + ρ√(1 − a_i²)`, a box of half extents e turned by R has `Σ_j |R_ij| e_j`,
    /// and a capsule or a sphere is its hull (the segment's box grown by the radius). The same
    /// box as parry's `compute_aabb` (up to rounding), which finds the cylinder's from six
    /// support points: this is what every check computes for every part.
    #[inline]
    fn place(&self, w: &Pose, margin: f64) -> (Box3, Vec3, Vec3) {
        let c = w.translation.vector;
        let m = w.rotation.to_rotation_matrix().into_inner();
        let (a, b) = (m * self.a + c, m * self.b + c);
        let e = if let Some((radius, half)) = self.cylinder {
            let ax = m.column(1);
            Vec3::from_fn(|i, _| half * ax[i].abs() + radius * (1.0 - ax[i] * ax[i]).max(0.0).sqrt())
        } else if let Some(half) = self.cuboid {
            Vec3::from_fn(|i, _| (0..3).map(|j| m[(i, j)].abs() * half[j]).sum())
        } else {
            let g = Vec3::from_element(self.r + margin);
            return (Box3 { lo: a.inf(&b) - g, hi: a.sup(&b) + g }, a, b);
        };
        let g = e.add_scalar(margin);
        (Box3 { lo: c - g, hi: c + g }, a, b)
    }

    /// The box of [`Hull::place`] alone.
    fn world_aabb(&self, w: &Pose, margin: f64) -> Box3 {
        self.place(w, margin).0
    }
}

/// Per-thread buffers of a check (no allocation per configuration).
#[derive(Default)]
struct Scratch {
    poses: Vec<Pose>,
    iso: Vec<Pose>,
    bb: Vec<Box3>,
    seg: Vec<(Vec3, Vec3)>,
    sph: Vec<(Vec3, f64)>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// Robot + obstacles. Cheap to clone (shapes are shared).
#[derive(Clone)]
pub struct CollisionWorld {
    arm: Arc<ArmModel>,
    robot: Vec<RobotShape>,
    obstacles: Vec<ObstacleEntry>,
    self_pairs: Vec<(u16, u16)>,
    /// Lever arm bound of each joint over the robot's own shapes, metres.
    lever: [f64; ARM_DOF],
    /// Chain distance bound from each joint's axis to the tcp origin, metres.
    lever_tcp: [f64; ARM_DOF],
    tcp_link: usize,
    /// Rigid body of the tcp (the last arm link, flange and palm).
    tcp_body: usize,
    fk: super::fast::TreeFk,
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

/// parry shape of a primitive and the pose that turns parry's axis convention into ours.
fn parry_shape(kind: &ShapeKind) -> (Arc<dyn Shape>, Pose) {
    let f = |x: f64| x as f32;
    match *kind {
        ShapeKind::Box { half } => {
            (Arc::new(Cuboid::new(parry3d::math::Vector::new(f(half[0]), f(half[1]), f(half[2])))), Pose::identity())
        }
        // parry's cylinder runs along its y axis; a +90° turn about x carries y onto z.
        ShapeKind::Cylinder { radius, half_length } => (
            Arc::new(Cylinder::new(f(half_length), f(radius))),
            Pose::rotation(Vec3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0)),
        ),
        ShapeKind::Capsule { radius, half_length } => {
            (Arc::new(Capsule::new_z(f(half_length), f(radius))), Pose::identity())
        }
        ShapeKind::Sphere { radius } => (Arc::new(Ball::new(f(radius))), Pose::identity()),
    }
}

/// Radius of a ball about the shape's own origin that contains it, metres.
fn bounding_radius(kind: &ShapeKind) -> f64 {
    match *kind {
        ShapeKind::Box { half } => Vec3::from(half).norm(),
        ShapeKind::Cylinder { radius, half_length } => radius.hypot(half_length),
        ShapeKind::Capsule { radius, half_length } => radius + half_length,
        ShapeKind::Sphere { radius } => radius,
    }
}

fn part_kind(link: &str) -> PartKind {
    if link == "bh_base" {
        PartKind::Palm
    } else if link.starts_with("bh_f") {
        PartKind::Finger
    } else {
        PartKind::Arm
    }
}

fn is_hand(k: PartKind) -> bool {
    matches!(k, PartKind::Palm | PartKind::Finger)
}

/// Distance between two shapes if it is below `margin` (Some(0) when they intersect).
#[inline]
fn near(
    p1: &parry3d::math::Pose,
    s1: &dyn Shape,
    p2: &parry3d::math::Pose,
    s2: &dyn Shape,
    margin: f32,
) -> Option<f64> {
    match parry3d::query::closest_points(p1, s1, p2, s2, margin) {
        Ok(ClosestPoints::Disjoint) => None,
        Ok(ClosestPoints::Intersecting) => Some(0.0),
        Ok(ClosestPoints::WithinMargin(a, b)) => {
            let d = vec_from_parry(b - a).norm();
            if d < margin as f64 { Some(d) } else { None }
        }
        // Unsupported pair: cannot happen for convex primitives; be conservative.
        Err(_) => Some(0.0),
    }
}

/// Distance lower bound between shape A (world hull segment `sa`, hull `ha`) and shape B (world
/// hull segment `sb`, hull `hb`, inverse world pose `inv_b`), and whether it is exact: exact when
/// A is a capsule (or ball) and B a capsule, box or cylinder; else the enclosing capsules'.
fn pair_bound(sa: &(Vec3, Vec3), ha: &Hull, sb: &(Vec3, Vec3), hb: &Hull, inv_b: &Pose) -> (f64, bool) {
    use super::fast::{segment_box_distance, segment_cylinder_distance, segment_distance};
    let local = |p: &Vec3| (inv_b * nalgebra::Point3::from(*p)).coords;
    if let Some(half) = &hb.cuboid {
        let d = segment_box_distance(&local(&sa.0), &local(&sa.1), half) - ha.r;
        return (d, ha.exact);
    }
    if ha.exact {
        if hb.exact {
            return (segment_distance(&sa.0, &sa.1, &sb.0, &sb.1) - ha.r - hb.r, true);
        }
        if let Some((r, h)) = hb.cylinder {
            return (segment_cylinder_distance(&local(&sa.0), &local(&sa.1), r, h) - ha.r, true);
        }
    }
    (segment_distance(&sa.0, &sa.1, &sb.0, &sb.1) - ha.r - hb.r, false)
}

impl CollisionWorld {
    /// Builds the world from the arm model (its link shapes) and the obstacles (static workcell
    /// and detected objects, in that order: [`ObstacleId`]s index this list).
    pub fn new(arm: &ArmModel, obstacles: &[Obstacle]) -> Result<Self, CollisionError> {
        let tree = &arm.tree;
        // Rigid bodies: a link joined to its parent by a fixed joint belongs to the parent's body.
        let mut body = vec![0usize; tree.len()];
        for (k, t) in tree.iter().enumerate() {
            body[k] = match (t.parent, &t.kind) {
                (Some(p), TreeJointKind::Fixed) => body[p],
                _ => k,
            };
        }
        // Which links move with which arm joint, and whether they move at all.
        let mut moved_by = vec![[false; ARM_DOF]; tree.len()];
        for (k, t) in tree.iter().enumerate() {
            if let Some(p) = t.parent {
                moved_by[k] = moved_by[p];
            }
            if let TreeJointKind::Arm(i) = t.kind {
                moved_by[k][i] = true;
            }
        }
        let first_arm_link = arm.arm_links[0];

        let mut robot = Vec::new();
        for (k, t) in tree.iter().enumerate() {
            for s in &t.shapes {
                let (shape, fix) = parry_shape(&s.kind);
                robot.push(RobotShape {
                    name: Arc::from(t.link.as_str()),
                    link: k,
                    local: s.origin * fix,
                    shape,
                    kind: part_kind(&t.link),
                    body: body[k],
                    fixed: !moved_by[k].iter().any(|&m| m),
                    on_mount: !moved_by[k].iter().any(|&m| m) || body[k] == body[first_arm_link],
                    hull: Hull::of(&s.kind),
                });
            }
        }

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
                let hand_internal = is_hand(ra.kind) && is_hand(rb.kind);
                if !(same || adjacent || hand_internal) {
                    self_pairs.push((a as u16, b as u16));
                }
            }
        }

        // Lever arms: distance bound from joint i's axis to every point distal to it, as the sum
        // of the joint offsets along the tree path (configuration independent).
        let chain_dist = |from_link: usize, to_link: usize| -> Option<f64> {
            let mut d = 0.0;
            let mut cur = to_link;
            while cur != from_link {
                d += tree[cur].origin.translation.vector.norm();
                cur = tree[cur].parent?;
            }
            Some(d)
        };
        let tcp_link = arm.link_index("tcp").unwrap_or(tree.len() - 1);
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

        let mut entries = Vec::with_capacity(obstacles.len());
        for o in obstacles {
            o.validate("caller")?;
            if entries.iter().any(|e: &ObstacleEntry| e.name.as_ref() == o.name) {
                return Err(CollisionError::DuplicateName { origin: "caller".into(), name: o.name.clone() });
            }
            let (shape, fix) = parry_shape(&o.kind);
            let world = o.pose * fix;
            let pose = pose_to_parry(&world);
            let hull = Hull::of(&o.kind);
            let (aabb, hull_a, hull_b) = hull.place(&world, 0.0);
            entries.push(ObstacleEntry {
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
            });
        }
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

    /// The [`Carried`] for obstacle `object` held at the tcp pose `tcp` (the pose at the grasp):
    /// `tcp_from_object = tcp⁻¹ · T_base_object`.
    pub fn carry(&self, object: ObstacleId, tcp: &Pose) -> Carried {
        Carried { object, tcp_from_object: tcp.inverse() * self.obstacles[object.0].world }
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
        let ball = Ball::new(1e-4);
        let pp = parry3d::math::Pose::from_translation(super::convert::vec_to_parry(p));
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
            let extra = c.tcp_from_object.translation.vector.norm() + o.radius;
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

    /// Checks one configuration; `None` when free, else the first colliding pair found.
    ///
    /// Per pair: an AABB or enclosing-capsule test rejects pairs farther apart than the margin;
    /// a capsule against a capsule, box or cylinder is then measured exactly (closed form or a
    /// convex 1-D search); every other pair goes to parry's `closest_points`.
    pub fn check(&self, q: &JointVector, cfg: &CheckConfig) -> Option<Collision> {
        SCRATCH.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => self.check_in(q, cfg, &mut s),
            Err(_) => self.check_in(q, cfg, &mut Scratch::default()),
        })
    }

    fn check_in(&self, q: &JointVector, cfg: &CheckConfig, s: &mut Scratch) -> Option<Collision> {
        use super::fast::segment_distance;
        self.fk.poses(q, &cfg.hand, &mut s.poses);
        let margin = cfg.margin.max(0.0);
        let m32 = margin as f32;
        let Scratch { poses, iso, bb, seg, sph } = s;
        iso.clear();
        bb.clear();
        seg.clear();
        sph.clear();
        for r in &self.robot {
            let w = poses[r.link] * r.local;
            let (bx, a, b) = r.hull.place(&w, margin);
            bb.push(bx);
            sph.push(((a + b) * 0.5, r.hull.reach));
            seg.push((a, b));
            iso.push(w);
        }
        let carried = cfg.carried.map(|c| {
            let o = &self.obstacles[c.object.0];
            let w = poses[self.tcp_link] * c.tcp_from_object * o.local;
            (c, o, pose_to_parry(&w), o.hull.world_aabb(&w, margin))
        });
        let skip_obstacle = |j: usize| cfg.carried.is_some_and(|c| c.object.0 == j);
        let found = |d: f64| if d < margin { Some(d.max(0.0)) } else { None };

        // robot vs obstacles
        for (i, r) in self.robot.iter().enumerate() {
            if r.fixed {
                continue;
            }
            for (j, o) in self.obstacles.iter().enumerate() {
                if !bb[i].intersects(&o.aabb)
                    || skip_obstacle(j)
                    || (o.mount && r.on_mount)
                    || (r.kind == PartKind::Finger && cfg.grasp_target == Some(ObstacleId(j)))
                {
                    continue;
                }
                let (lower, exact) = pair_bound(&seg[i], &r.hull, &(o.hull_a, o.hull_b), &o.hull, &o.inverse);
                if lower >= margin {
                    continue;
                }
                let d = if exact {
                    found(lower)
                } else {
                    near(&pose_to_parry(&iso[i]), r.shape.as_ref(), &o.pose, o.shape.as_ref(), m32)
                };
                if let Some(d) = d {
                    return Some(Collision { a: r.name.clone(), b: o.name.clone(), distance: d });
                }
            }
        }
        // carried object vs obstacles and the arm
        if let Some((c, co, cp, cbb)) = &carried {
            for (j, o) in self.obstacles.iter().enumerate() {
                if j == c.object.0 || cfg.carried_support == Some(ObstacleId(j)) || !cbb.intersects(&o.aabb) {
                    continue;
                }
                if let Some(d) = near(cp, co.shape.as_ref(), &o.pose, o.shape.as_ref(), m32) {
                    return Some(Collision { a: co.name.clone(), b: o.name.clone(), distance: d });
                }
            }
            for (i, r) in self.robot.iter().enumerate() {
                // the hand's rigid body (flange, last link) holds the object: never checked
                if r.kind != PartKind::Arm || r.body == self.tcp_body || !cbb.intersects(&bb[i]) {
                    continue;
                }
                if let Some(d) = near(cp, co.shape.as_ref(), &pose_to_parry(&iso[i]), r.shape.as_ref(), m32) {
                    return Some(Collision { a: co.name.clone(), b: r.name.clone(), distance: d });
                }
            }
        }
        // self collisions
        for &(a, b) in &self.self_pairs {
            let (a, b) = (a as usize, b as usize);
            let (ra, rb) = (&self.robot[a], &self.robot[b]);
            let reach = sph[a].1 + sph[b].1 + margin;
            if (sph[a].0 - sph[b].0).norm_squared() >= reach * reach {
                continue;
            }
            let hull_lower = segment_distance(&seg[a].0, &seg[a].1, &seg[b].0, &seg[b].1) - ra.hull.r - rb.hull.r;
            if hull_lower >= margin {
                continue;
            }
            let (lower, exact) = if ra.hull.exact {
                pair_bound(&seg[a], &ra.hull, &seg[b], &rb.hull, &iso[b].inverse())
            } else {
                pair_bound(&seg[b], &rb.hull, &seg[a], &ra.hull, &iso[a].inverse())
            };
            if lower >= margin {
                continue;
            }
            let d = if exact {
                found(lower)
            } else {
                if !bb[a].intersects(&bb[b]) {
                    continue;
                }
                near(&pose_to_parry(&iso[a]), ra.shape.as_ref(), &pose_to_parry(&iso[b]), rb.shape.as_ref(), m32)
            };
            if let Some(d) = d {
                return Some(Collision { a: ra.name.clone(), b: rb.name.clone(), distance: d });
            }
        }
        None
    }

    /// Number of interior checks that [`Self::check_motion`] makes between `q0` and `q1`.
    pub fn motion_steps(&self, q0: &JointVector, q1: &JointVector, cfg: &CheckConfig) -> usize {
        let res = cfg.margin.max(MIN_RESOLUTION);
        let bound = self.motion_bound(q0, q1, cfg.carried.as_ref());
        if !bound.is_finite() {
            return usize::MAX;
        }
        (bound / res).ceil().max(1.0) as usize
    }

    /// Checks the straight joint-space motion from `q0` (assumed already checked) to `q1`,
    /// `q1` included, at steps that move no point of the robot more than the resolution
    /// `max(margin, 2 mm)`; so every configuration in between keeps at least half the margin
    /// clear of everything checked.
    pub fn check_motion(&self, q0: &JointVector, q1: &JointVector, cfg: &CheckConfig) -> Option<Collision> {
        let n = self.motion_steps(q0, q1, cfg);
        if n == usize::MAX {
            return Some(Collision { a: Arc::from("robot"), b: Arc::from("non-finite motion"), distance: 0.0 });
        }
        // the far end first: most rejected motions fail there
        if let Some(c) = self.check(q1, cfg) {
            return Some(c);
        }
        let d = q1 - q0;
        // bisection order finds collisions in the middle early
        let mut order: Vec<usize> = Vec::with_capacity(n);
        let mut stride = n.next_power_of_two();
        while stride >= 1 {
            let mut k = stride;
            while k < n {
                if (k / stride) % 2 == 1 {
                    order.push(k);
                }
                k += stride;
            }
            if stride == 1 {
                break;
            }
            stride /= 2;
        }
        for k in order {
            let q = q0 + d * (k as f64 / n as f64);
            if let Some(c) = self.check(&q, cfg) {
                return Some(c);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn boxes_intersect_when_they_overlap_or_touch_on_every_axis() {
        let b = |lo: [f64; 3], hi: [f64; 3]| Box3 { lo: Vec3::from(lo), hi: Vec3::from(hi) };
        let unit = b([0.0; 3], [1.0; 3]);
        assert!(unit.intersects(&b([0.5; 3], [2.0; 3])));
        assert!(unit.intersects(&b([0.2; 3], [0.3; 3])), "one inside the other");
        assert!(unit.intersects(&b([1.0, 0.0, 0.0], [2.0, 1.0, 1.0])), "touching faces");
        for k in 0..3 {
            // apart along one axis only, on either side
            let mut lo = [0.0; 3];
            let mut hi = [1.0; 3];
            lo[k] = 1.0 + 1e-9;
            hi[k] = 2.0;
            assert!(!unit.intersects(&b(lo, hi)) && !b(lo, hi).intersects(&unit), "axis {k}");
            lo[k] = -2.0;
            hi[k] = -1e-9;
            assert!(!unit.intersects(&b(lo, hi)) && !b(lo, hi).intersects(&unit), "axis {k}");
        }
    }

    #[test]
    fn closed_form_boxes_are_parrys_boxes() {
        use parry3d::bounding_volume::BoundingVolume;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let kinds = [
            ShapeKind::Box { half: [0.08, 0.03, 0.1] },
            ShapeKind::Cylinder { radius: 0.0375, half_length: 0.115 },
            ShapeKind::Capsule { radius: 0.05, half_length: 0.2 },
            ShapeKind::Sphere { radius: 0.07 },
        ];
        for kind in &kinds {
            let (shape, fix) = parry_shape(kind);
            let hull = Hull::of(kind);
            for _ in 0..500 {
                let pose = Pose::from_parts(
                    nalgebra::Translation3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(0.0..1.5),
                    ),
                    nalgebra::UnitQuaternion::from_euler_angles(
                        rng.random_range(-3.2..3.2),
                        rng.random_range(-1.6..1.6),
                        rng.random_range(-3.2..3.2),
                    ),
                );
                let w = pose * fix;
                let margin = 0.01;
                let mine = hull.world_aabb(&w, margin);
                let theirs = shape.compute_aabb(&pose_to_parry(&w)).loosened(margin as f32);
                let (lo, hi) = (vec_from_parry(theirs.mins), vec_from_parry(theirs.maxs));
                for k in 0..3 {
                    assert!((mine.lo[k] - lo[k]).abs() < 2e-6, "{kind:?} {k}: {mine:?} vs {theirs:?}");
                    assert!((mine.hi[k] - hi[k]).abs() < 2e-6, "{kind:?} {k}: {mine:?} vs {theirs:?}");
                }
            }
        }
    }

    fn arm() -> ArmModel {
        ArmModel::from_urdf_file(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/powercube_lwa3_bh8.urdf"))
            .expect("urdf")
    }

    fn workcell() -> Vec<Obstacle> {
        super::super::load_workcell(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(super::super::DEFAULT_WORKCELL))
            .expect("workcell")
    }

    #[test]
    fn zero_pose_is_free_and_names_come_back() {
        let a = arm();
        let w = CollisionWorld::new(&a, &workcell()).expect("world");
        let cfg = CheckConfig::new(HandConfig::open());
        assert_eq!(w.check(&JointVector::zeros(), &cfg), None);
        // shoulder pitched down hard: the upper arm and hand go into the table or floor
        let q = JointVector::from_column_slice(&[0.0, -1.9, 0.0, -1.5, 0.0, 0.0, 0.0]);
        let c = w.check(&q, &cfg).expect("collides");
        assert!(!c.a.is_empty() && !c.b.is_empty());
    }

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
    fn margin_is_a_distance_threshold() {
        let a = arm();
        // a sphere obstacle beside the tcp at the zero pose, 2 cm from the palm's side
        let tcp = crate::kinematics::fk(&a, &JointVector::zeros()).translation.vector;
        let r = 0.02;
        let x = 0.045 + 0.02 + r; // palm radius + gap + sphere radius
        let ball = |x: f64| Obstacle {
            name: "ball".into(),
            pose: Pose::translation(x, 0.0, tcp.z - 0.06),
            kind: ShapeKind::Sphere { radius: r },
            mount: false,
        };
        let w = CollisionWorld::new(&a, &[ball(x)]).expect("world");
        let q = JointVector::zeros();
        let cfg = CheckConfig::new(HandConfig::open());
        assert_eq!(w.check(&q, &cfg.with_margin(0.012)), None); // arm_3 and arm_5 are 0.015 apart at q = 0
        let c = w.check(&q, &cfg.with_margin(0.025)).expect("within 2.5 cm");
        assert_eq!(c.b.as_ref(), "ball");
        assert!((c.distance - 0.02).abs() < 1e-4, "{}", c.distance);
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
        cfg.carried = Some(Carried { object: id, tcp_from_object: Pose::translation(0.0, 0.0, 0.05) });
        assert_eq!(w.check(&q, &cfg), None);
        cfg.carried = Some(Carried { object: id, tcp_from_object: Pose::translation(0.0, 0.0, -0.7) });
        let c = w.check(&q, &cfg).expect("carried object in the arm");
        assert_eq!(c.a.as_ref(), "obj");
    }

    /// Every pair by parry's `distance`, no prefilter and no closed forms: the reference for the
    /// fast paths of `check`.
    fn reference_min_distance(w: &CollisionWorld, q: &JointVector, hand: &HandConfig) -> f64 {
        let poses = w.arm.link_poses(q, hand);
        let wp: Vec<_> = w.robot.iter().map(|r| pose_to_parry(&(poses[r.link] * r.local))).collect();
        let mut best = f64::INFINITY;
        for (i, r) in w.robot.iter().enumerate() {
            if r.fixed {
                continue;
            }
            for o in &w.obstacles {
                if o.mount && r.on_mount {
                    continue;
                }
                let d = parry3d::query::distance(&wp[i], r.shape.as_ref(), &o.pose, o.shape.as_ref()).expect("convex");
                best = best.min(d.distance as f64);
            }
        }
        for &(a, b) in &w.self_pairs {
            let (ra, rb) = (&w.robot[a as usize], &w.robot[b as usize]);
            let d = parry3d::query::distance(&wp[a as usize], ra.shape.as_ref(), &wp[b as usize], rb.shape.as_ref())
                .expect("convex");
            best = best.min(d.distance as f64);
        }
        best
    }

    #[test]
    fn fast_check_agrees_with_parry_on_every_pair() {
        use rand::{Rng, SeedableRng};
        let a = arm();
        let mut obs = workcell();
        obs.push(Obstacle::upright_cylinder("can", -0.6, -0.2, 0.53, 0.0375, 0.23));
        obs.push(Obstacle::upright_box("box", -0.7, 0.05, 0.53, [0.16, 0.06, 0.2], 0.6));
        let w = CollisionWorld::new(&a, &obs).expect("world");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let hand = HandConfig::open();
        let (mut free, mut hit) = (0, 0);
        for _ in 0..1500 {
            let q = JointVector::from_fn(|i, _| rng.random_range(a.joints[i].lower..a.joints[i].upper));
            let d = reference_min_distance(&w, &q, &hand);
            for margin in [0.0, 0.01, 0.03] {
                let c = w.check(&q, &CheckConfig::new(hand).with_margin(margin));
                // parry's f32 GJK overestimates distances to curved shapes by up to ~1-2 mm (a
                // ball 41.5 mm off a cylinder's cap comes out 42.5 mm against a capsule), while
                // `check` measures capsule pairs exactly: compare outside a 3 mm band
                let band = 0.003;
                if d < margin - band {
                    assert!(c.is_some(), "reference distance {d} < margin {margin} at {q:?}");
                    hit += 1;
                } else if d > margin + band {
                    assert!(c.is_none(), "reference distance {d} >= margin {margin} but {c:?} at {q:?}");
                    free += 1;
                }
            }
        }
        assert!(free > 300 && hit > 300, "free {free} hit {hit}");
    }

    #[test]
    fn motion_check_catches_a_thin_obstacle_between_free_ends() {
        let a = arm();
        // a thin wall the tcp sweeps through when joint 1 turns by 1 rad at a bent pose
        let q0 = JointVector::from_column_slice(&[0.0, 0.9, 0.0, 0.9, 0.0, 0.5, 0.0]);
        let mut q1 = q0;
        q1[0] = 1.0;
        let pm = crate::kinematics::fk(&a, &(q0 + (q1 - q0) * 0.5)).translation.vector;
        let dir = pm.xy().normalize();
        let wall = Obstacle {
            name: "wall".into(),
            pose: Pose::from_parts(
                nalgebra::Translation3::new(pm.x, pm.y, pm.z),
                nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, dir.y.atan2(dir.x)),
            ),
            kind: ShapeKind::Box { half: [0.05, 0.002, 0.05] },
            mount: false,
        };
        let w = CollisionWorld::new(&a, &[wall]).expect("world");
        let cfg = CheckConfig::new(HandConfig::open());
        assert_eq!(w.check(&q0, &cfg), None);
        assert_eq!(w.check(&q1, &cfg), None);
        assert!(w.check_motion(&q0, &q1, &cfg).is_some());
    }
}
