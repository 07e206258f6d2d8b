//! A foreground region as a conservative solid, for the planner's world: whatever it is (an
//! object not yet stable, one the arm hides in part, a person's hand), its visible points'
//! footprint on the table (an oriented rectangle about their principal axes) extruded from the
//! table up to the highest of them. A box or cylinder standing on the table lies inside the
//! extrusion of its own top, so every point the camera sees of it is inside that footprint.

use super::background::TablePlane;
use super::geometry::PixelGeometry;
use super::segment::Blob;
use crate::camera::DepthImage;
use serde::Serialize;

/// Share of a region's points left out at each end of each axis (and at the top of the
/// heights): single noisy pixels at depth edges do not stretch the solid.
const TRIM: f64 = 0.01;
/// Fewest valid points a footprint is made of.
const MIN_POINTS: usize = 8;

/// An upright rectangular solid standing on the table. Base frame, m and rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Footprint {
    /// Centre of the rectangle on the table plane, base frame.
    pub centre: [f64; 3],
    /// Half length (along `yaw`) and half width.
    pub half: [f64; 2],
    /// Yaw of the long axis about base z.
    pub yaw: f64,
    /// Height of the highest point above the table.
    pub height: f64,
}

impl Footprint {
    /// The footprint of the points of `blob` in `frame`; `None` with fewer than
    /// [`MIN_POINTS`] valid points.
    pub fn of(blob: &Blob, frame: &DepthImage, geom: &PixelGeometry, table: &TablePlane) -> Option<Self> {
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(blob.pixels.len());
        let mut heights: Vec<f64> = Vec::with_capacity(blob.pixels.len());
        for &k in &blob.pixels {
            let k = k as usize;
            let z = f64::from(frame.data.get(k).copied().unwrap_or(0.0));
            if !(z > 0.0 && z.is_finite()) {
                continue;
            }
            pts.push(geom.point_2d(k, z));
            heights.push(geom.height(k, z));
        }
        Self::of_points(&pts, &mut heights, table)
    }

    /// The footprint of in-plane points `pts` (table coordinates) at `heights` above `table`.
    pub fn of_points(pts: &[[f64; 2]], heights: &mut [f64], table: &TablePlane) -> Option<Self> {
        if pts.len() < MIN_POINTS || heights.len() != pts.len() {
            return None;
        }
        let n = pts.len() as f64;
        let (mx, my) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
        let (mx, my) = (mx / n, my / n);
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in pts {
            let (dx, dy) = (p[0] - mx, p[1] - my);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        // the principal axis of the points' spread (in table coordinates)
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let (c, s) = (angle.cos(), angle.sin());
        let mut along: Vec<f64> = pts.iter().map(|p| c * (p[0] - mx) + s * (p[1] - my)).collect();
        let mut across: Vec<f64> = pts.iter().map(|p| -s * (p[0] - mx) + c * (p[1] - my)).collect();
        let (a0, a1) = trimmed_range(&mut along);
        let (b0, b1) = trimmed_range(&mut across);
        heights.sort_by(f64::total_cmp);
        let top = heights[((heights.len() - 1) as f64 * (1.0 - TRIM)).round() as usize];
        let (ca, cb) = ((a0 + a1) / 2.0, (b0 + b1) / 2.0);
        let q = nalgebra::Vector2::new(mx + c * ca - s * cb, my + s * ca + c * cb);
        let centre = table.from_2d(&q, 0.0);
        // the long axis's direction in the base frame
        let dir = table.e1 * c + table.e2 * s;
        let (half_a, half_b) = ((a1 - a0) / 2.0, (b1 - b0) / 2.0);
        let (half, yaw) = if half_a >= half_b {
            ([half_a, half_b], dir.y.atan2(dir.x))
        } else {
            ([half_b, half_a], dir.y.atan2(dir.x) + std::f64::consts::FRAC_PI_2)
        };
        Some(Self { centre: [centre.x, centre.y, centre.z], half, yaw, height: top.max(0.0) })
    }

    /// True when the base-frame point (x, y) lies in the rectangle grown by `grow` m.
    pub fn contains_xy(&self, x: f64, y: f64, grow: f64) -> bool {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        (c * dx + s * dy).abs() <= self.half[0] + grow && (-s * dx + c * dy).abs() <= self.half[1] + grow
    }

    /// The rectangle's corners and a grid over it (`k`×`k` points), base frame (x, y).
    pub fn samples(&self, k: usize) -> Vec<[f64; 2]> {
        let k = k.max(2);
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let mut out = Vec::with_capacity(k * k);
        for i in 0..k {
            for j in 0..k {
                let a = self.half[0] * (2.0 * i as f64 / (k - 1) as f64 - 1.0);
                let b = self.half[1] * (2.0 * j as f64 / (k - 1) as f64 - 1.0);
                out.push([self.centre[0] + c * a - s * b, self.centre[1] + s * a + c * b]);
            }
        }
        out
    }
}

/// The range of `v` without its [`TRIM`] share at each end (sorts `v`; not empty).
fn trimmed_range(v: &mut [f64]) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let last = (v.len() - 1) as f64;
    (v[(last * TRIM).round() as usize], v[(last * (1.0 - TRIM)).round() as usize])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    fn flat_table() -> TablePlane {
        TablePlane::from_point_normal(Vec3::new(0.0, 0.0, 0.6), Vec3::z())
    }

