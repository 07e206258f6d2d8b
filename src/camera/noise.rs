//! Kinect v1 depth noise (shared HARDWARE.md §3.4–3.5): axial
//! `σz(z,θ) = 0.0012 + 0.0019·(z−0.4)² + (0.0001/√z)·θ²/(π/2−θ)²` m (Nguyen et al. 2012, θ =
//! angle between the surface normal and the camera's optical axis), lateral
//! `σL = 0.8 + 0.035·θ/(π/2−θ)` px at 640×480, disparity `d = f·b/z` rounded to 1/8 px (f = 575.8157 px at 640×480, b = 0.075 m), and invalid (0) pixels
//! outside 0.5–4.0 m, at grazing incidence and in the projector's shadow (projector 0.075 m along
//! +x of the optical frame). Depth is planar z in metres; pixels (u right, v down).
//!
//! Order per pixel (HARDWARE.md §4): lateral shift (the output pixel samples the clean depth of a
//! neighbour displaced by N(0, σL)), axial Gaussian, disparity quantisation, invalidation. The
//! shadow map and the normals come from the clean frame itself. Pixels are independent (the real
//! sensor's 9×9 correlation window, which correlates neighbours, is not modelled).

use super::image::DepthImage;
use super::intrinsics::{Intrinsics, KINECT_DEPTH_FOCAL_640};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Which noise a simulated Kinect frame gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NoiseKind {
    /// The full Kinect v1 model ([`KinectNoise`] with default parameters).
    #[default]
    Kinect,
    /// The renderer's exact depth.
    None,
}

/// Parameters of the Kinect v1 noise model; the defaults are the sourced values of
/// shared HARDWARE.md §3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KinectNoiseParams {
    /// Projector ↔ IR camera baseline, m (default 0.075, along +x of the optical frame).
    pub baseline_m: f64,
    /// Focal length in which the disparity is quantised, px (default 575.8157: the sensor
    /// computes disparity at 640×480 and the 320×240 stream carries those depths; the 320-px
    /// equivalent is 287.90785 px with a 1/16-px step, the same depth step).
    pub disparity_focal_px: f64,
    /// Disparity step, px at `disparity_focal_px` (default 1/8).
    pub disparity_step_px: f64,
    /// Nearest valid depth, m (default 0.5).
    pub z_min_m: f64,
    /// Farthest valid depth, m (default 4.0).
    pub z_max_m: f64,
    /// Pixels whose incidence angle (surface normal vs viewing ray) exceeds this are invalid,
    /// degrees (default 80).
    pub max_incidence_deg: f64,
    /// Apply the lateral shift (default true).
    pub lateral: bool,
    /// Apply the axial Gaussian (default true).
    pub axial: bool,
    /// Quantise the disparity (default true).
    pub quantise: bool,
    /// Invalidate the projector's shadow (default true).
    pub shadow: bool,
}

impl Default for KinectNoiseParams {
    fn default() -> Self {
        Self {
            baseline_m: 0.075,
            disparity_focal_px: KINECT_DEPTH_FOCAL_640,
            disparity_step_px: 0.125,
            z_min_m: 0.5,
            z_max_m: 4.0,
            max_incidence_deg: 80.0,
            lateral: true,
            axial: true,
            quantise: true,
            shadow: true,
        }
    }
}

/// Nguyen et al. 2012 axial standard deviation, m, at planar depth `z` (m) and angle `theta`
/// (rad, surface normal vs optical axis; clamped below π/2).
pub fn sigma_axial(z: f64, theta: f64) -> f64 {
    let t = theta.clamp(0.0, std::f64::consts::FRAC_PI_2 - 1e-3);
    let g = t / (std::f64::consts::FRAC_PI_2 - t);
    0.0012 + 0.0019 * (z - 0.4).powi(2) + 0.0001 / z.max(1e-3).sqrt() * g * g
}

/// Nguyen et al. 2012 lateral standard deviation in pixels of the 640×480 image at angle
/// `theta` (rad); at another resolution scale by its focal length over 575.8157.
pub fn sigma_lateral_px640(theta: f64) -> f64 {
    let t = theta.clamp(0.0, std::f64::consts::FRAC_PI_2 - 1e-3);
    0.8 + 0.035 * t / (std::f64::consts::FRAC_PI_2 - t)
}

/// A simulated Kinect v1 depth sensor applied to clean rendered frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectNoise {
    /// Model parameters.
    pub params: KinectNoiseParams,
    /// Intrinsics of the frames it is applied to.
    pub intrinsics: Intrinsics,
}

/// The per-pixel surface terms of the last frame a [`KinectNoise`] read, kept between frames by
/// [`KinectNoise::apply_with`] (a camera watching a mostly static table).
#[derive(Debug, Clone, Default)]
pub struct NoiseBuffers {
    /// The model the terms were computed with.
    model: Option<KinectNoise>,
    width: usize,
    /// The last clean frame.
    prev: Vec<f32>,
    /// Lateral σ per pixel.
    lat: Vec<f32>,
    /// `[z, σz]` per pixel as a lateral source (`[0, 0]`: invalid or shadowed).
    src: Vec<[f32; 2]>,
}

