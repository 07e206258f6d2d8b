//! Top-surface extraction (paper §2.2) and the top outline. The paper keeps the pixels whose
//! depth is within a band of the one closest to the camera; with an oblique camera the top is
//! the set of pixels whose height above the table `h = h_C + z·s_k` (m) is within a band of the
//! highest well-populated height `h_top` (histogram peak). The top mask is the largest
//! 4-connected set of such pixels, holes filled.
//!
//! Outline: a pixel is on the top exactly when its ray crosses the plane `h = h_top` inside the
//! outline (the camera is above the top). So every top pixel next to a non-top pixel brackets
//! the outline: the midpoint of the two rays' crossings of that plane is an unbiased edge point,
//! whether the neighbour is background (a silhouette edge) or a side face (a crease). Ray
//! crossings use no measured depth, so depth noise only enters through the labels.

use super::outline::{Fit, Outline2, fit_circle, fit_rect, moments, roundness_modes};
use super::segment::{Blob, PixelGeometry, fill_holes, neighbours4};
use super::{ComponentStatus, DetectorParams, Mask};
use crate::camera::DepthImage;
use nalgebra::Vector2;

/// The fitted top of one component.
#[derive(Debug, Clone, PartialEq)]
pub struct TopFit {
    /// Outline in table-plane coordinates.
    pub outline: Outline2,
    /// Height of the top above the table, m.
    pub top_height_m: f64,
    /// Measured height noise of the top, m.
    pub sigma_m: f64,
    /// RMS residual of the edge points to the outline, m.
    pub rms_m: f64,
    /// RMS residual of the other shape's fit (circle vs rectangle), m (∞ when not fitted).
    pub alt_rms_m: f64,
    /// 4-fold out-of-roundness amplitude over the circle's radius (∞ when no circle fit).
    pub roundness: f64,
    /// Number of edge points.
    pub edge_points: usize,
    /// Number of top pixels.
    pub top_pixels: usize,
    /// An ignored pixel, or something above the top along at least 5 % of its edge, borders it.
    pub touches_ignored: bool,
}

/// Median (upper middle for even counts), O(n).
fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let n = v.len();
    Some(*v.select_nth_unstable_by(n / 2, f64::total_cmp).1)
}

/// Height of the top and its noise from the component's heights (m): the peak of a 2 mm
/// histogram below the 98th percentile, its median, and σ from the deviations above it (side
/// faces only ever lie below the top).
pub fn top_height(heights: &[f64]) -> Option<(f64, f64)> {
    let mut s: Vec<f64> = heights.iter().copied().filter(|h| h.is_finite()).collect();
    if s.len() < 3 {
        return None;
    }
    let i98 = ((s.len() - 1) as f64 * 0.98) as usize;
    let q98 = *s.select_nth_unstable_by(i98, f64::total_cmp).1;
    let (lo, bin, nb) = (q98 - 0.06, 0.002, 36usize);
    let mut hist = vec![0usize; nb];
    for h in &s {
        if *h >= lo && *h < lo + bin * nb as f64 {
            hist[((h - lo) / bin) as usize] += 1;
        }
    }
    let sm = |i: usize| 2 * hist[i] + if i > 0 { hist[i - 1] } else { 0 } + hist.get(i + 1).copied().unwrap_or(0);
    // the highest bin among the maximal ones (ties toward the top)
    let best = (0..nb).max_by_key(|&i| (sm(i), i))?;
    let h1 = lo + (best as f64 + 0.5) * bin;
    let mut near: Vec<f64> = s.iter().copied().filter(|h| (h - h1).abs() <= 0.012).collect();
    let h2 = median(&mut near)?;
    let mut up: Vec<f64> = s.iter().filter(|h| **h > h2 && **h - h2 <= 0.03).map(|h| h - h2).collect();
    let sigma = median(&mut up).map(|m| 1.4826 * m).unwrap_or(0.0).clamp(3e-4, 0.01);
    Some((h2, sigma))
}

