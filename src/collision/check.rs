//! The checks: a configuration is free when every checked pair is at least the margin apart
//! (`d(A, B) ≥ margin`, metres); a motion is checked at configurations `q0 + (k/n)·Δq` with
//! `n = ⌈Σ_i |Δq_i| r_i / max(margin, 2 mm)⌉`, the far end first, then in bisection order.

use super::convert::{near, pose_to_parry};
use super::fast::segment_distance;
use super::hull::{Box3, pair_bound};
use super::obstacle::{ObstacleId, PartKind};
use super::{Carried, CollisionWorld};
use crate::kinematics::HandConfig;
use crate::math::{JointVector, Pose, Vec3};
use std::sync::Arc;

/// Default safety margin, metres.
pub const DEFAULT_MARGIN: f64 = 0.01;
/// Smallest edge-check resolution, metres (used when the margin is below it, e.g. 0).
const MIN_RESOLUTION: f64 = 0.002;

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
    /// The carried object's margin from the obstacles when larger than `margin`, m: room for
    /// the object having turned in the fingers since the grasp (it is modelled as it was held).
    pub carried_margin: Option<f64>,
}

impl CheckConfig {
    /// Hand `hand`, the default margin, nothing grasped or carried.
    pub fn new(hand: HandConfig) -> Self {
        Self {
            hand,
            margin: DEFAULT_MARGIN,
            grasp_target: None,
            carried: None,
            carried_support: None,
            carried_margin: None,
        }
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

/// Per-thread buffers of a check (no allocation per configuration).
#[derive(Default)]
pub(super) struct Scratch {
    /// Every tree link's pose.
    pub(super) poses: Vec<Pose>,
    /// Every robot shape's (parry-frame) pose.
    pub(super) iso: Vec<Pose>,
    /// Every robot shape's box, grown by the margin.
    pub(super) bb: Vec<Box3>,
    /// Every robot shape's hull segment.
    seg: Vec<(Vec3, Vec3)>,
    /// Every robot shape's bounding ball: centre and radius.
    sph: Vec<(Vec3, f64)>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

impl CollisionWorld {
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

    /// The check in the order: robot vs obstacles, the carried object, self collisions.
    fn check_in(&self, q: &JointVector, cfg: &CheckConfig, s: &mut Scratch) -> Option<Collision> {
        let margin = cfg.margin.max(0.0);
        self.place_robot(q, &cfg.hand, margin, s);
        let s = &*s;
        self.robot_vs_obstacles(cfg, margin, s)
            .or_else(|| self.carried_collision(cfg, margin, s))
            .or_else(|| self.self_collision(margin, s))
    }

    /// Poses every robot shape at `q` into the scratch: its pose, box, hull segment and ball.
    #[inline]
    fn place_robot(&self, q: &JointVector, hand: &HandConfig, margin: f64, s: &mut Scratch) {
        self.fk.poses(q, hand, &mut s.poses);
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
    }

    /// The first moving robot shape closer than the margin to an obstacle (the carried object
    /// skipped, the mount skipped by the parts on it, the grasp target by the fingers).
    #[inline]
    fn robot_vs_obstacles(&self, cfg: &CheckConfig, margin: f64, s: &Scratch) -> Option<Collision> {
        let m32 = margin as f32;
        let Scratch { iso, bb, seg, .. } = s;
        let skip_obstacle = |j: usize| cfg.carried.is_some_and(|c| c.object.0 == j);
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
                    within_margin(lower, margin)
                } else {
                    near(&pose_to_parry(&iso[i]), r.shape.as_ref(), &o.pose, o.shape.as_ref(), m32)
                };
                if let Some(d) = d {
                    return Some(Collision { a: r.name.clone(), b: o.name.clone(), distance: d });
                }
            }
        }
        None
    }

    /// The first checked self pair closer than the margin: bounding balls, then hulls, then
    /// the exact or parry distance.
    #[inline]
    fn self_collision(&self, margin: f64, s: &Scratch) -> Option<Collision> {
        let m32 = margin as f32;
        let Scratch { iso, bb, seg, sph, .. } = s;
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
                within_margin(lower, margin)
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
        self.check_motion_by(q0, q1, &[cfg], |_| cfg)
    }

    /// [`Self::check_motion`] with each configuration checked by the check `pick` gives it
    /// (say, by where its tcp is), at steps fine enough for every check in `steps`.
    pub fn check_motion_by<'c>(
        &self,
        q0: &JointVector,
        q1: &JointVector,
        steps: &[&CheckConfig],
        pick: impl Fn(&JointVector) -> &'c CheckConfig,
    ) -> Option<Collision> {
        let n = steps.iter().map(|c| self.motion_steps(q0, q1, c)).max().unwrap_or(1);
        if n == usize::MAX {
            return Some(Collision { a: Arc::from("robot"), b: Arc::from("non-finite motion"), distance: 0.0 });
        }
        // the far end first: most rejected motions fail there
        if let Some(c) = self.check(q1, pick(q1)) {
            return Some(c);
        }
        let d = q1 - q0;
        for k in bisection_order(n) {
            let q = q0 + d * (k as f64 / n as f64);
            if let Some(c) = self.check(&q, pick(&q)) {
                return Some(c);
            }
        }
        None
    }
}

/// `Some(max(d, 0))` when `d` is below the margin: a collision at that distance.
#[inline]
pub(super) fn within_margin(d: f64, margin: f64) -> Option<f64> {
    if d < margin { Some(d.max(0.0)) } else { None }
}

/// The interior steps 1..n in bisection order (coarsest stride first), which finds collisions
/// in the middle of a motion early.
fn bisection_order(n: usize) -> Vec<usize> {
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
    order
}

#[cfg(test)]
mod tests {
    use super::super::Obstacle;
    use super::super::testing::{arm, workcell};
    use super::*;
    use crate::kinematics::ShapeKind;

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