impl KinectNoise {
    /// The model for frames with intrinsics `k`.
    pub fn new(params: KinectNoiseParams, k: Intrinsics) -> Self {
        Self { params, intrinsics: k }
    }

    /// Depth step of the disparity quantisation at depth `z`, m (≈ z²·step/(f·b)).
    pub fn depth_step(&self, z: f64) -> f64 {
        let fb = self.params.disparity_focal_px * self.params.baseline_m;
        z * z * self.params.disparity_step_px / fb
    }

    /// Quantises planar depth `z` (m) through the disparity `f·b/z` rounded to the step.
    pub fn quantise(&self, z: f64) -> f64 {
        let fb = self.params.disparity_focal_px * self.params.baseline_m;
        let s = self.params.disparity_step_px;
        let d = ((fb / z) / s).round() * s;
        if d > 0.0 { fb / d } else { 0.0 }
    }

    /// Per pixel: angle between the surface normal and the optical axis, and the incidence angle
    /// (normal vs viewing ray), radians; `None` where the pixel or its neighbours give no surface.
    /// Normals from one-sided differences toward the neighbour with the smaller depth jump.
    pub fn angles(&self, d: &DepthImage) -> Vec<Option<(f64, f64)>> {
        let k = &self.intrinsics;
        let (w, h) = (d.width, d.height);
        let ok = |z: f32| z.is_finite() && z > 0.0;
        let p = |u: usize, v: usize| k.backproject(u as f64, v as f64, d.data[v * w + u] as f64);
        let mut out = vec![None; w * h];
        for v in 0..h {
            for u in 0..w {
                let z = d.data[v * w + u];
                if !ok(z) {
                    continue;
                }
                let pick = |a: Option<(usize, usize)>, b: Option<(usize, usize)>, sign_a: f64| {
                    let za = a.map(|(x, y)| d.data[y * w + x]).filter(|z| ok(*z));
                    let zb = b.map(|(x, y)| d.data[y * w + x]).filter(|z| ok(*z));
                    match (za, zb) {
                        (Some(p1), Some(p2)) => {
                            if (p1 - z).abs() <= (p2 - z).abs() {
                                a.map(|q| (q, sign_a))
                            } else {
                                b.map(|q| (q, -sign_a))
                            }
                        }
                        (Some(_), None) => a.map(|q| (q, sign_a)),
                        (None, Some(_)) => b.map(|q| (q, -sign_a)),
                        (None, None) => None,
                    }
                };
                let right = (u + 1 < w).then_some((u + 1, v));
                let left = u.checked_sub(1).map(|x| (x, v));
                let down = (v + 1 < h).then_some((u, v + 1));
                let up = v.checked_sub(1).map(|y| (u, y));
                let (Some(((xu, yu), su)), Some(((xv, yv), sv))) = (pick(right, left, 1.0), pick(down, up, 1.0)) else {
                    continue;
                };
                let c = p(u, v);
                let tu = (p(xu, yu) - c) * su;
                let tv = (p(xv, yv) - c) * sv;
                let n = tu.cross(&tv);
                let nn = n.norm();
                if !(nn > 0.0) {
                    continue;
                }
                let n = n / nn;
                let theta_axis = n.z.abs().clamp(0.0, 1.0).acos();
                let ray = c.normalize();
                let theta_ray = n.dot(&ray).abs().clamp(0.0, 1.0).acos();
                out[v * w + u] = Some((theta_axis, theta_ray));
            }
        }
        out
    }

    /// Pixels the projector (at `+baseline` along x of the optical frame) cannot see, found with
    /// the depth image itself as the shadow map: the projector's column of pixel u at depth z is
    /// `u_p = u − fx·b/z` on the same row (rectified pair); scanning a row from the right, a
    /// pixel is shadowed when some pixel to its right maps to a smaller projector column.
    pub fn shadow_mask(&self, d: &DepthImage) -> Vec<bool> {
        let mut out = vec![false; d.width * d.height];
        if d.width > 0 && d.data.len() == out.len() {
            self.shadow_rows(d, |k| out[k] = true);
        }
        out
    }

    /// A noisy frame from a clean rendered frame (same size). Invalid input pixels stay invalid.
    ///
    /// Deterministic in `rng`: it draws one `u64` from it to seed a fast per-frame generator
    /// (SplitMix64) whose every output gives one pixel its three standard normal deviates
    /// (lateral u, lateral v, axial) through [`normal_cells`].
    pub fn apply(&self, clean: &DepthImage, rng: &mut impl Rng) -> DepthImage {
        self.apply_with(clean, rng, &mut NoiseBuffers::default())
    }