/// Median of 9 finite values by Paeth's 19-exchange network.
#[inline]
fn med9(p: &mut [f64; 9]) -> f64 {
    #[inline]
    fn s(p: &mut [f64; 9], a: usize, b: usize) {
        if p[a] > p[b] {
            p.swap(a, b);
        }
    }
    for (a, b) in [
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 1),
        (3, 4),
        (6, 7),
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 3),
        (5, 8),
        (4, 7),
        (3, 6),
        (1, 4),
        (2, 5),
        (4, 7),
        (4, 2),
        (6, 4),
        (4, 2),
    ] {
        s(p, a, b);
    }
    p[4]
}

/// 3×3 median of the finite values where `want` (NaN elsewhere and where the pixel is NaN;
/// needs 5 finite values in the window, else the pixel's own value).
fn median3x3(src: &[f64], w: usize, h: usize, want: impl Fn(usize) -> bool) -> Vec<f64> {
    let mut out = vec![f64::NAN; w * h];
    let mut buf = [0.0f64; 9];
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            if !src[i].is_finite() || !want(i) {
                continue;
            }
            let mut n = 0;
            for y in v.saturating_sub(1)..=(v + 1).min(h - 1) {
                for x in u.saturating_sub(1)..=(u + 1).min(w - 1) {
                    let z = src[y * w + x];
                    if z.is_finite() {
                        buf[n] = z;
                        n += 1;
                    }
                }
            }
            out[i] = if n == 9 {
                med9(&mut buf)
            } else if n >= 5 {
                *buf[..n].select_nth_unstable_by(n / 2, f64::total_cmp).1
            } else {
                src[i]
            };
        }
    }
    out
}