    #[test]
    fn the_points_of_a_turned_box_top_give_its_rectangle() {
        let table = flat_table();
        let (cx, cy, yaw, hl, hw) = (-0.6, 0.1, 0.5f64, 0.08, 0.03);
        let (mut pts, mut hs) = (vec![], vec![]);
        for i in 0..=40 {
            for j in 0..=15 {
                let a = -hl + 2.0 * hl * i as f64 / 40.0;
                let b = -hw + 2.0 * hw * j as f64 / 15.0;
                let (x, y) = (cx + yaw.cos() * a - yaw.sin() * b, cy + yaw.sin() * a + yaw.cos() * b);
                let q = table.to_2d(&Vec3::new(x, y, 0.6));
                pts.push([q.x, q.y]);
                hs.push(0.2);
            }
        }
        let f = Footprint::of_points(&pts, &mut hs, &table).expect("footprint");
        assert!((f.centre[0] - cx).abs() < 1e-3 && (f.centre[1] - cy).abs() < 1e-3, "{f:?}");
        assert!((f.centre[2] - 0.6).abs() < 1e-9);
        // the trimmed ends take at most a grid step off each side
        assert!(f.half[0] > hl - 0.005 && f.half[0] <= hl + 1e-9, "{f:?}");
        assert!(f.half[1] > hw - 0.005 && f.half[1] <= hw + 1e-9, "{f:?}");
        let dyaw = (f.yaw - yaw).rem_euclid(std::f64::consts::PI);
        assert!(dyaw < 1e-6 || (std::f64::consts::PI - dyaw) < 1e-6, "yaw {}", f.yaw);
        assert!((f.height - 0.2).abs() < 1e-12);
        assert!(f.contains_xy(cx, cy, 0.0) && !f.contains_xy(cx + 0.2, cy, 0.01));
    }

    #[test]
    fn one_stray_point_does_not_stretch_it_and_too_few_give_none() {
        let table = flat_table();
        let mut pts: Vec<[f64; 2]> = (0..200).map(|i| [0.001 * (i % 20) as f64, 0.001 * (i / 20) as f64]).collect();
        let mut hs = vec![0.1; 200];
        pts[7] = [0.5, 0.5];
        hs[7] = 0.9;
        let f = Footprint::of_points(&pts, &mut hs, &table).expect("footprint");
        assert!(f.half[0] < 0.02 && f.height < 0.11, "{f:?}");
        assert!(Footprint::of_points(&pts[..5], &mut hs[..5], &table).is_none());
    }
}