    /// [`Self::apply`] for a stream of frames: `buf` keeps the per-pixel surface terms (normals,
    /// σ, validity, shadow) of the previous frame, and only the rows whose clean depth changed,
    /// or whose neighbour rows changed (the normals look one pixel up and down), are recomputed.
    /// The output is bit for bit that of [`Self::apply`] with the same `rng`.
    pub fn apply_with(&self, clean: &DepthImage, rng: &mut impl Rng, buf: &mut NoiseBuffers) -> DepthImage {
        let (w, h) = (clean.width, clean.height);
        if clean.data.len() != w * h {
            return DepthImage::new(w, h);
        }
        let p = &self.params;
        let mut out = DepthImage::new(w, h);
        if w == 0 || h == 0 {
            return out;
        }
        let mut fr = FrameRng(rng.next_u64());
        let fresh = buf.prev.len() != w * h || buf.width != w || buf.model != Some(*self);
        let mut dirty = vec![fresh; h];
        if !fresh {
            let changed: Vec<bool> = clean
                .data
                .chunks_exact(w)
                .zip(buf.prev.chunks_exact(w))
                .map(|(a, b)| a.iter().zip(b).any(|(x, y)| x.to_bits() != y.to_bits()))
                .collect();
            for v in 0..h {
                dirty[v] = changed[v] || (v > 0 && changed[v - 1]) || (v + 1 < h && changed[v + 1]);
            }
        } else {
            buf.lat = vec![0f32; w * h];
            buf.src = vec![[0f32; 2]; w * h];
            buf.width = w;
            buf.model = Some(*self);
        }
        buf.prev.clear();
        buf.prev.extend_from_slice(&clean.data);
        let NoiseBuffers { lat, src, .. } = buf;
        self.surface_terms(clean, lat, src, &dirty);
        if p.shadow {
            for (v, row) in clean.data.chunks_exact(w).enumerate() {
                if dirty[v] {
                    self.shadow_row(row, |u| src[v * w + u] = [0.0, 0.0]);
                }
            }
        }
        let (lat, src) = (&buf.lat, &buf.src);
        let quant = p.quantise.then(|| Quantiser::new(self));
        let (zmin, zmax) = (p.z_min_m as f32, p.z_max_m as f32);
        let nq = normal_cells();
        const M: u64 = (1 << NORMAL_BITS) - 1;
        let (lateral, axial) = (p.lateral, p.axial);
        let (wi, hi) = (w as i32, h as i32);
        // per row: first the source pixel and the axial deviate of every pixel (independent
        // chains of table loads and arithmetic), then the gathers, quantisation and stores
        let mut pick = vec![0u32; w];
        let mut dev = vec![0f32; w];
        for v in 0..h {
            let lat_row = &lat[v * w..(v + 1) * w];
            for (u, ((kk, g), &s)) in pick.iter_mut().zip(dev.iter_mut()).zip(lat_row).enumerate() {
                let r = fr.next_u64();
                let k0 = (v * w + u) as u32;
                // 1. lateral: sample a displaced neighbour of the clean frame
                *kk = if lateral {
                    let du = nq[(r & M) as usize] * s;
                    let dv = nq[((r >> NORMAL_BITS) & M) as usize] * s;
                    let uu = u as i32 + round_shift(du);
                    let vv = v as i32 + round_shift(dv);
                    let inside = (uu as u32) < wi as u32 && (vv as u32) < hi as u32;
                    if inside { vv as u32 * w as u32 + uu as u32 } else { k0 }
                } else {
                    k0
                };
                *g = if axial { nq[((r >> (2 * NORMAL_BITS)) & M) as usize] } else { 0.0 };
            }
            let row = &mut out.data[v * w..(v + 1) * w];
            for ((o, &kk), &g) in row.iter_mut().zip(&pick).zip(&dev) {
                let [z, sig] = src[kk as usize];
                // 2. axial, 3. disparity quantisation, 4. range
                let zn = z + g * sig;
                let zq = match &quant {
                    Some(q) => q.apply(zn),
                    None => zn,
                };
                if z > 0.0 && zq >= zmin && zq <= zmax {
                    *o = zq;
                }
            }
        }
        out
    }