/// Extracts the top of component `blob` and fits its outline.
pub fn fit_component(
    frame: &DepthImage,
    ignore: Option<&Mask>,
    blob: &Blob,
    geom: &PixelGeometry,
    p: &DetectorParams,
    top_dbg: Option<&mut Vec<bool>>,
) -> Result<TopFit, ComponentStatus> {
    let (w, h) = (geom.width, geom.height);
    let heights: Vec<f64> =
        blob.pixels.iter().map(|&k| geom.height(k as usize, frame.data[k as usize] as f64)).collect();
    let (mut h_top, sigma) = top_height(&heights).ok_or(ComponentStatus::NoOutline)?;
    if !(h_top >= p.min_top_height_m && h_top <= p.max_top_height_m) {
        return Err(ComponentStatus::Height);
    }
    let ignored = |k: usize| ignore.is_some_and(|m| m.data[k]);
    let band_lo = p.top_band_min_m.max(p.top_band_sigmas * sigma);
    let band_hi = p.top_band_min_m.max(p.top_above_sigmas * sigma);
    // local grid: the component's box grown by 2 px
    let u0 = blob.bbox.u_min.saturating_sub(2);
    let v0 = blob.bbox.v_min.saturating_sub(2);
    let u1 = (blob.bbox.u_max + 2).min(w - 1);
    let v1 = (blob.bbox.v_max + 2).min(h - 1);
    let (gw, gh) = (u1 - u0 + 1, v1 - v0 + 1);
    let gk = |i: usize| (v0 + i / gw) * w + u0 + i % gw;
    // a pixel the detector does not read (outside its read spans) counts as invalid
    let height_at = |k: usize| {
        let z = frame.data[k];
        (geom.readable(k) && z.is_finite() && z > 0.0).then(|| geom.height(k, z as f64))
    };
    // heights on the grid (NaN = invalid or ignored); under noise, a 3×3 median (edges stay in
    // place, isolated flips and a pixel of lateral jitter vanish)
    let raw: Vec<f64> =
        (0..gw * gh).map(|i| if ignored(gk(i)) { f64::NAN } else { height_at(gk(i)).unwrap_or(f64::NAN) }).collect();
    let hgrid = if sigma > p.top_smooth_above_m {
        // a median can only fall in the band where some value of its window does
        let (lo, hi) = (h_top - band_lo - 3.0 * sigma - 0.002, h_top + band_hi + 3.0 * sigma + 0.002);
        let near: Vec<bool> = raw.iter().map(|x| *x >= lo && *x <= hi).collect();
        let dil = |i: usize| {
            let (u, v) = (i % gw, i / gw);
            (v.saturating_sub(1)..=(v + 1).min(gh - 1))
                .any(|y| (u.saturating_sub(1)..=(u + 1).min(gw - 1)).any(|x| near[y * gw + x]))
        };
        median3x3(&raw, gw, gh, dil)
    } else {
        raw
    };
    let mut top = vec![false; gw * gh];
    let mut stack = Vec::new();
    for pass in 0..2 {
        let lab: Vec<bool> = hgrid.iter().map(|&hh| hh >= h_top - band_lo && hh <= h_top + band_hi).collect();
        // largest 4-connected labelled set
        let mut seen = vec![false; gw * gh];
        let mut best: Vec<usize> = Vec::new();
        for s in 0..gw * gh {
            if !lab[s] || seen[s] {
                continue;
            }
            let mut comp = Vec::new();
            seen[s] = true;
            stack.push(s);
            while let Some(i) = stack.pop() {
                comp.push(i);
                for j in neighbours4(i, gw, gh) {
                    if lab[j] && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
            if comp.len() > best.len() {
                best = comp;
            }
        }
        let mut m = vec![false; gw * gh];
        for i in best {
            m[i] = true;
        }
        top = fill_holes(&m, gw, gh);
        // refine the height on the interior (pixels whose 4 neighbours are top too)
        let mut inner: Vec<f64> = (0..gw * gh)
            .filter(|&i| top[i] && neighbours4(i, gw, gh).count() == 4 && neighbours4(i, gw, gh).all(|j| top[j]))
            .filter_map(|i| height_at(gk(i)))
            .collect();
        if pass == 0 && inner.len() >= 5 {
            let med = median(&mut inner).unwrap_or(h_top);
            let keep: Vec<f64> = inner.iter().copied().filter(|x| (x - med).abs() <= 3.0 * sigma.max(1e-3)).collect();
            if !keep.is_empty() {
                h_top = keep.iter().sum::<f64>() / keep.len() as f64;
            }
        }
    }
    if !(h_top >= p.min_top_height_m && h_top <= p.max_top_height_m) {
        return Err(ComponentStatus::Height);
    }
    // edge points and area samples on the plane h = h_top
    let mut edges: Vec<Vector2<f64>> = Vec::new();
    let mut area: Vec<Vector2<f64>> = Vec::new();
    let mut touches_ignored = false;
    let (mut boundary_pairs, mut above) = (0usize, 0usize);
    let mut top_pixels = 0usize;
    for i in 0..gw * gh {
        if !top[i] {
            continue;
        }
        top_pixels += 1;
        let k = gk(i);
        let Some(xp) = geom.on_plane(k, h_top) else { continue };
        area.push(Vector2::new(xp[0], xp[1]));
        let (gu, gv) = (i % gw, i / gw);
        let (u, v) = (u0 + gu, v0 + gv);
        let nbrs =
            [(u > 0).then(|| k - 1), (u + 1 < w).then(|| k + 1), (v > 0).then(|| k - w), (v + 1 < h).then(|| k + w)];
        let in_grid = [gu > 0, gu + 1 < gw, gv > 0, gv + 1 < gh];
        let gidx = [i.wrapping_sub(1), i + 1, i.wrapping_sub(gw), i + gw];
        for n in 0..4 {
            let Some(kq) = nbrs[n] else { continue };
            if in_grid[n] && top[gidx[n]] {
                continue;
            }
            boundary_pairs += 1;
            if ignored(kq) {
                touches_ignored = true;
                continue;
            }
            if height_at(kq).is_some_and(|hq| hq > h_top + band_hi) {
                above += 1;
                continue;
            }
            // a crease (the neighbour is the object's own side face, just below the rim) is
            // left to the side-face points below; silhouette edges (background or shadow) count
            let hq = height_at(kq);
            if p.use_side_faces && hq.is_some_and(|hq| hq >= 0.5 * h_top) {
                continue;
            }
            let Some(xq) = geom.on_plane(kq, h_top) else { continue };
            edges.push(Vector2::new(0.5 * (xp[0] + xq[0]), 0.5 * (xp[1] + xq[1])));
        }
    }
    // something standing above the top along its edge (a hand, another object): occluded; a
    // stray noisy pixel or two is not
    if above >= 3 && above * 20 >= boundary_pairs {
        touches_ignored = true;
    }
    // side-face points: a vertical face's points project onto the outline itself
    if p.use_side_faces {
        let gap = p.side_gap_min_m.max(3.0 * sigma).max(2.0 * band_lo);
        for &k in &blob.pixels {
            let k = k as usize;
            let (u, v) = (k % w, k / w);
            if u < u0 || v < v0 || u > u1 || v > v1 || top[(v - v0) * gw + (u - u0)] || ignored(k) {
                continue;
            }
            let z = frame.data[k] as f64;
            let hk = geom.height(k, z);
            if hk >= p.side_min_height_frac * h_top && hk <= h_top - gap {
                let q = geom.point_2d(k, z);
                edges.push(Vector2::new(q[0], q[1]));
            }
        }
    }
    if let Some(d) = top_dbg {
        for i in 0..gw * gh {
            if top[i] {
                d[gk(i)] = true;
            }
        }
    }
    if edges.len() < p.min_edge_points || area.len() < 6 {
        return Err(ComponentStatus::NoOutline);
    }
    // kind: a box when the circle leaves 4-fold corners (out of round), or when the rectangle
    // fits better and is elongated; else a cylinder (the rectangle is fitted only when it can
    // matter: out of round, or elongated second moments)
    let circle = fit_circle(&edges);
    let roundness = circle.as_ref().and_then(|c| match c.outline {
        Outline2::Circle { c: cc, r } => roundness_modes(&edges, &cc, r).map(|m| m[2] / r),
        Outline2::Rect { .. } => None,
    });
    let round = roundness.is_some_and(|x| x <= p.box_min_roundness);
    let mom = moments(&area);
    let maybe_elongated = mom.is_some_and(|(_, _, hl, hw)| hl >= 0.9 * p.box_min_aspect * hw);
    let rect = if !round || maybe_elongated || circle.is_none() {
        mom.and_then(|(m, th, hl, hw)| fit_rect(&edges, m, th, hl, hw))
    } else {
        None
    };
    let (chosen, alt_rms): (Fit, f64) = match (circle, rect) {
        (Some(c), Some(r)) => {
            let elongated = matches!(r.outline, Outline2::Rect { hl, hw, .. } if hl >= p.box_min_aspect * hw);
            if !round || (elongated && r.rms < c.rms) { (r, c.rms) } else { (c, r.rms) }
        }
        (Some(c), None) if round => (c, f64::INFINITY),
        (None, Some(r)) => (r, f64::INFINITY),
        _ => return Err(ComponentStatus::NoOutline),
    };
    Ok(TopFit {
        outline: chosen.outline,
        top_height_m: h_top,
        sigma_m: sigma,
        rms_m: chosen.rms,
        alt_rms_m: alt_rms,
        roundness: roundness.unwrap_or(f64::INFINITY),
        edge_points: edges.len(),
        top_pixels,
        touches_ignored,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_nine_network_equals_sorting() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for _ in 0..2000 {
            let mut a: [f64; 9] = std::array::from_fn(|_| rng.random_range(0..5) as f64);
            let mut b = a;
            b.sort_by(f64::total_cmp);
            assert_eq!(med9(&mut a), b[4]);
        }
    }

    #[test]
    fn top_height_is_the_top_peak_not_the_sides() {
        // 150 top pixels at 0.20 m, 300 side pixels spread over 0.03..0.20
        let mut h: Vec<f64> = (0..150).map(|i| 0.20 + 0.0005 * ((i % 5) as f64 - 2.0)).collect();
        h.extend((0..300).map(|i| 0.03 + 0.17 * i as f64 / 300.0));
        let (t, s) = top_height(&h).expect("top");
        assert!((t - 0.20).abs() < 0.0015, "{t}");
        assert!(s < 0.002, "{s}");
        assert!(top_height(&[]).is_none());
    }
}
