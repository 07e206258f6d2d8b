//! Joint paths: lengths (joint `Σ|Δq|` in rad, tcp `Σ|Δp|` in m), shortcut smoothing in joint
//! space with a collision re-check of every shortcut, and the dense re-check of a finished path
//! (straight joint-space segments between waypoints, as the controller executes them); and
//! the shortest tcp path a carry off a table can have ([`carry_lower_bound`]).

use crate::collision::{CheckConfig, Collision, CollisionWorld};
use crate::kinematics::{ArmModel, fk};
use crate::math::{ARM_DOF, JointVector, Vec3};

/// Joint-space length `Σ_k |q_{k+1} − q_k|` (Euclidean), rad.
pub fn joint_path_length(path: &[JointVector]) -> f64 {
    path.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Length of the tcp's curve along the straight joint segments, sampled every `resolution`
/// rad of the largest joint change, m.
pub fn tcp_path_length(arm: &ArmModel, path: &[JointVector], resolution: f64) -> f64 {
    let mut len = 0.0;
    let Some(first) = path.first() else { return 0.0 };
    let mut prev = fk(arm, first).translation.vector;
    for w in path.windows(2) {
        let d = w[1] - w[0];
        let n = (d.amax() / resolution.max(1e-6)).ceil().max(1.0) as usize;
        for k in 1..=n {
            let p = fk(arm, &(w[0] + d * (k as f64 / n as f64))).translation.vector;
            len += (p - prev).norm();
            prev = p;
        }
    }
    len
}

/// Configuration at arc length `s` (rad) along `path`, and the index of its segment.
fn at(path: &[JointVector], cum: &[f64], s: f64) -> (usize, JointVector) {
    let k = cum.partition_point(|&c| c <= s).saturating_sub(1).min(path.len() - 2);
    let l = cum[k + 1] - cum[k];
    let t = if l > 0.0 { ((s - cum[k]) / l).clamp(0.0, 1.0) } else { 0.0 };
    (k, path[k] + (path[k + 1] - path[k]) * t)
}

/// Shortcut smoothing with an additive segment cost `cost(a, b)` (e.g. [`tcp_cost`]): first a
/// greedy pass (from each waypoint jump to the farthest one a free straight edge reaches
/// without raising the cost), then `iterations` random shortcuts between two random points
/// along the path, each kept only when it lowers the cost and `motion_free` accepts the new
/// edge; no new attempt starts after `deadline`. Endpoints are kept.
pub fn shortcut<R: rand::Rng>(
    path: &[JointVector],
    iterations: usize,
    deadline: Option<std::time::Instant>,
    mut motion_free: impl FnMut(&JointVector, &JointVector) -> bool,
    cost: impl Fn(&JointVector, &JointVector) -> f64,
    rng: &mut R,
) -> Vec<JointVector> {
    let late = || deadline.is_some_and(|d| std::time::Instant::now() >= d);
    if path.len() <= 2 {
        return path.to_vec();
    }
    // greedy pass
    let mut seg_cost: Vec<f64> = path.windows(2).map(|w| cost(&w[0], &w[1])).collect();
    let mut out = vec![path[0]];
    let mut i = 0;
    while i < path.len() - 1 {
        let mut j = path.len() - 1;
        while j > i + 1 {
            let old: f64 = seg_cost[i..j].iter().sum();
            if !late() && cost(&path[i], &path[j]) <= old + 1e-9 && motion_free(&path[i], &path[j]) {
                break;
            }
            j -= 1;
        }
        out.push(path[j]);
        i = j;
    }
    let mut p = out;
    seg_cost = p.windows(2).map(|w| cost(&w[0], &w[1])).collect();
    // random partial shortcuts
    for _ in 0..iterations {
        if p.len() <= 2 || late() {
            break;
        }
        let mut cum = Vec::with_capacity(p.len());
        cum.push(0.0);
        for w in p.windows(2) {
            cum.push(cum[cum.len() - 1] + (w[1] - w[0]).norm());
        }
        let total = cum[cum.len() - 1];
        if total <= 0.0 {
            break;
        }
        let mut s1 = rng.random::<f64>() * total;
        let mut s2 = rng.random::<f64>() * total;
        if s1 > s2 {
            std::mem::swap(&mut s1, &mut s2);
        }
        let (k1, a) = at(&p, &cum, s1);
        let (k2, b) = at(&p, &cum, s2);
        if k1 == k2 {
            continue;
        }
        let old = cost(&a, &p[k1 + 1]) + seg_cost[k1 + 1..k2].iter().sum::<f64>() + cost(&p[k2], &b);
        if cost(&a, &b) >= old - 1e-9 {
            continue;
        }
        if motion_free(&a, &b) {
            let mut np = Vec::with_capacity(p.len());
            np.extend_from_slice(&p[..=k1]);
            if (a - p[k1]).norm() > 1e-9 {
                np.push(a);
            }
            if (b - p[k2 + 1]).norm() > 1e-9 {
                np.push(b);
            }
            np.extend_from_slice(&p[k2 + 1..]);
            p = np;
            seg_cost = p.windows(2).map(|w| cost(&w[0], &w[1])).collect();
        }
    }
    p
}

/// Cost of a straight joint segment for smoothing: its tcp path length (m, sampled every
/// 0.02 rad of the largest joint change) plus `joint_weight` (m/rad) times its joint length,
/// so that shortcuts shorten the end-effector path and never trade it for large joint swings.
pub fn tcp_cost(arm: &ArmModel, a: &JointVector, b: &JointVector, joint_weight: f64) -> f64 {
    tcp_path_length(arm, &[*a, *b], 0.02) + joint_weight * (b - a).norm()
}

/// Removes consecutive duplicates (closer than `tol` rad).
pub fn dedup(path: &[JointVector], tol: f64) -> Vec<JointVector> {
    let mut out: Vec<JointVector> = Vec::with_capacity(path.len());
    for q in path {
        if out.last().is_none_or(|l| (q - l).norm() > tol) {
            out.push(*q);
        }
    }
    if out.len() == 1 && path.len() > 1 {
        out.push(path[path.len() - 1]);
    }
    out
}

/// Dense re-check of the straight joint segments of `path` with `cfg`: configurations at most
/// `joint_res` rad apart in every joint and `tcp_res` m apart in tcp motion (bounded by the
/// lever arms to the tcp). Returns the first collision with its segment index.
pub fn recheck_dense(
    world: &CollisionWorld,
    path: &[JointVector],
    cfg: &CheckConfig,
    tcp_res: f64,
    joint_res: f64,
) -> Option<(usize, Collision)> {
    let arm = world.arm();
    if let Some(q) = path.first()
        && let Some(c) = world.check(q, cfg)
    {
        return Some((0, c));
    }
    let mut prev_tcp = path.first().map(|q| fk(arm, q).translation.vector);
    for (k, w) in path.windows(2).enumerate() {
        let d = w[1] - w[0];
        let mut n = (d.amax() / joint_res).ceil().max(1.0) as usize;
        // refine until consecutive tcp positions are within tcp_res
        loop {
            let mut ok = true;
            let mut last = prev_tcp.unwrap_or_default();
            let mut tcps = Vec::with_capacity(n);
            for i in 1..=n {
                let p = fk(arm, &(w[0] + d * (i as f64 / n as f64))).translation.vector;
                if (p - last).norm() > tcp_res {
                    ok = false;
                    break;
                }
                last = p;
                tcps.push(p);
            }
            if ok {
                prev_tcp = tcps.last().copied().or(prev_tcp);
                break;
            }
            n *= 2;
        }
        for i in 1..=n {
            let q = w[0] + d * (i as f64 / n as f64);
            if let Some(c) = world.check(&q, cfg) {
                return Some((k, c));
            }
        }
    }
    None
}

/// Largest joint step between consecutive waypoints, rad (a sanity figure for paths).
pub fn max_joint_step(path: &[JointVector]) -> f64 {
    path.windows(2).map(|w| (0..ARM_DOF).map(|i| (w[1][i] - w[0][i]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max)
}

/// A lower bound of the tcp path length of a carry that starts at `start`, rises `lift` m
/// straight up and then goes to `goal`, for an object grasped standing on a table whose top has
/// the footprint `[x_min, x_max, y_min, y_max]`: while the tcp is over the footprint it must stay
/// at `start.z` or higher, or the object's base would be inside the table top. m.
///
/// The path leaves the footprint through a point B of its boundary at that height or higher,
/// so it is at least `lift + min_B (|L − B| + |B − goal|)`, L the lifted start; for each B on
/// the boundary (sampled every 0.5 mm) the best height is the straight line's, raised to
/// `start.z`. Everything else (the arm, the hand's and object's widths, other obstacles, the
/// table's edge margin) is ignored, so no feasible path is shorter. A start off the footprint
/// or a goal on it gives `lift + |L − goal|`.
pub fn carry_lower_bound(start: &Vec3, lift: f64, goal: &Vec3, footprint: [f64; 4]) -> f64 {
    let [x0, x1, y0, y1] = footprint;
    let l = start + Vec3::z() * lift.max(0.0);
    let inside = |p: &Vec3| p.x > x0 && p.x < x1 && p.y > y0 && p.y < y1;
    if !inside(start) || inside(goal) {
        return lift.max(0.0) + (goal - l).norm();
    }
    let h = start.z;
    let via = |bx: f64, by: f64| {
        let dl = ((bx - l.x).powi(2) + (by - l.y).powi(2)).sqrt();
        let dg = ((bx - goal.x).powi(2) + (by - goal.y).powi(2)).sqrt();
        let z = if dl + dg > 0.0 { l.z + (goal.z - l.z) * dl / (dl + dg) } else { l.z };
        let z = z.max(h);
        (dl * dl + (z - l.z).powi(2)).sqrt() + (dg * dg + (z - goal.z).powi(2)).sqrt()
    };
    let step = 5e-4;
    let mut best = f64::INFINITY;
    for (a, b, fixed, along_x) in [(x0, x1, y0, true), (x0, x1, y1, true), (y0, y1, x0, false), (y0, y1, x1, false)] {
        let n = ((b - a) / step).ceil().max(1.0) as usize;
        for k in 0..=n {
            let u = a + (b - a) * k as f64 / n as f64;
            let d = if along_x { via(u, fixed) } else { via(fixed, u) };
            best = best.min(d);
        }
    }
    lift.max(0.0) + best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn q(x: f64, y: f64) -> JointVector {
        JointVector::from_fn(|i, _| match i {
            0 => x,
            1 => y,
            _ => 0.0,
        })
    }

    #[test]
    fn shortcut_never_lengthens_and_respects_obstacles() {
        // a zig-zag around a block at (1, 0)±0.3 in (q0, q1)
        let blocked = |p: &JointVector| (p[0] - 1.0).abs() < 0.3 && p[1].abs() < 0.3;
        let free = |a: &JointVector, b: &JointVector| (0..=100).all(|k| !blocked(&(a + (b - a) * (k as f64 / 100.0))));
        let path = vec![q(0.0, 0.0), q(0.3, 0.5), q(0.6, 0.4), q(1.0, 0.6), q(1.4, 0.4), q(1.7, 0.5), q(2.0, 0.0)];
        for w in path.windows(2) {
            assert!(free(&w[0], &w[1]));
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let s = shortcut(&path, 200, None, free, |a, b| (b - a).norm(), &mut rng);
        assert!(joint_path_length(&s) < joint_path_length(&path));
        assert_eq!(s[0], path[0]);
        assert_eq!(s[s.len() - 1], path[path.len() - 1]);
        for w in s.windows(2) {
            assert!(free(&w[0], &w[1]));
        }
        // and the straight line is blocked, so it must still go around
        assert!(s.len() >= 3);
    }

    #[test]
    fn dedup_drops_repeats_but_keeps_the_ends() {
        let p = vec![q(0.0, 0.0), q(0.0, 0.0), q(1.0, 0.0), q(1.0, 1e-12)];
        let d = dedup(&p, 1e-9);
        assert_eq!(d.len(), 2);
        let same = vec![q(0.0, 0.0), q(0.0, 0.0)];
        assert_eq!(dedup(&same, 1e-9).len(), 2);
    }

    #[test]
    fn the_carry_bound_is_the_straight_line_when_it_clears_the_table_and_bends_over_the_edge_when_not() {
        let table = [-1.0, 0.0, -0.5, 0.5];
        // a goal beside the table and higher than the grasp: the straight line from the lift
        let s = Vec3::new(-0.5, 0.0, 0.6);
        let g = Vec3::new(-0.5, 1.0, 0.8);
        let b = carry_lower_bound(&s, 0.1, &g, table);
        assert!((b - (0.1 + (g - Vec3::new(-0.5, 0.0, 0.7)).norm())).abs() < 1e-6, "{b}");
        // a goal below the table top: over the edge at y = 0.5, z = 0.6, then down
        let g = Vec3::new(-0.5, 1.0, 0.2);
        let b = carry_lower_bound(&s, 0.1, &g, table);
        let bent = 0.1 + (0.5f64.powi(2) + 0.1f64.powi(2)).sqrt() + (0.5f64.powi(2) + 0.4f64.powi(2)).sqrt();
        assert!((b - bent).abs() < 1e-6, "{b} vs {bent}");
        assert!(b > 0.1 + (g - Vec3::new(-0.5, 0.0, 0.7)).norm());
        // no lift, a start off the table: the straight line
        let s = Vec3::new(0.5, 0.0, 0.6);
        assert!((carry_lower_bound(&s, 0.0, &g, table) - (g - s).norm()).abs() < 1e-12);
    }
}