    /// Per pixel of `d`: the lateral σ in pixels of `d` (from the normal-vs-axis angle of that
    /// pixel) into `lat`, and `[z, σz]` of the pixel as a lateral source into `src` (`[0, 0]`
    /// where the depth is invalid or the incidence exceeds the limit; the shadow is applied
    /// separately). The same normals as [`Self::angles`], computed with cosines in f32. Only the
    /// rows `v` with `rows[v]` are written.
    fn surface_terms(&self, d: &DepthImage, lat: &mut [f32], src: &mut [[f32; 2]], rows: &[bool]) {
        let k = &self.intrinsics;
        let p = &self.params;
        let (w, h) = (d.width, d.height);
        let pw = w + 2;
        // depth with a one-pixel invalid border; invalid = 0
        let mut pad = vec![0f32; pw * (h + 2)];
        for v in 0..h {
            let dst = &mut pad[(v + 1) * pw + 1..(v + 1) * pw + 1 + w];
            for (o, &z) in dst.iter_mut().zip(&d.data[v * w..(v + 1) * w]) {
                *o = if z > 0.0 && z < f32::INFINITY { z } else { 0.0 };
            }
        }
        let (fx, fy) = (k.fx as f32, k.fy as f32);
        let (ifx, ify) = (1.0 / fx, 1.0 / fy);
        // xs[i] = normalised x of column i (i ≤ w: the right neighbour of the last column)
        let xs: Vec<f32> = (0..=w).map(|i| ((i as f64 - k.cx) / k.fx) as f32).collect();
        let lat_scale = (k.fx / KINECT_DEPTH_FOCAL_640) as f32;
        let max_inc = p.max_incidence_deg.to_radians();
        // invalid iff |cos incidence| < cos_min (acos is decreasing on [0, 1])
        let cos_min = if max_inc >= std::f64::consts::FRAC_PI_2 {
            -1.0
        } else if max_inc < 0.0 {
            2.0
        } else {
            max_inc.cos() as f32
        };
        for v in (0..h).filter(|&v| rows.get(v).copied().unwrap_or(false)) {
            let yv = ((v as f64 - k.cy) / k.fy) as f32;
            let y_dn = ((v as f64 + 1.0 - k.cy) / k.fy) as f32;
            let up = &pad[v * pw + 1..v * pw + 1 + w];
            let mid = &pad[(v + 1) * pw..(v + 1) * pw + pw];
            let dn = &pad[(v + 2) * pw + 1..(v + 2) * pw + 1 + w];
            let (zl_row, zc_row, zr_row) = (&mid[..w], &mid[1..w + 1], &mid[2..w + 2]);
            let (x_row, xr_row) = (&xs[..w], &xs[1..w + 1]);
            let lat_row = &mut lat[v * w..(v + 1) * w];
            let src_row = &mut src[v * w..(v + 1) * w];
            for u in 0..w {
                let (z, zl, zr, zu, zd) = (zc_row[u], zl_row[u], zr_row[u], up[u], dn[u]);
                let (xn, xr) = (x_row[u], xr_row[u]);
                // one-sided differences toward the neighbour with the smaller depth jump
                let right = zr > 0.0 && (!(zl > 0.0) || (zr - z).abs() <= (zl - z).abs());
                let down = zd > 0.0 && (!(zu > 0.0) || (zd - z).abs() <= (zu - z).abs());
                let has = z > 0.0 && (zr > 0.0 || zl > 0.0) && (zd > 0.0 || zu > 0.0);
                // tu = p(a) − p(b) along u with (a, b) = (right, centre) or (centre, left):
                // (xa·Δ + zb/fx, y·Δ, Δ), Δ = za − zb; tv likewise along v
                let (du, xa, zbu) = if right { (zr - z, xr, z) } else { (z - zl, xn, zl) };
                let (dv, ya, zbv) = if down { (zd - z, y_dn, z) } else { (z - zu, yv, zu) };
                let tu = [xa * du + zbu * ifx, yv * du, du];
                let tv = [xn * dv, ya * dv + zbv * ify, dv];
                let n = [tu[1] * tv[2] - tu[2] * tv[1], tu[2] * tv[0] - tu[0] * tv[2], tu[0] * tv[1] - tu[1] * tv[0]];
                let nn2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
                let ok = has && nn2 > 0.0;
                let inv_n = 1.0 / nn2.sqrt();
                let ray_dot = (n[0] * xn + n[1] * yv + n[2]).abs();
                let inv_ray = 1.0 / (xn * xn + yv * yv + 1.0).sqrt();
                let c_axis = if ok { (n[2].abs() * inv_n).min(1.0) } else { 1.0 };
                let c_inc = if ok { (ray_dot * inv_n * inv_ray).min(1.0) } else { 1.0 };
                let g = theta_ratio(c_axis);
                lat_row[u] = (0.8 + 0.035 * g) * lat_scale;
                let zs = z.max(1e-3);
                let sig = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4) + 0.0001 / zs.sqrt() * g * g;
                let valid = z > 0.0 && !(c_inc < cos_min);
                src_row[u] = if valid { [z, sig] } else { [0.0, 0.0] };
            }
        }
    }

    /// Calls `mark(k)` for every shadowed pixel index `k` (see [`Self::shadow_mask`]).
    fn shadow_rows(&self, d: &DepthImage, mut mark: impl FnMut(usize)) {
        let w = d.width;
        for (v, row) in d.data.chunks_exact(w).enumerate() {
            self.shadow_row(row, |u| mark(v * w + u));
        }
    }

    /// Calls `mark(u)` for every shadowed column `u` of one row of depth.
    fn shadow_row(&self, row: &[f32], mut mark: impl FnMut(usize)) {
        let fb = self.intrinsics.fx * self.params.baseline_m;
        let mut min_up = f64::INFINITY;
        for (u, &z) in row.iter().enumerate().rev() {
            if !(z.is_finite() && z > 0.0) {
                continue;
            }
            let up = u as f64 - fb / z as f64;
            if up > min_up + 1e-6 {
                mark(u);
            } else {
                min_up = up;
            }
        }
    }
}

/// `θ/(π/2 − θ)` with `θ = acos(c)` clamped to `[0, π/2 − 1e-3]` (the g of [`sigma_axial`] and
/// [`sigma_lateral_px640`]), for `c` in `[0, 1]`, without acos: `π/2 − θ = asin(c)` from the
/// Cephes single-precision polynomial (relative error ≈ 1e-7), on `[0, 0.5]` directly and above
/// through `acos(c) = 2·asin(√((1 − c)/2))`.
#[inline(always)]
fn theta_ratio(c: f32) -> f32 {
    use std::f32::consts::FRAC_PI_2;
    #[inline(always)]
    fn asin_small(x: f32) -> f32 {
        let z = x * x;
        let p = (((4.216_32e-2 * z + 2.418_131e-2) * z + 4.547_002_6e-2) * z + 7.495_300_3e-2) * z + 1.666_675_2e-1;
        x + x * z * p
    }
    let c = c.clamp(0.0, 1.0);
    let small = c <= 0.5;
    let s = ((1.0 - c) * 0.5).sqrt();
    let a_small = asin_small(c); // asin(c), valid for c ≤ 0.5
    let a_big = 2.0 * asin_small(s); // acos(c), valid for c > 0.5
    let (theta, rest) = if small { (FRAC_PI_2 - a_small, a_small) } else { (a_big, FRAC_PI_2 - a_big) };
    if rest < 1e-3 { (FRAC_PI_2 - 1e-3) / 1e-3 } else { theta / rest }
}

/// Largest lateral displacement, px: shifts are drawn as `round(σL·N)` clamped to ±this (it
/// binds only where σL > 4 px of the 320-px frame, i.e. surfaces within 0.5° of parallel to
/// the optical axis).
const MAX_SHIFT_PX: f32 = 16.0;

/// `round(x)` (half away from zero; halves have probability 0 here) clamped to ±[`MAX_SHIFT_PX`],
/// branch-free: truncation of a positive number is its floor.
#[inline(always)]
fn round_shift(x: f32) -> i32 {
    (x.clamp(-MAX_SHIFT_PX, MAX_SHIFT_PX) + (MAX_SHIFT_PX + 0.5)) as i32 - MAX_SHIFT_PX as i32
}

/// Bits of a uniform draw that index [`normal_cells`].
const NORMAL_BITS: u32 = 12;

/// A standard normal deviate from [`NORMAL_BITS`] uniform bits: the normal line cut into 2¹²
/// cells of equal probability (`Φ⁻¹(i/2¹²) … Φ⁻¹((i+1)/2¹²)`), each standing for its values by
/// their root mean square (signed), so that the deviates have mean 0 and variance 1 exactly and
/// the tail cells (beyond ±3.4) carry the tails' share of the variance. A table load instead of
/// a ziggurat step (the noise model draws 230 400 deviates per frame); 16 KiB, so it stays in
/// the first-level cache beside the frame's buffers.
fn normal_cells() -> &'static [f32] {
    static TABLE: OnceLock<Vec<f32>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let n = 1usize << NORMAL_BITS;
        let phi = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
        // x·φ(x) at the cell edges (0 at ±∞)
        let edge = |i: usize| {
            if i == 0 || i == n {
                0.0
            } else {
                let x = inverse_normal_cdf(i as f64 / n as f64);
                x * phi(x)
            }
        };
        (0..n)
            .map(|i| {
                // E[X² | cell] = 1 + (a·φ(a) − b·φ(b)) / P(cell), P(cell) = 1/n
                let m2 = (1.0 + (edge(i) - edge(i + 1)) * n as f64).max(0.0);
                let sign = if 2 * i + 1 < n { -1.0 } else { 1.0 };
                (sign * m2.sqrt()) as f32
            })
            .collect()
    })
}

/// `Φ⁻¹(p)` for `p` in (0, 1): Acklam's rational approximation (relative error < 1.2e-9).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] =
        [7.784_695_709_041_462e-3, 3.224_671_290_700_398e-1, 2.445_134_137_142_996, 3.754_408_661_907_416];
    const P_LOW: f64 = 0.02425;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    }
}

/// [`KinectNoise::quantise`] with the disparity → depth step tabulated, in f32 (the depth step
/// is ≥ 0.7 mm over the valid range; f32 carries depth to 0.1 µm).
struct Quantiser {
    /// `fb / step`: the disparity of depth z in steps is `fb_steps / z`.
    fb_steps: f32,
    /// `fb / (q·step)` for disparity index q (0 → 0).
    table: Vec<f32>,
}

impl Quantiser {
    fn new(n: &KinectNoise) -> Self {
        let fb = n.params.disparity_focal_px * n.params.baseline_m;
        let step = n.params.disparity_step_px;
        // disparities of depths down to 0.2·z_min (beyond: computed)
        let q_max = (fb / (step * (0.2 * n.params.z_min_m).max(1e-3))).clamp(0.0, 16384.0) as usize + 2;
        let table = (0..q_max).map(|q| if q == 0 { 0.0 } else { (fb / (q as f64 * step)) as f32 }).collect();
        Self { fb_steps: (fb / step) as f32, table }
    }

    #[inline(always)]
    fn apply(&self, z: f32) -> f32 {
        if !(z > 0.0) {
            return 0.0;
        }
        let q = (self.fb_steps / z + 0.5) as usize;
        match self.table.get(q) {
            Some(zq) => *zq,
            None => self.fb_steps / q as f32,
        }
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): the per-frame generator of [`KinectNoise::apply`].
struct FrameRng(u64);

impl FrameRng {
    #[inline(always)]
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::kinect_depth_intrinsics;
    use rand::SeedableRng;

    fn plane(z: f32) -> DepthImage {
        let k = kinect_depth_intrinsics();
        DepthImage { width: k.width, height: k.height, data: vec![z; k.width * k.height] }
    }

    fn measured_sigma(noise: &KinectNoise, z: f32, seed: u64) -> f64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let clean = plane(z);
        let mut s = 0.0;
        let mut s2 = 0.0;
        let mut n = 0.0;
        for _ in 0..2 {
            let d = noise.apply(&clean, &mut rng);
            for v in 2..d.height - 2 {
                for u in 2..d.width - 2 {
                    let x = d.get(u, v) as f64;
                    assert!(x > 0.0, "a fronto-parallel plane at {z} m has no invalid pixels");
                    s += x;
                    s2 += x * x;
                    n += 1.0;
                }
            }
        }
        let mean = s / n;
        (s2 / n - mean * mean).max(0.0).sqrt()
    }

    #[test]
    fn measured_axial_sigma_matches_nguyen_within_10_percent() {
        let k = kinect_depth_intrinsics();
        let no_q = KinectNoise::new(KinectNoiseParams { quantise: false, ..Default::default() }, k);
        let full = KinectNoise::new(KinectNoiseParams::default(), k);
        for (i, z) in [1.0f32, 1.5, 2.0].into_iter().enumerate() {
            let want = sigma_axial(z as f64, 0.0);
            let got = measured_sigma(&no_q, z, 10 + i as u64);
            assert!((got / want - 1.0).abs() < 0.10, "z {z}: σ measured {got} vs Nguyen {want}");
            // with the 1/8-px disparity step the variance adds step²/12 (uniform rounding)
            let step = full.depth_step(z as f64);
            let want_q = (want * want + step * step / 12.0).sqrt();
            let got_q = measured_sigma(&full, z, 20 + i as u64);
            assert!((got_q / want_q - 1.0).abs() < 0.10, "z {z}: quantised σ {got_q} vs {want_q}");
        }
        // the formula itself, against the values tabulated in HARDWARE.md §3.4
        assert!((sigma_axial(1.0, 0.0) - 0.00188).abs() < 1e-5);
        assert!((sigma_axial(2.0, 0.0) - 0.006064).abs() < 1e-5);
    }

    #[test]
    fn quantisation_step_is_z_squared_over_8fb() {
        let n = KinectNoise::new(KinectNoiseParams::default(), kinect_depth_intrinsics());
        // HARDWARE.md §3.3: Δz ≈ 2.9e−3·z² m
        assert!((n.depth_step(2.0) / 4.0 - 2.894e-3).abs() < 1e-5);
        let a = n.quantise(1.5);
        let b = n.quantise(1.5 + 0.3 * n.depth_step(1.5));
        assert!(a == b || (a - b).abs() > 0.9 * n.depth_step(1.5));
        assert!((n.quantise(a) - a).abs() < 1e-12);
    }

    #[test]
    fn shadow_band_is_left_of_a_step_and_as_wide_as_the_disparity_jump() {
        // a vertical strip at 1.0 m in front of a wall at 1.5 m: the projector at +x leaves
        // fx·b·(1/1.0 − 1/1.5) ≈ 7.2 px unlit on the strip's left (−u) side, none on its right
        let k = kinect_depth_intrinsics();
        let mut d = plane(1.5);
        for v in 0..k.height {
            for u in 150..190 {
                d.data[v * k.width + u] = 1.0;
            }
        }
        let n = KinectNoise::new(KinectNoiseParams::default(), k);
        let s = n.shadow_mask(&d);
        let row = 100 * k.width;
        let band: Vec<usize> = (0..k.width).filter(|u| s[row + u]).collect();
        let expect = k.fx * 0.075 * (1.0 / 1.0 - 1.0 / 1.5);
        assert!((band.len() as f64 - expect).abs() <= 1.0, "band {band:?}, expected ≈ {expect:.1} px");
        assert!(band.iter().all(|u| (140..150).contains(u)));
        // applied: those pixels read 0
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let quiet = KinectNoise::new(KinectNoiseParams { lateral: false, axial: false, ..Default::default() }, k);
        let out = quiet.apply(&d, &mut rng);
        for &u in &band {
            assert_eq!(out.data[row + u], 0.0);
        }
        assert!(out.data[row + 195] > 0.0 && out.data[row + 160] > 0.0);
    }

    #[test]
    fn range_and_grazing_invalidate() {
        let k = kinect_depth_intrinsics();
        let n = KinectNoise::new(KinectNoiseParams::default(), k);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        assert!(n.apply(&plane(0.3), &mut rng).data.iter().all(|z| *z == 0.0));
        assert!(n.apply(&plane(4.5), &mut rng).data.iter().all(|z| *z == 0.0));
        // a plane tilted 85° about the y axis (normal n = (sin 85°, 0, −cos 85°)): the incidence
        // angle against each pixel's ray is known in closed form; pixels beyond 80° must be 0
        let alpha = 85f64.to_radians();
        let nrm = crate::math::Vec3::new(alpha.sin(), 0.0, -alpha.cos());
        let mut d = plane(1.0);
        for v in 0..k.height {
            for u in 0..k.width {
                let xn = (u as f64 - k.cx) / k.fx;
                let z = 1.5 / (1.0 - alpha.tan() * xn);
                d.data[v * k.width + u] = if z > 0.0 && z < 3.5 { z as f32 } else { 0.0 };
            }
        }
        let quiet = KinectNoise::new(KinectNoiseParams { lateral: false, axial: false, ..Default::default() }, k);
        let out = quiet.apply(&d, &mut rng);
        let (mut checked, mut beyond) = (0, 0);
        for v in 1..k.height - 1 {
            for u in 1..k.width - 1 {
                let i = v * k.width + u;
                if d.data[i] == 0.0 || d.data[i - 1] == 0.0 || d.data[i + 1] == 0.0 || !(0.6..3.4).contains(&d.data[i])
                {
                    continue;
                }
                let inc = nrm.dot(&k.ray(u as f64, v as f64)).abs().acos().to_degrees();
                if (inc - 80.0).abs() < 1.0 {
                    continue;
                }
                checked += 1;
                beyond += usize::from(inc > 80.0);
                assert_eq!(out.data[i] == 0.0, inc > 80.0, "pixel ({u},{v}) at {inc:.1}° incidence");
            }
        }
        assert!(checked > 2000 && beyond > 500, "{checked} pixels checked, {beyond} beyond 80°");
    }

    /// A clean frame with a tilted plane, a near box with a hole, a sphere and invalid patches.
    fn busy_scene() -> DepthImage {
        let k = kinect_depth_intrinsics();
        let mut d = plane(1.0);
        for v in 0..k.height {
            for u in 0..k.width {
                let (xn, yn) = ((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy);
                // background plane with normal (0.3, -0.5, -1) through (0, 0, 2)
                let mut z = 2.0 / (1.0 + 0.3 * xn - 0.5 * yn);
                // sphere r 0.25 centred at (0.2, 0.05, 1.3)
                let (r, c) = (0.25f64, [0.2f64, 0.05, 1.3]);
                let dir = [xn, yn, 1.0];
                let b = dir[0] * c[0] + dir[1] * c[1] + dir[2] * c[2];
                let dd = dir[0] * dir[0] + dir[1] * dir[1] + 1.0;
                let disc = b * b - dd * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - r * r);
                if disc >= 0.0 {
                    z = z.min((b - disc.sqrt()) / dd);
                }
                if (40..110).contains(&u)
                    && (60..200).contains(&v)
                    && !((70..80).contains(&u) && (100..120).contains(&v))
                {
                    z = z.min(1.1);
                }
                if (250..260).contains(&u) && (10..20).contains(&v) {
                    z = 0.0;
                }
                d.data[v * k.width + u] = if u == 300 && v == 30 { f32::NAN } else { z as f32 };
            }
        }
        d
    }

    #[test]
    fn fast_surface_terms_match_the_acos_reference() {
        let k = kinect_depth_intrinsics();
        let n = KinectNoise::new(KinectNoiseParams::default(), k);
        let d = busy_scene();
        let reference = n.angles(&d);
        let (mut lat, mut src) = (vec![0f32; d.data.len()], vec![[0f32; 2]; d.data.len()]);
        n.surface_terms(&d, &mut lat, &mut src, &vec![true; d.height]);
        let scale = k.fx / KINECT_DEPTH_FOCAL_640;
        let max_inc = 80f64.to_radians();
        let (mut grazing, mut tilted) = (0, 0);
        for (i, r) in reference.iter().enumerate() {
            let z = d.data[i] as f64;
            let (theta, inc) = r.unwrap_or((0.0, 0.0));
            let want_lat = sigma_lateral_px640(theta) * scale;
            assert!((lat[i] as f64 / want_lat - 1.0).abs() < 1e-3, "pixel {i}: σL {} vs {want_lat}", lat[i]);
            if !(z.is_finite() && z > 0.0) {
                assert_eq!(src[i], [0.0, 0.0], "pixel {i}");
                continue;
            }
            if (inc - max_inc).abs() < 1e-4 {
                continue;
            }
            tilted += usize::from(theta > 0.3);
            if inc > max_inc {
                grazing += 1;
                assert_eq!(src[i], [0.0, 0.0], "pixel {i} at {inc} rad incidence");
            } else {
                let want = sigma_axial(z, theta);
                assert_eq!(src[i][0] as f64, z, "pixel {i}");
                assert!((src[i][1] as f64 / want - 1.0).abs() < 1e-3, "pixel {i}: σz {} vs {want}", src[i][1]);
            }
        }
        assert!(grazing > 50 && tilted > 5000, "{grazing} grazing, {tilted} tilted pixels");
    }

    #[test]
    fn lateral_shift_crosses_a_step_as_often_as_the_rounded_gaussian() {
        // near (1.0 m) left of u = 160, far (1.2 m) right of it: no shadow, flat normals. A pixel
        // beside the step reads the other side when round(N(0,1)·σL) = ±1 toward it:
        // P(N ≥ 0.5/σL) = P(N ≥ 1.25) = 0.1056 at σL = 0.8·(287.9/575.8) = 0.4 px
        let k = kinect_depth_intrinsics();
        let mut d = plane(1.2);
        for v in 0..k.height {
            for u in 0..160 {
                d.data[v * k.width + u] = 1.0;
            }
        }
        let n = KinectNoise::new(KinectNoiseParams::default(), k);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut left_far, mut right_near, mut count) = (0, 0, 0);
        for _ in 0..20 {
            let out = n.apply(&d, &mut rng);
            for v in 5..k.height - 5 {
                left_far += usize::from(out.data[v * k.width + 159] > 1.1);
                right_near += usize::from(out.data[v * k.width + 160] < 1.1);
                count += 1;
            }
        }
        for got in [left_far, right_near] {
            let f = got as f64 / count as f64;
            assert!((f - 0.1056).abs() < 0.02, "crossing fraction {f} vs 0.1056");
        }
    }

    #[test]
    fn buffered_frames_equal_fresh_ones_bit_for_bit() {
        // a box that moves, appears and disappears over a tilted scene: rows change, rows beside
        // them keep their pixels but not their normals, and some frames repeat unchanged
        let k = kinect_depth_intrinsics();
        let n = KinectNoise::new(KinectNoiseParams::default(), k);
        let base = busy_scene();
        let mut buf = NoiseBuffers::default();
        let (mut a, mut b) = (rand_chacha::ChaCha8Rng::seed_from_u64(3), rand_chacha::ChaCha8Rng::seed_from_u64(3));
        for f in 0..12usize {
            let mut d = base.clone();
            if f % 4 != 3 {
                let (u0, v0) = (40 + 17 * (f / 2), 30 + 11 * (f / 2));
                for v in v0..v0 + 25 {
                    for u in u0..u0 + 30 {
                        d.data[v * k.width + u] = 0.9 + 0.001 * u as f32;
                    }
                }
            }
            let fresh = n.apply(&d, &mut a);
            let kept = n.apply_with(&d, &mut b, &mut buf);
            let differing = fresh.data.iter().zip(&kept.data).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
            assert_eq!(differing, 0, "frame {f}: {differing} pixels differ");
        }
        // a model change recomputes everything
        let m = KinectNoise::new(KinectNoiseParams { max_incidence_deg: 30.0, ..Default::default() }, k);
        assert_eq!(m.apply(&base, &mut a), m.apply_with(&base, &mut b, &mut buf));
    }

    #[test]
    fn normal_cells_are_a_unit_normal() {
        let t = normal_cells();
        let n = t.len() as f64;
        let mean = t.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = t.iter().map(|&x| (x as f64).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 1e-7 && (var - 1.0).abs() < 1e-5, "mean {mean}, variance {var}");
        assert!(t.windows(2).all(|p| p[0] < p[1]), "cells out of order");
        // tail probabilities of N(0, 1) to within one cell
        for (x, p) in [(1.0, 0.158_655), (1.959_964, 0.025), (3.0, 0.001_35)] {
            let got = t.iter().filter(|&&c| c as f64 > x).count() as f64 / n;
            assert!((got - p).abs() <= 1.0 / n, "P(N > {x}) = {got}, want {p}");
        }
        assert!((inverse_normal_cdf(0.975) - 1.959_963_985).abs() < 1e-8);
    }

    #[test]
    fn same_seed_same_frame() {
        let k = kinect_depth_intrinsics();
        let n = KinectNoise::new(KinectNoiseParams::default(), k);
        let a = n.apply(&plane(1.3), &mut rand_chacha::ChaCha8Rng::seed_from_u64(9));
        let b = n.apply(&plane(1.3), &mut rand_chacha::ChaCha8Rng::seed_from_u64(9));
        assert_eq!(a, b);
    }
}
