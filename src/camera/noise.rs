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

use super::image::{DepthImage, grow_spans};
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
/// [`KinectNoise::apply_with`] (a camera watching a mostly static table), and the scratch space
/// of the per-frame work, so that a frame whose rows did not change allocates nothing but its
/// output.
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
    /// The last clean frame with a one-pixel invalid border, rows of `width + 2`; invalid = 0.
    pad: Vec<f32>,
    /// Per row: the columns `lo..hi` whose clean depth differs from the previous frame's
    /// (`lo ≥ hi`: none).
    changed: Vec<(usize, usize)>,
    /// Per row: the columns whose surface terms must be recomputed, within `cols` (the row or
    /// a neighbour row changed; `lo ≥ hi`: none).
    ranges: Vec<(usize, usize)>,
    /// The disparity quantiser of `model` (`None`: quantisation off).
    quant: Option<Quantiser>,
    /// Per column of a row: the lateral source pixel, and the axial deviate.
    pick: Vec<u32>,
    dev: Vec<f32>,
    /// The pixels the terms are kept for: per row, the columns of the output
    /// ([`KinectNoise::apply_within`]'s spans; `None`: every pixel).
    spans: Option<Vec<(usize, usize)>>,
    /// Per row, the columns whose surface terms are kept: the output's, widened by the largest
    /// lateral shift on every side (`(0, 0)`: none).
    cols: Vec<(usize, usize)>,
}

impl NoiseBuffers {
    /// Takes `clean` (`width * height` pixels, both > 0) as the last frame of `model`: on `fresh`
    /// every row is new and the buffers are sized to it, otherwise only the columns whose bits
    /// differ from the previous frame are marked changed and copied. Then marks the dirty rows
    /// and the columns of each to recompute:
    /// - the changed columns of the row and of the rows above and below, widened by one (the
    ///   normals look one pixel to each side, up and down);
    /// - with the shadow on, the columns left of a change that it may shadow or unshadow: a
    ///   pixel `u'` shadows `u < u'` only when `u' − u < fx·b/z'`, so up to `fx·b/z_min + 1` left
    ///   of the change (z_min: the nearest valid depth among its old and new pixels).
    fn take_frame(&mut self, model: &KinectNoise, clean: &DepthImage, spans: Option<&[(usize, usize)]>, fresh: bool) {
        let (w, h) = (clean.width, clean.height);
        let pw = w + 2;
        // how far left of a change the shadow reaches, from the change's nearest valid depth
        let reach = |z_min: f32| if model.params.shadow { model.shadow_reach(z_min, w).unwrap_or(0) } else { 0 };
        let mut shadow_lo: Vec<usize> = Vec::with_capacity(h);
        if fresh {
            self.model = Some(*model);
            self.width = w;
            self.spans = spans.map(<[_]>::to_vec);
            self.cols = surface_columns(w, h, spans);
            self.prev.clear();
            self.prev.extend_from_slice(&clean.data);
            self.lat.clear();
            self.pad.clear();
            self.lat.resize(w * h, 0.0);
            self.pad.resize(pw * (h + 2), 0.0);
            self.src.clear();
            self.src.resize(w * h, [0.0; 2]);
            self.changed.clear();
            self.changed.resize(h, (0, w));
            shadow_lo.resize(h, 0);
            self.quant = model.params.quantise.then(|| Quantiser::new(model));
            self.pick.resize(w, 0);
            self.dev.resize(w, 0.0);
        } else {
            self.changed.clear();
            let cols = &self.cols;
            // a row no computed row reads (neither it nor a neighbour has columns) is not looked at
            let read = |v: usize| (v.saturating_sub(1)..(v + 2).min(h)).any(|r| cols[r].0 < cols[r].1);
            for (v, (a, b)) in clean.data.chunks_exact(w).zip(self.prev.chunks_exact_mut(w)).enumerate() {
                let range = if read(v) { differing_columns(a, b) } else { None };
                let (lo, hi) = range.unwrap_or((0, 0));
                if lo < hi {
                    let z_min = nearest_valid(a[lo..hi].iter().chain(&b[lo..hi]));
                    shadow_lo.push(lo.saturating_sub(reach(z_min)));
                    b[lo..hi].copy_from_slice(&a[lo..hi]);
                } else {
                    shadow_lo.push(0);
                }
                self.changed.push((lo, hi));
            }
        }
        let (changed, cols) = (&self.changed, &self.cols);
        self.ranges.clear();
        self.ranges.extend((0..h).map(|v| {
            let (c0, c1) = cols[v];
            let mut r = (usize::MAX, 0);
            for n in v.saturating_sub(1)..(v + 2).min(h) {
                let (lo, hi) = changed[n];
                if lo < hi {
                    let lo = if n == v { shadow_lo[v].min(lo.saturating_sub(1)) } else { lo.saturating_sub(1) };
                    r = (r.0.min(lo), r.1.max(hi + 1));
                }
            }
            let (lo, hi) = (r.0.max(c0), r.1.min(c1));
            if lo < hi { (lo, hi) } else { (0, 0) }
        }));
        for (v, row) in clean.data.chunks_exact(w).enumerate() {
            let (lo, hi) = changed[v];
            if lo < hi {
                let dst = &mut self.pad[(v + 1) * pw + 1 + lo..(v + 1) * pw + 1 + hi];
                for (o, &z) in dst.iter_mut().zip(&row[lo..hi]) {
                    *o = if z > 0.0 && z < f32::INFINITY { z } else { 0.0 };
                }
            }
        }
    }
}

/// The nearest valid depth (finite, > 0) of `zs`, m; infinite when none is valid.
fn nearest_valid<'a>(zs: impl IntoIterator<Item = &'a f32>) -> f32 {
    zs.into_iter().filter(|z| z.is_finite() && **z > 0.0).fold(f32::INFINITY, |m, &z| m.min(z))
}

/// The columns `lo..hi` from the first to the last pixel whose bits differ between two rows of
/// depth (NaN payloads and the sign of zero included); `None` when none does. Rows of other
/// lengths differ everywhere. Branch-free per block of pixels, so that it vectorises; rows are
/// compared every frame.
fn differing_columns(a: &[f32], b: &[f32]) -> Option<(usize, usize)> {
    const BLOCK: usize = 32;
    if a.len() != b.len() {
        return Some((0, a.len().max(b.len())));
    }
    let block = |k: usize| {
        let r = k * BLOCK..((k + 1) * BLOCK).min(a.len());
        a[r.clone()].iter().zip(&b[r]).fold(0, |acc, (p, q)| acc | (p.to_bits() ^ q.to_bits())) != 0
    };
    let n = a.len().div_ceil(BLOCK);
    let first = (0..n).find(|&k| block(k))?;
    let last = (first..n).rev().find(|&k| block(k)).unwrap_or(first);
    let differs = |i: &usize| a[*i].to_bits() != b[*i].to_bits();
    let lo = (first * BLOCK..((first + 1) * BLOCK).min(a.len())).find(differs)?;
    let hi = (last * BLOCK..((last + 1) * BLOCK).min(a.len())).rev().find(differs)? + 1;
    Some((lo, hi))
}

/// Per row of a `w`×`h` frame, the columns whose surface terms a frame with output `spans`
/// reads (`None`: all): a pixel's lateral source lies at most [`MAX_SHIFT_PX`] away along u and
/// v, so the spans grown by that many pixels. `(0, 0)` for a row read by no output pixel.
fn surface_columns(w: usize, h: usize, spans: Option<&[(usize, usize)]>) -> Vec<(usize, usize)> {
    match spans {
        Some(spans) => grow_spans(spans, h, w, MAX_SHIFT_PX as usize),
        None => vec![(0, w); h],
    }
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
    /// (lateral u, lateral v, axial) through `normal_cells`.
    pub fn apply(&self, clean: &DepthImage, rng: &mut impl Rng) -> DepthImage {
        self.apply_with(clean, rng, &mut NoiseBuffers::default())
    }

    /// [`Self::apply`] for a stream of frames: `buf` keeps the per-pixel surface terms (normals,
    /// σ, validity, shadow) of the previous frame, and only where the clean depth changed are
    /// they recomputed: the changed columns with a pixel around them (the normals look one
    /// pixel to each side, up and down) and, with the shadow on, as far left as a change's
    /// shadow can reach.
    /// The output is bit for bit that of [`Self::apply`] with the same `rng`.
    ///
    /// The per-pixel loop runs on the widest vector unit the CPU has (AVX-512 or AVX2 on
    /// x86-64, found at run time); every variant gives the same bits as the portable one.
    pub fn apply_with(&self, clean: &DepthImage, rng: &mut impl Rng, buf: &mut NoiseBuffers) -> DepthImage {
        self.apply_on(clean, rng, buf, None, Kernel::best())
    }

    /// [`Self::apply_with`] on part of the frame, for a reader that looks at no other pixel (the
    /// detector's [`crate::perception::Detector::read_region`]): on row `v`, the columns
    /// `spans[v].0..spans[v].1` (rows past `spans`' end: none). Those pixels get the same bits
    /// as in the whole noisy frame of [`Self::apply_with`] with the same `rng`; every other
    /// pixel is 0 (invalid). Only the surface terms those pixels read are computed.
    pub fn apply_within(
        &self,
        clean: &DepthImage,
        rng: &mut impl Rng,
        buf: &mut NoiseBuffers,
        spans: &[(usize, usize)],
    ) -> DepthImage {
        self.apply_on(clean, rng, buf, Some(spans), Kernel::best())
    }

    /// [`Self::apply_within`] (`spans`; `None`: every pixel) with the per-pixel loop of `kernel`
    /// (a kernel the CPU lacks runs the portable loop).
    fn apply_on(
        &self,
        clean: &DepthImage,
        rng: &mut impl Rng,
        buf: &mut NoiseBuffers,
        spans: Option<&[(usize, usize)]>,
        kernel: Kernel,
    ) -> DepthImage {
        let (w, h) = (clean.width, clean.height);
        if clean.data.len() != w * h {
            return DepthImage::new(w, h);
        }
        let p = &self.params;
        let mut out = DepthImage::new(w, h);
        if w == 0 || h == 0 {
            return out;
        }
        let seed = rng.next_u64();
        let fresh =
            buf.prev.len() != w * h || buf.width != w || buf.model != Some(*self) || buf.spans.as_deref() != spans;
        buf.take_frame(self, clean, spans, fresh);
        let NoiseBuffers { lat, src, pad, ranges, .. } = buf;
        self.surface_terms(w, h, pad, lat, src, ranges);
        if p.shadow {
            self.shadow_into(clean, ranges, src);
        }
        let frame = Frame {
            w,
            h,
            lat: &buf.lat,
            src: &buf.src,
            nq: normal_cells(),
            quant: buf.quant.as_ref(),
            zmin: p.z_min_m as f32,
            zmax: p.z_max_m as f32,
            lateral: p.lateral,
            axial: p.axial,
        };
        frame.noise(kernel, seed, spans, &mut buf.pick, &mut buf.dev, &mut out.data);
        out
    }

    /// Per pixel of the `w`×`h` frame whose depth `pad` holds with a one-pixel invalid border
    /// (rows of `w + 2`, invalid = 0): the lateral σ in pixels (from the normal-vs-axis angle of
    /// that pixel) into `lat`, and `[z, σz]` of the pixel as a lateral source into `src` (`[0, 0]`
    /// where the depth is invalid or the incidence exceeds the limit; the shadow is applied
    /// separately). The same normals as [`Self::angles`], computed with cosines in f32. Only the
    /// columns `cols[v].0..cols[v].1` of each row `v` are written (rows past `cols`' end: none).
    ///
    /// The loop is plain Rust the compiler vectorises; on x86-64 with AVX2 it runs a copy
    /// compiled for 256-bit vectors (the same IEEE operations in the same order, so the same
    /// bits: the compiler neither fuses nor reorders float arithmetic).
    fn surface_terms(
        &self,
        w: usize,
        h: usize,
        pad: &[f32],
        lat: &mut [f32],
        src: &mut [[f32; 2]],
        cols: &[(usize, usize)],
    ) {
        #[cfg(target_arch = "x86_64")]
        if x86::has_avx512() {
            // SAFETY: the CPU has AVX2, AVX-512F, AVX-512DQ and AVX-512VL (checked at run time)
            return unsafe { self.surface_terms_avx512(w, h, pad, lat, src, cols) };
        }
        #[cfg(target_arch = "x86_64")]
        if x86::has_avx2() {
            // SAFETY: the CPU has AVX2 (checked at run time)
            return unsafe { self.surface_terms_avx2(w, h, pad, lat, src, cols) };
        }
        self.surface_terms_portable(w, h, pad, lat, src, cols)
    }

    /// [`Self::surface_terms`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn surface_terms_avx2(
        &self,
        w: usize,
        h: usize,
        pad: &[f32],
        lat: &mut [f32],
        src: &mut [[f32; 2]],
        cols: &[(usize, usize)],
    ) {
        self.surface_terms_portable(w, h, pad, lat, src, cols)
    }

    /// [`Self::surface_terms`] compiled for AVX-512.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl")]
    fn surface_terms_avx512(
        &self,
        w: usize,
        h: usize,
        pad: &[f32],
        lat: &mut [f32],
        src: &mut [[f32; 2]],
        cols: &[(usize, usize)],
    ) {
        self.surface_terms_portable(w, h, pad, lat, src, cols)
    }

    /// The loop of [`Self::surface_terms`], inlined into each of its compiled copies.
    #[inline(always)]
    fn surface_terms_portable(
        &self,
        w: usize,
        h: usize,
        pad: &[f32],
        lat: &mut [f32],
        src: &mut [[f32; 2]],
        cols: &[(usize, usize)],
    ) {
        let k = &self.intrinsics;
        let p = &self.params;
        let pw = w + 2;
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
        for (v, &(u0, u1)) in cols.iter().enumerate().take(h) {
            let (u0, u1) = (u0.min(w), u1.min(w));
            if u0 >= u1 {
                continue;
            }
            let yv = ((v as f64 - k.cy) / k.fy) as f32;
            let y_dn = ((v as f64 + 1.0 - k.cy) / k.fy) as f32;
            let up = &pad[v * pw + 1..v * pw + 1 + w];
            let mid = &pad[(v + 1) * pw..(v + 1) * pw + pw];
            let dn = &pad[(v + 2) * pw + 1..(v + 2) * pw + 1 + w];
            let (zl_row, zc_row, zr_row) = (&mid[..w], &mid[1..w + 1], &mid[2..w + 2]);
            let (x_row, xr_row) = (&xs[..w], &xs[1..w + 1]);
            let lat_row = &mut lat[v * w..(v + 1) * w];
            let src_row = &mut src[v * w..(v + 1) * w];
            for u in u0..u1 {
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

    /// How many columns left of the pixels that cast it a shadow can fall, at most `cap`: a
    /// pixel `u'` shadows `u < u'` only when `u' − u < fx·b/z'`, so `⌈fx·b/z_min⌉ + 1` for the
    /// casters' nearest valid depth `z_min` (m). `None` when `fx·b` is not positive (no bound).
    fn shadow_reach(&self, z_min: f32, cap: usize) -> Option<usize> {
        let fb = self.intrinsics.fx * self.params.baseline_m;
        if !(fb > 0.0) {
            return None;
        }
        let r = (fb / z_min as f64).ceil() + 1.0;
        Some(if r < cap as f64 { r as usize } else { cap })
    }

    /// Calls `mark(k)` for every shadowed pixel index `k` (see [`Self::shadow_mask`]).
    fn shadow_rows(&self, d: &DepthImage, mut mark: impl FnMut(usize)) {
        let w = d.width;
        for (v, row) in d.data.chunks_exact(w).enumerate() {
            self.shadow_row(row, 0, w, |u| mark(v * w + u));
        }
    }

    /// Calls `mark(u)` for every shadowed column `u` in `lo..hi` of one row of depth (and
    /// maybe for others at or right of `hi`).
    ///
    /// A pixel is shadowed by a pixel to its right whose projector column is smaller. A pixel
    /// `u'` beyond `hi + fx·b/z_min + 1` (z_min: the nearest valid depth from `hi` on) has a
    /// projector column above `hi`, which no pixel left of `hi` has, so the scan starts there.
    /// The projector columns of a block of pixels are computed ahead of the scan (divisions
    /// independent of each other, which the compiler vectorises), so that the scan, which
    /// carries the running minimum from pixel to pixel, only compares.
    #[inline(always)]
    fn shadow_row(&self, row: &[f32], lo: usize, hi: usize, mut mark: impl FnMut(usize)) {
        const BLOCK: usize = 64;
        let fb = self.intrinsics.fx * self.params.baseline_m;
        let (lo, hi) = (lo.min(row.len()), hi.min(row.len()));
        if lo >= hi {
            return;
        }
        let rest = row.len() - hi;
        let end = hi + self.shadow_reach(nearest_valid(&row[hi..]), rest).unwrap_or(rest);
        let mut min_up = f64::INFINITY;
        let (mut ups, mut valid) = ([0f64; BLOCK], [false; BLOCK]);
        // columns as exact i32 → f64 conversions (they vectorise; usize → f64 does not)
        let narrow = row.len() <= i32::MAX as usize;
        for (b, block) in row[lo..end].chunks(BLOCK).enumerate().rev() {
            let start = lo + b * BLOCK;
            let (ups, valid) = (&mut ups[..block.len()], &mut valid[..block.len()]);
            for (ok, &z) in valid.iter_mut().zip(block) {
                *ok = z.is_finite() && z > 0.0;
            }
            if narrow {
                for (i, (up, &z)) in ups.iter_mut().zip(block).enumerate() {
                    *up = (start + i) as i32 as f64 - fb / z as f64;
                }
            } else {
                for (i, (up, &z)) in ups.iter_mut().zip(block).enumerate() {
                    *up = (start + i) as f64 - fb / z as f64;
                }
            }
            for (i, (&ok, &up)) in valid.iter().zip(&*ups).enumerate().rev() {
                if !ok {
                    continue;
                }
                if up > min_up + 1e-6 {
                    mark(start + i);
                } else {
                    min_up = up;
                }
            }
        }
    }

    /// The shadow of `d` into `src` (`[0, 0]`) in the columns `cols[v].0..cols[v].1` of each row
    /// `v` (rows past `cols`' end: none).
    fn shadow_into(&self, d: &DepthImage, cols: &[(usize, usize)], src: &mut [[f32; 2]]) {
        #[cfg(target_arch = "x86_64")]
        if x86::has_avx2() {
            // SAFETY: the CPU has AVX2 (checked at run time)
            return unsafe { self.shadow_into_avx2(d, cols, src) };
        }
        self.shadow_into_portable(d, cols, src)
    }

    /// [`Self::shadow_into`] compiled for AVX2 (same operations, so the same marks).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn shadow_into_avx2(&self, d: &DepthImage, cols: &[(usize, usize)], src: &mut [[f32; 2]]) {
        self.shadow_into_portable(d, cols, src)
    }

    #[inline(always)]
    fn shadow_into_portable(&self, d: &DepthImage, cols: &[(usize, usize)], src: &mut [[f32; 2]]) {
        let w = d.width;
        for ((row, &(lo, hi)), out) in d.data.chunks_exact(w).zip(cols).zip(src.chunks_exact_mut(w)) {
            self.shadow_row(row, lo, hi, |u| out[u] = [0.0, 0.0]);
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
#[derive(Debug, Clone)]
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
/// Its state advances by a constant per output, so pixel `i` of a frame (row-major) gets the
/// output of state `seed + (i + 1)·γ` and the vector kernels can start it anywhere.
struct FrameRng(u64);

/// The SplitMix64 state increment γ.
const SPLITMIX_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;
/// The multipliers of the SplitMix64 output mix.
const SPLITMIX_M1: u64 = 0xBF58_476D_1CE4_E5B9;
const SPLITMIX_M2: u64 = 0x94D0_49BB_1331_11EB;

impl FrameRng {
    /// The generator whose next output is that of pixel `i` of the frame seeded with `seed`.
    fn at(seed: u64, i: usize) -> Self {
        Self(seed.wrapping_add((i as u64).wrapping_mul(SPLITMIX_GAMMA)))
    }

    #[inline(always)]
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(SPLITMIX_GAMMA);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(SPLITMIX_M1);
        z = (z ^ (z >> 27)).wrapping_mul(SPLITMIX_M2);
        z ^ (z >> 31)
    }
}

/// One frame's inputs to the per-pixel loop of [`KinectNoise::apply_with`].
struct Frame<'a> {
    w: usize,
    h: usize,
    /// Lateral σ per pixel, `w * h`.
    lat: &'a [f32],
    /// `[z, σz]` per pixel as a lateral source, `w * h`.
    src: &'a [[f32; 2]],
    /// [`normal_cells`].
    nq: &'a [f32],
    quant: Option<&'a Quantiser>,
    zmin: f32,
    zmax: f32,
    lateral: bool,
    axial: bool,
}

/// An implementation of the per-pixel loop. [`Kernel::Scalar`] is the definition; the vector
/// kernels do the same IEEE single operations in the same order in each lane (no fused
/// multiply-add, which rounds once instead of twice) and reproduce the saturating float → int
/// conversions of Rust's `as`, so they give the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
enum Kernel {
    /// Portable Rust, one pixel after the other.
    Scalar,
    /// Eight pixels a step in 256-bit AVX2 registers (64-bit products of the generator from
    /// 32-bit ones).
    Avx2,
    /// [`Kernel::Avx2`] with AVX-512's 64-bit lane products for the generator and one 512-bit
    /// gather of the eight `[z, σz]` pairs.
    Avx512,
}

impl Kernel {
    /// The fastest kernel this CPU runs.
    fn best() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if x86::has_avx512() {
                return Kernel::Avx512;
            }
            if x86::has_avx2() {
                return Kernel::Avx2;
            }
        }
        Kernel::Scalar
    }
}

impl Frame<'_> {
    /// The noisy frame into `out` (`w * h`, zeroed), with the generator seeded by `seed`:
    /// on every row `v` the columns `spans[v].0..spans[v].1` (`None`: every pixel), the others
    /// left as they are. `pick` and `dev` are scratch rows of at least `w`.
    fn noise(
        &self,
        kernel: Kernel,
        seed: u64,
        spans: Option<&[(usize, usize)]>,
        pick: &mut [u32],
        dev: &mut [f32],
        out: &mut [f32],
    ) {
        let w = self.w;
        for (v, row) in out.chunks_exact_mut(w).enumerate() {
            let (lo, hi) = match spans {
                Some(s) => s.get(v).map_or((0, 0), |&(a, b)| (a.min(w), b.min(w))),
                None => (0, w),
            };
            if lo >= hi {
                continue;
            }
            let row = &mut row[lo..hi];
            #[cfg(target_arch = "x86_64")]
            let done = x86::span(kernel, self, v, lo, seed, row, pick, dev);
            #[cfg(not(target_arch = "x86_64"))]
            let done = {
                let _ = kernel;
                0
            };
            let mut fr = FrameRng::at(seed, v * w + lo + done);
            self.scalar_span(v, lo + done, &mut fr, pick, dev, &mut row[done..]);
        }
    }

    /// The portable loop over the pixels `u0..u0 + out.len()` of row `v` (at most `w`) into
    /// `out` (zeroed), drawing from `fr` in pixel order.
    fn scalar_span(&self, v: usize, u0: usize, fr: &mut FrameRng, pick: &mut [u32], dev: &mut [f32], out: &mut [f32]) {
        const M: u64 = (1 << NORMAL_BITS) - 1;
        let (w, h, nq) = (self.w, self.h, self.nq);
        let (wi, hi) = (w as i32, h as i32);
        // first the source pixel and the axial deviate of every pixel (independent chains of
        // table loads and arithmetic), then the gathers, quantisation and stores
        let lat_row = &self.lat[v * w + u0..(v * w + u0 + out.len()).min((v + 1) * w)];
        for (i, ((kk, g), &s)) in pick.iter_mut().zip(dev.iter_mut()).zip(lat_row).enumerate() {
            let u = u0 + i;
            let r = fr.next_u64();
            let k0 = (v * w + u) as u32;
            // 1. lateral: sample a displaced neighbour of the clean frame
            *kk = if self.lateral {
                let du = nq[(r & M) as usize] * s;
                let dv = nq[((r >> NORMAL_BITS) & M) as usize] * s;
                let uu = u as i32 + round_shift(du);
                let vv = v as i32 + round_shift(dv);
                let inside = (uu as u32) < wi as u32 && (vv as u32) < hi as u32;
                if inside { vv as u32 * w as u32 + uu as u32 } else { k0 }
            } else {
                k0
            };
            *g = if self.axial { nq[((r >> (2 * NORMAL_BITS)) & M) as usize] } else { 0.0 };
        }
        for ((o, &kk), &g) in out.iter_mut().zip(&*pick).zip(&*dev) {
            let [z, sig] = self.src[kk as usize];
            // 2. axial, 3. disparity quantisation, 4. range
            let zn = z + g * sig;
            let zq = match self.quant {
                Some(q) => q.apply(zn),
                None => zn,
            };
            if z > 0.0 && zq >= self.zmin && zq <= self.zmax {
                *o = zq;
            }
        }
    }
}

/// The AVX2 and AVX-512 kernels of the per-pixel loop.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Frame, Kernel, MAX_SHIFT_PX, NORMAL_BITS, SPLITMIX_GAMMA, SPLITMIX_M1, SPLITMIX_M2};
    use std::arch::x86_64::*;

    pub(super) fn has_avx2() -> bool {
        is_x86_feature_detected!("avx2")
    }

    pub(super) fn has_avx512() -> bool {
        has_avx2()
            && is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512dq")
            && is_x86_feature_detected!("avx512vl")
    }

    /// Runs `kernel` over the leading multiple of 8 of the columns `u0..u0 + out.len()` of row
    /// `v` of `f` into `out`, the generator seeded with `seed`, `pick` and `dev` scratch of at
    /// least `w`; returns how many columns it did (0 for [`Kernel::Scalar`], a kernel the CPU
    /// lacks, or a frame too large for 32-bit lane indices).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn span(
        kernel: Kernel,
        f: &Frame,
        v: usize,
        u0: usize,
        seed: u64,
        out: &mut [f32],
        pick: &mut [u32],
        dev: &mut [f32],
    ) -> usize {
        let w = f.w;
        let n = w.saturating_mul(f.h);
        let table_ok = f.quant.is_none_or(|q| !q.table.is_empty() && q.table.len() < 1 << 24);
        let fits = n <= i32::MAX as usize
            && v < f.h
            && u0.checked_add(out.len()).is_some_and(|e| e <= w)
            && pick.len() >= w
            && dev.len() >= w
            && f.lat.len() == n
            && f.src.len() == n
            && f.nq.len() == 1 << NORMAL_BITS
            && table_ok;
        if !fits {
            return 0;
        }
        let done = out.len() / 8 * 8;
        let first = seed.wrapping_add(((v * w + u0 + 1) as u64).wrapping_mul(SPLITMIX_GAMMA));
        match kernel {
            // SAFETY: the CPU has AVX2 (checked at run time)
            Kernel::Avx2 if has_avx2() => unsafe { span_avx2(f, v, u0, first, &mut out[..done], pick, dev) },
            // SAFETY: the CPU has AVX2, AVX-512F, AVX-512DQ and AVX-512VL (checked at run time)
            Kernel::Avx512 if has_avx512() => unsafe { span_avx512(f, v, u0, first, &mut out[..done], pick, dev) },
            _ => return 0,
        }
        done
    }

    /// `x·c` modulo 2⁶⁴ in each 64-bit lane, from three 32 × 32 → 64-bit products.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn mul64_avx2(x: __m256i, c: u64) -> __m256i {
        let c_lo = _mm256_set1_epi64x(c as u32 as i64);
        let c_hi = _mm256_set1_epi64x((c >> 32) as i64);
        let ll = _mm256_mul_epu32(x, c_lo);
        let hl = _mm256_mul_epu32(_mm256_srli_epi64::<32>(x), c_lo);
        let lh = _mm256_mul_epu32(x, c_hi);
        _mm256_add_epi64(ll, _mm256_slli_epi64::<32>(_mm256_add_epi64(hl, lh)))
    }

    /// The SplitMix64 output mix of each 64-bit lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn mix_avx2(z: __m256i) -> __m256i {
        let z = mul64_avx2(_mm256_xor_si256(z, _mm256_srli_epi64::<30>(z)), SPLITMIX_M1);
        let z = mul64_avx2(_mm256_xor_si256(z, _mm256_srli_epi64::<27>(z)), SPLITMIX_M2);
        _mm256_xor_si256(z, _mm256_srli_epi64::<31>(z))
    }

    /// Eight consecutive generator outputs a step from two vectors of four states, as their low
    /// and high 32-bit halves with lane j = pixel j.
    struct Avx2Stream {
        /// States of pixels 0, 1, 4, 5 of the step (the order the half-extraction puts back).
        a: __m256i,
        /// States of pixels 2, 3, 6, 7.
        b: __m256i,
    }

    impl Avx2Stream {
        /// The stream whose first pixel has generator state `s`.
        #[inline]
        #[target_feature(enable = "avx2")]
        fn new(s: u64) -> Self {
            let at = |j: u64| s.wrapping_add(j.wrapping_mul(SPLITMIX_GAMMA)) as i64;
            Self { a: _mm256_set_epi64x(at(5), at(4), at(1), at(0)), b: _mm256_set_epi64x(at(7), at(6), at(3), at(2)) }
        }

        #[inline]
        #[target_feature(enable = "avx2")]
        fn next8(&mut self) -> (__m256i, __m256i) {
            let step = _mm256_set1_epi64x(SPLITMIX_GAMMA.wrapping_mul(8) as i64);
            let (ra, rb) = (_mm256_castsi256_ps(mix_avx2(self.a)), _mm256_castsi256_ps(mix_avx2(self.b)));
            self.a = _mm256_add_epi64(self.a, step);
            self.b = _mm256_add_epi64(self.b, step);
            // per 128-bit half: [a.q0, a.q1, b.q0, b.q1] of the low (high) 32-bit halves; a
            // shuffle moves bits unchanged, whatever they are as floats
            let lo = _mm256_shuffle_ps::<0b10_00_10_00>(ra, rb);
            let hi = _mm256_shuffle_ps::<0b11_01_11_01>(ra, rb);
            (_mm256_castps_si256(lo), _mm256_castps_si256(hi))
        }
    }

    /// Eight consecutive generator outputs a step from one vector of eight states, multiplied
    /// with AVX-512DQ's 64-bit lane product.
    struct Avx512Stream {
        s: __m512i,
    }

    impl Avx512Stream {
        #[inline]
        #[target_feature(enable = "avx512f")]
        fn new(s: u64) -> Self {
            let at = |j: u64| s.wrapping_add(j.wrapping_mul(SPLITMIX_GAMMA)) as i64;
            Self { s: _mm512_set_epi64(at(7), at(6), at(5), at(4), at(3), at(2), at(1), at(0)) }
        }

        #[inline]
        #[target_feature(enable = "avx512f,avx512dq")]
        fn next8(&mut self) -> (__m256i, __m256i) {
            let z = self.s;
            self.s = _mm512_add_epi64(z, _mm512_set1_epi64(SPLITMIX_GAMMA.wrapping_mul(8) as i64));
            let m1 = _mm512_set1_epi64(SPLITMIX_M1 as i64);
            let m2 = _mm512_set1_epi64(SPLITMIX_M2 as i64);
            let z = _mm512_mullo_epi64(_mm512_xor_si512(z, _mm512_srli_epi64::<30>(z)), m1);
            let z = _mm512_mullo_epi64(_mm512_xor_si512(z, _mm512_srli_epi64::<27>(z)), m2);
            let z = _mm512_xor_si512(z, _mm512_srli_epi64::<31>(z));
            (_mm512_cvtepi64_epi32(z), _mm512_cvtepi64_epi32(_mm512_srli_epi64::<32>(z)))
        }
    }

    /// [`super::round_shift`] in each lane: the clamp as `max(x, −16)` then `min(·, 16)` (x86's
    /// max returns its second operand for NaN, so NaN becomes −16 and the shift −16, as Rust's
    /// `NaN as i32 = 0` makes it), then a truncation of a value in [0.5, 32.5].
    #[inline]
    #[target_feature(enable = "avx2")]
    fn round_shift(x: __m256) -> __m256i {
        let c = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-MAX_SHIFT_PX)), _mm256_set1_ps(MAX_SHIFT_PX));
        let t = _mm256_cvttps_epi32(_mm256_add_ps(c, _mm256_set1_ps(MAX_SHIFT_PX + 0.5)));
        _mm256_sub_epi32(t, _mm256_set1_epi32(MAX_SHIFT_PX as i32))
    }

    /// `[z, σz]` of the eight pixels `kk` as a vector of z and one of σz, from 64-bit gathers
    /// of the pairs (half the element loads of gathering z and σz apart).
    ///
    /// # Safety
    /// Every lane of `kk` indexes `src`: `0 ≤ k < src.len()`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn gather_src_avx2(src: *const [f32; 2], kk: __m256i) -> (__m256, __m256) {
        let base = src.cast::<i64>();
        // SAFETY: the caller's
        let (a, b) = unsafe {
            let a = _mm256_i32gather_epi64::<8>(base, _mm256_castsi256_si128(kk));
            (a, _mm256_i32gather_epi64::<8>(base, _mm256_extracti128_si256::<1>(kk)))
        };
        // a holds pixels 0..4, b 4..8, z in the low and σz in the high half of each; the
        // shuffle gives pixels [0, 1, 4, 5, 2, 3, 6, 7] and the 64-bit permutation puts the
        // pairs of pixels in order (shuffles move bits unchanged)
        let (a, b) = (_mm256_castsi256_ps(a), _mm256_castsi256_ps(b));
        let order = |x: __m256| _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(x)));
        (order(_mm256_shuffle_ps::<0b10_00_10_00>(a, b)), order(_mm256_shuffle_ps::<0b11_01_11_01>(a, b)))
    }

    /// [`gather_src_avx2`] as one 512-bit gather of the eight pairs.
    ///
    /// # Safety
    /// Every lane of `kk` indexes `src`: `0 ≤ k < src.len()`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn gather_src_avx512(src: *const [f32; 2], kk: __m256i) -> (__m256, __m256) {
        // SAFETY: the caller's
        let pairs = unsafe { _mm512_i32gather_epi64::<8>(kk, src.cast::<i64>()) };
        let z = _mm512_cvtepi64_epi32(pairs);
        let sig = _mm512_cvtepi64_epi32(_mm512_srli_epi64::<32>(pairs));
        (_mm256_castsi256_ps(z), _mm256_castsi256_ps(sig))
    }

    /// The vector kernel of one row with the generator `$stream` and the source gather
    /// `$gather`, under the CPU features `$features`.
    macro_rules! vector_span {
        ($name:ident, $features:literal, $stream:ident, $gather:ident) => {
            /// Pixels `u0..u0 + out.len()` of row `v` (`out.len()` a multiple of 8, `u0 + out.len()`
            /// at most `w`), the first with generator state `first`; [`span`] has checked the
            /// sizes the loads rely on.
            #[target_feature(enable = $features)]
            fn $name(f: &Frame, v: usize, u0: usize, first: u64, out: &mut [f32], pick: &mut [u32], dev: &mut [f32]) {
                const M: i32 = (1 << NORMAL_BITS) - 1;
                let w = f.w;
                assert!(v < f.h && u0 + out.len() <= w && f.lat.len() == w * f.h && f.src.len() == w * f.h);
                assert!(f.nq.len() == 1 << NORMAL_BITS && w * f.h <= i32::MAX as usize);
                let mask = _mm256_set1_epi32(M);
                let iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
                let (wv, hv, none) =
                    (_mm256_set1_epi32(w as i32), _mm256_set1_epi32(f.h as i32), _mm256_set1_epi32(-1));
                let vrow = _mm256_set1_epi32(v as i32);
                let zero = _mm256_setzero_ps();
                let (zmin, zmax) = (_mm256_set1_ps(f.zmin), _mm256_set1_ps(f.zmax));
                let nq = f.nq.as_ptr();
                let src_ptr = f.src.as_ptr();
                let quant = f.quant.map(|q| {
                    assert!(!q.table.is_empty() && q.table.len() < 1 << 24);
                    (_mm256_set1_ps(q.fb_steps), q.table.as_ptr(), _mm256_set1_ps(q.table.len() as f32))
                });
                let mut st = $stream::new(first);
                let n = out.len();
                let (pick, dev) = (&mut pick[..n], &mut dev[..n]);
                // first the source pixel and the axial deviate of every pixel, then the gathers,
                // quantisation and stores: two short chains of dependent loads and arithmetic
                // that the core overlaps over more pixels than one long one
                for (c, (kc, gc)) in pick.chunks_exact_mut(8).zip(dev.chunks_exact_mut(8)).enumerate() {
                    let u = u0 + 8 * c;
                    let i0 = v * w + u;
                    let (lo, hi) = st.next8();
                    let k0 = _mm256_add_epi32(_mm256_set1_epi32(i0 as i32), iota);
                    // 1. lateral: the deviates of bits 0..12 and 12..24 scaled by σL
                    let kk = if f.lateral {
                        // SAFETY: i0 + 8 ≤ v·w + u0 + out.len() ≤ v·w + w ≤ lat.len()
                        let s = unsafe { _mm256_loadu_ps(f.lat.as_ptr().add(i0)) };
                        // SAFETY: the indices are masked to 0..2^NORMAL_BITS = nq.len()
                        let (n0, n1) = unsafe {
                            let n0 = _mm256_i32gather_ps::<4>(nq, _mm256_and_si256(lo, mask));
                            (n0, _mm256_i32gather_ps::<4>(nq, _mm256_and_si256(_mm256_srli_epi32::<12>(lo), mask)))
                        };
                        let uu = _mm256_add_epi32(
                            _mm256_add_epi32(_mm256_set1_epi32(u as i32), iota),
                            round_shift(_mm256_mul_ps(n0, s)),
                        );
                        let vv = _mm256_add_epi32(vrow, round_shift(_mm256_mul_ps(n1, s)));
                        // 0 ≤ uu < w and 0 ≤ vv < h (w, h ≤ i32::MAX)
                        let inside_u = _mm256_and_si256(_mm256_cmpgt_epi32(wv, uu), _mm256_cmpgt_epi32(uu, none));
                        let inside_v = _mm256_and_si256(_mm256_cmpgt_epi32(hv, vv), _mm256_cmpgt_epi32(vv, none));
                        let shifted = _mm256_add_epi32(_mm256_mullo_epi32(vv, wv), uu);
                        _mm256_blendv_epi8(k0, shifted, _mm256_and_si256(inside_u, inside_v))
                    } else {
                        k0
                    };
                    let g = if f.axial {
                        // bits 24..36 straddle the halves
                        let i2 = _mm256_and_si256(
                            _mm256_or_si256(_mm256_srli_epi32::<24>(lo), _mm256_slli_epi32::<8>(hi)),
                            mask,
                        );
                        // SAFETY: masked to 0..nq.len()
                        unsafe { _mm256_i32gather_ps::<4>(nq, i2) }
                    } else {
                        zero
                    };
                    // SAFETY: kc and gc are chunks of 8
                    unsafe {
                        _mm256_storeu_si256(kc.as_mut_ptr().cast(), kk);
                        _mm256_storeu_ps(gc.as_mut_ptr(), g);
                    }
                }
                for ((o, kc), gc) in out.chunks_exact_mut(8).zip(pick.chunks_exact(8)).zip(dev.chunks_exact(8)) {
                    // SAFETY: kc and gc are chunks of 8
                    let (kk, g) = unsafe { (_mm256_loadu_si256(kc.as_ptr().cast()), _mm256_loadu_ps(gc.as_ptr())) };
                    // SAFETY: every lane of kk is a pixel index in 0..w·h = src.len() (stage 1)
                    let (z, sig) = unsafe { $gather(src_ptr, kk) };
                    // 2. axial
                    let zn = _mm256_add_ps(z, _mm256_mul_ps(g, sig));
                    // 3. disparity quantisation (Quantiser::apply)
                    let zq = match quant {
                        Some((fb_steps, table, len)) => {
                            let pos = _mm256_cmp_ps::<_CMP_GT_OQ>(zn, zero);
                            let t = _mm256_add_ps(_mm256_div_ps(fb_steps, zn), _mm256_set1_ps(0.5));
                            // `t as usize` < len: t < len, or t NaN (→ 0)
                            let in_table = _mm256_cmp_ps::<_CMP_NGE_UQ>(t, len);
                            // t ≤ 0 and NaN → 0, as `as usize` saturates; the others in [0, len)
                            let ti = _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(t, zero), in_table), t);
                            // SAFETY: 0 ≤ ti < len = table.len(), so its truncation indexes the table
                            let mut zq = unsafe { _mm256_i32gather_ps::<4>(table, _mm256_cvttps_epi32(ti)) };
                            let beyond = _mm256_andnot_ps(in_table, pos);
                            if _mm256_movemask_ps(beyond) != 0 {
                                // `fb_steps / q as f32` with q = `t as usize`: t ≥ len here; q
                                // is t's truncation (a float already) below 2⁶⁴, and usize::MAX,
                                // which rounds to 2⁶⁴, from there on (∞ included)
                                let q = _mm256_round_ps::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(t);
                                let q = _mm256_min_ps(q, _mm256_set1_ps(18_446_744_073_709_551_616.0));
                                zq = _mm256_blendv_ps(zq, _mm256_div_ps(fb_steps, q), beyond);
                            }
                            _mm256_and_ps(pos, zq)
                        }
                        None => zn,
                    };
                    // 4. range
                    let keep = _mm256_and_ps(
                        _mm256_cmp_ps::<_CMP_GT_OQ>(z, zero),
                        _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(zq, zmin), _mm256_cmp_ps::<_CMP_LE_OQ>(zq, zmax)),
                    );
                    // SAFETY: o is a chunk of 8 floats
                    unsafe { _mm256_storeu_ps(o.as_mut_ptr(), _mm256_and_ps(keep, zq)) };
                }
            }
        };
    }

    vector_span!(span_avx2, "avx2", Avx2Stream, gather_src_avx2);
    vector_span!(span_avx512, "avx2,avx512f,avx512dq,avx512vl", Avx512Stream, gather_src_avx512);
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
        let mut buf = NoiseBuffers::default();
        buf.take_frame(&n, &d, None, true);
        n.surface_terms(d.width, d.height, &buf.pad, &mut buf.lat, &mut buf.src, &buf.ranges);
        let (lat, src) = (&buf.lat, &buf.src);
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

    /// The kernels this CPU runs (the scalar one everywhere).
    fn kernels() -> Vec<Kernel> {
        let mut k = vec![Kernel::Scalar];
        #[cfg(target_arch = "x86_64")]
        {
            if x86::has_avx2() {
                k.push(Kernel::Avx2);
            }
            if x86::has_avx512() {
                k.push(Kernel::Avx512);
            }
        }
        k
    }

    /// Depths no renderer gives but a frame may hold, and the edges of the valid range.
    const ODD_DEPTHS: [f32; 20] = [
        0.0,
        -0.0,
        f32::NAN,
        -f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        -1.0,
        f32::MAX,
        f32::MIN_POSITIVE,
        1e-45,
        1e-30,
        1e-3,
        0.1,
        0.3,
        0.499_999,
        0.5,
        4.0,
        4.000_001,
        100.0,
        1e30,
    ];

    /// A `w`×`h` frame: a tilted plane with a step, boxes in front, and ~4 % odd depths.
    fn synthetic(w: usize, h: usize, rng: &mut rand_chacha::ChaCha8Rng) -> DepthImage {
        let z0 = rng.random_range(0.3f32..4.5);
        let (gu, gv) = (rng.random_range(-0.02f32..0.02), rng.random_range(-0.02f32..0.02));
        let step = (rng.random_range(0..w), rng.random_range(-0.5f32..0.5));
        let boxes: Vec<_> = (0..3)
            .map(|_| {
                let (u0, v0) = (rng.random_range(0..w), rng.random_range(0..h));
                (
                    u0..u0 + rng.random_range(1..=w / 2 + 1),
                    v0..v0 + rng.random_range(1..=h / 2 + 1),
                    rng.random_range(0.4f32..3.0),
                )
            })
            .collect();
        let mut d = DepthImage::new(w, h);
        for v in 0..h {
            for u in 0..w {
                let mut z = z0 + gu * u as f32 + gv * v as f32 + if u >= step.0 { step.1 } else { 0.0 };
                for (us, vs, zb) in &boxes {
                    if us.contains(&u) && vs.contains(&v) {
                        z = z.min(*zb);
                    }
                }
                if rng.random_range(0..25) == 0 {
                    z = ODD_DEPTHS[rng.random_range(0..ODD_DEPTHS.len())];
                }
                d.data[v * w + u] = z;
            }
        }
        d
    }

    /// The next frame of a sequence: unchanged, a few rows touched (new depths, odd depths, or
    /// only the bits of a NaN or a zero's sign, to the row's end or in its middle, where a
    /// nearer depth casts a new shadow to its left), or a new frame.
    fn next_frame(d: &DepthImage, rng: &mut rand_chacha::ChaCha8Rng) -> DepthImage {
        let (w, h) = (d.width, d.height);
        let mut e = d.clone();
        match rng.random_range(0..8) {
            0 => {}
            6 | 7 => {
                for _ in 0..rng.random_range(1..4) {
                    let (v, a) = (rng.random_range(0..h), rng.random_range(0..w));
                    let b = rng.random_range(a..=w.min(a + 12));
                    let near = rng.random_range(0.45f32..1.2);
                    for u in a..b {
                        e.data[v * w + u] = if rng.random_range(0..6) == 0 {
                            ODD_DEPTHS[rng.random_range(0..ODD_DEPTHS.len())]
                        } else {
                            near
                        };
                    }
                }
            }
            1 => return synthetic(w, h, rng),
            2 => {
                let (u, v) = (rng.random_range(0..w), rng.random_range(0..h));
                let z = &mut e.data[v * w + u];
                *z = if z.is_nan() { f32::from_bits(z.to_bits() ^ 1) } else { f32::from_bits(z.to_bits() ^ (1 << 31)) };
            }
            _ => {
                for _ in 0..rng.random_range(1..4) {
                    let v = rng.random_range(0..h);
                    for u in rng.random_range(0..w)..w {
                        let z = &mut e.data[v * w + u];
                        *z = if rng.random_range(0..4) == 0 {
                            ODD_DEPTHS[rng.random_range(0..ODD_DEPTHS.len())]
                        } else {
                            *z + rng.random_range(-0.05f32..0.05)
                        };
                    }
                }
            }
        }
        e
    }

    /// Spans for a `w`×`h` frame: empty rows, whole rows, spans that run past the row's end or
    /// start past it, and spans of every length and start (so every remainder mod 8).
    fn odd_spans(w: usize, h: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<(usize, usize)> {
        (0..h.saturating_sub(rng.random_range(0..3)))
            .map(|_| match rng.random_range(0..8) {
                0 => (0, 0),
                1 => (0, w),
                2 => (rng.random_range(0..=w), w + rng.random_range(1..5)),
                3 => (w + 1, w + 3),
                4 => (5.min(w), 2.min(w)),
                _ => {
                    let a = rng.random_range(0..=w);
                    (a, rng.random_range(a..=w))
                }
            })
            .collect()
    }

    /// Runs `frames` through the reference and through every kernel (each with buffers kept
    /// across the frames, as a camera stream does) and asserts equal bits, pixel for pixel; then
    /// each kernel on a part of the frame ([`KinectNoise::apply_within`], with buffers that
    /// served the whole frame before): the same bits there, 0 everywhere else.
    fn assert_kernels_match(n: &KinectNoise, frames: &[DepthImage], seed: u64, what: &str) {
        let mut want = Vec::new();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut rb = reference::Buffers::default();
        for d in frames {
            want.push(reference::apply_with(n, d, &mut rng, &mut rb));
        }
        for kernel in kernels() {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut buf = NoiseBuffers::default();
            for (f, (d, want)) in frames.iter().zip(&want).enumerate() {
                let got = n.apply_on(d, &mut rng, &mut buf, None, kernel);
                assert_eq!((got.width, got.height), (want.width, want.height));
                let bad: Vec<_> =
                    (0..want.data.len()).filter(|&i| got.data[i].to_bits() != want.data[i].to_bits()).collect();
                assert!(
                    bad.is_empty(),
                    "{what}, seed {seed}, frame {f}, {kernel:?}: {} pixels differ, first {:?}: {} vs {}",
                    bad.len(),
                    bad.first(),
                    got.data[bad[0]],
                    want.data[bad[0]]
                );
            }
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut pick = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5ba5);
            let (w, h) = frames.first().map_or((0, 0), |d| (d.width, d.height));
            let spans = odd_spans(w, h, &mut pick);
            let inside = |i: usize| spans.get(i / w.max(1)).is_some_and(|&(a, b)| (a..b).contains(&(i % w.max(1))));
            for (f, (d, want)) in frames.iter().zip(&want).enumerate() {
                let got = n.apply_on(d, &mut rng, &mut buf, Some(&spans), kernel);
                assert_eq!((got.width, got.height), (want.width, want.height));
                let bad: Vec<_> = (0..want.data.len())
                    .filter(|&i| got.data[i].to_bits() != if inside(i) { want.data[i].to_bits() } else { 0 })
                    .collect();
                assert!(
                    bad.is_empty(),
                    "{what}, within spans, seed {seed}, frame {f}, {kernel:?}: {} pixels differ, first {:?}",
                    bad.len(),
                    bad.first()
                );
            }
        }
    }

    /// Parameter sets that take every branch of the per-pixel loop, including quantiser tables
    /// that are empty but for 0, steps that send most depths past the table, and NaN steps.
    fn odd_params() -> Vec<KinectNoiseParams> {
        let d = KinectNoiseParams::default();
        vec![
            d,
            KinectNoiseParams { lateral: false, ..d },
            KinectNoiseParams { axial: false, ..d },
            KinectNoiseParams { quantise: false, ..d },
            KinectNoiseParams { shadow: false, ..d },
            KinectNoiseParams { lateral: false, axial: false, quantise: false, shadow: false, ..d },
            KinectNoiseParams { z_min_m: 0.0, z_max_m: f64::INFINITY, max_incidence_deg: 90.0, ..d },
            KinectNoiseParams { z_min_m: -1.0, quantise: false, max_incidence_deg: -1.0, ..d },
            KinectNoiseParams { disparity_step_px: 2.0, z_min_m: 5.0, z_max_m: 1e9, ..d },
            KinectNoiseParams { disparity_step_px: -0.125, z_min_m: -10.0, ..d },
            KinectNoiseParams { disparity_step_px: 0.0, z_max_m: f64::INFINITY, ..d },
            KinectNoiseParams { disparity_step_px: f64::NAN, z_min_m: 0.0, ..d },
            KinectNoiseParams { baseline_m: 0.0, z_min_m: 0.0, ..d },
        ]
    }

    #[test]
    fn kernels_match_the_reference_on_full_frames() {
        // the camera's frame size: the busy scene and synthetic frames with odd depths, in
        // sequences where rows change, stay, or change only in bits that compare equal
        let k = kinect_depth_intrinsics();
        let n = KinectNoise::new(KinectNoiseParams::default(), k);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(77);
        let mut frames = vec![busy_scene()];
        for _ in 0..7 {
            let next = next_frame(&frames[frames.len() - 1], &mut rng);
            frames.push(next);
        }
        frames.push(synthetic(k.width, k.height, &mut rng));
        frames.push(next_frame(&frames[frames.len() - 1], &mut rng));
        for seed in [1, 2, 0xDEAD_BEEF] {
            assert_kernels_match(&n, &frames, seed, "320×240");
        }
    }

    #[test]
    fn kernels_match_the_reference_on_odd_sizes_and_parameters() {
        let sizes = [
            (1, 1),
            (3, 2),
            (2, 3),
            (7, 1),
            (1, 9),
            (8, 1),
            (8, 8),
            (9, 4),
            (13, 7),
            (16, 3),
            (17, 16),
            (33, 5),
            (40, 30),
            (130, 3),
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (i, p) in odd_params().into_iter().enumerate() {
            for &(w, h) in &sizes {
                // a long focal length makes σL several pixels, so shifts leave the frame and
                // reach the ±16-px clamp
                for focal in [287.9, 5000.0] {
                    let n = KinectNoise::new(p, Intrinsics::centred(w, h, focal));
                    let mut frames = vec![synthetic(w, h, &mut rng)];
                    for _ in 0..5 {
                        let next = next_frame(&frames[frames.len() - 1], &mut rng);
                        frames.push(next);
                    }
                    for seed in [i as u64, u64::MAX - i as u64] {
                        assert_kernels_match(&n, &frames, seed, &format!("params {i}, {w}×{h}, f {focal}"));
                    }
                }
            }
        }
    }

    #[test]
    fn kernels_match_scalar_on_arbitrary_surface_terms() {
        // terms no clean frame yields (NaN, infinite, negative and huge σ and depths) straight
        // into the per-pixel loop, with each quantiser
        let odd = [
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            -3.0,
            1e-40,
            1e-30,
            f32::MAX,
            1e20,
            40.0,
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let pick = |rng: &mut rand_chacha::ChaCha8Rng, lo: f32, hi: f32| {
            if rng.random_range(0..6) == 0 { odd[rng.random_range(0..odd.len())] } else { rng.random_range(lo..hi) }
        };
        for (i, p) in odd_params().into_iter().enumerate() {
            let n = KinectNoise::new(p, kinect_depth_intrinsics());
            let quant = p.quantise.then(|| Quantiser::new(&n));
            for (w, h) in [(1, 1), (5, 3), (8, 2), (31, 9), (64, 4), (48, 40)] {
                let lat: Vec<f32> = (0..w * h).map(|_| pick(&mut rng, 0.0, 20.0)).collect();
                let src: Vec<[f32; 2]> =
                    (0..w * h).map(|_| [pick(&mut rng, -0.5, 5.0), pick(&mut rng, 0.0, 0.5)]).collect();
                let frame = Frame {
                    w,
                    h,
                    lat: &lat,
                    src: &src,
                    nq: normal_cells(),
                    quant: quant.as_ref(),
                    zmin: p.z_min_m as f32,
                    zmax: p.z_max_m as f32,
                    lateral: p.lateral,
                    axial: p.axial,
                };
                let run = |kernel: Kernel, seed: u64| {
                    let mut out = vec![0f32; w * h];
                    frame.noise(kernel, seed, None, &mut vec![0; w], &mut vec![0.0; w], &mut out);
                    out
                };
                for seed in [3, 1 << 63, i as u64 * 0x1234_5678_9ABC] {
                    let want = run(Kernel::Scalar, seed);
                    for kernel in kernels() {
                        let got = run(kernel, seed);
                        let same = got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits());
                        assert!(same, "params {i}, {w}×{h}, seed {seed}, {kernel:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn compiled_copies_of_the_surface_terms_and_shadow_agree() {
        // the portable copies (what a CPU without AVX2 runs) against every copy this CPU runs
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for (w, h) in [(1, 1), (9, 4), (130, 3), (320, 240)] {
            let n = KinectNoise::new(KinectNoiseParams::default(), Intrinsics::centred(w, h, 287.9));
            let d = if w == 320 { busy_scene() } else { synthetic(w, h, &mut rng) };
            let mut buf = NoiseBuffers::default();
            buf.take_frame(&n, &d, None, true);
            let terms = |kernel: Kernel| {
                let (mut lat, mut src) = (vec![0f32; w * h], vec![[0f32; 2]; w * h]);
                let (pad, cols) = (&buf.pad, &buf.ranges);
                match kernel {
                    Kernel::Scalar => {
                        n.surface_terms_portable(w, h, pad, &mut lat, &mut src, cols);
                        n.shadow_into_portable(&d, cols, &mut src);
                    }
                    // SAFETY: kernels() lists only the kernels the CPU has
                    #[cfg(target_arch = "x86_64")]
                    Kernel::Avx2 => unsafe {
                        n.surface_terms_avx2(w, h, pad, &mut lat, &mut src, cols);
                        n.shadow_into_avx2(&d, cols, &mut src);
                    },
                    // SAFETY: as above
                    #[cfg(target_arch = "x86_64")]
                    Kernel::Avx512 => unsafe {
                        n.surface_terms_avx512(w, h, pad, &mut lat, &mut src, cols);
                        n.shadow_into_avx2(&d, cols, &mut src);
                    },
                    #[cfg(not(target_arch = "x86_64"))]
                    _ => unreachable!(),
                }
                let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                (bits(&lat), bits(src.as_flattened()))
            };
            let want = terms(Kernel::Scalar);
            for kernel in kernels() {
                let got = terms(kernel);
                assert_eq!(got.0, want.0, "{w}×{h}, {kernel:?}: σL");
                assert_eq!(got.1, want.1, "{w}×{h}, {kernel:?}: [z, σz]");
            }
        }
    }

    #[test]
    fn scalar_kernel_is_the_splitmix_stream_in_pixel_order() {
        // the vector kernels start the generator at any pixel: FrameRng::at(seed, i) must be
        // the state after i draws
        let mut fr = FrameRng(42);
        for i in 0..100 {
            let mut at = FrameRng::at(42, i);
            assert_eq!(at.next_u64(), fr.next_u64(), "pixel {i}");
        }
    }

    /// The per-frame noise as first written (one pass per frame, scalar, fresh buffers each
    /// frame), kept verbatim as the definition the optimised paths must reproduce bit for bit.
    mod reference {
        use super::super::*;

        /// The terms kept between frames.
        #[derive(Default)]
        pub(super) struct Buffers {
            model: Option<KinectNoise>,
            width: usize,
            prev: Vec<f32>,
            lat: Vec<f32>,
            src: Vec<[f32; 2]>,
        }

        pub(super) fn apply_with(
            n: &KinectNoise,
            clean: &DepthImage,
            rng: &mut impl Rng,
            buf: &mut Buffers,
        ) -> DepthImage {
            let (w, h) = (clean.width, clean.height);
            if clean.data.len() != w * h {
                return DepthImage::new(w, h);
            }
            let p = &n.params;
            let mut out = DepthImage::new(w, h);
            if w == 0 || h == 0 {
                return out;
            }
            let mut fr = FrameRng(rng.next_u64());
            let fresh = buf.prev.len() != w * h || buf.width != w || buf.model != Some(*n);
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
                buf.model = Some(*n);
            }
            buf.prev.clear();
            buf.prev.extend_from_slice(&clean.data);
            let Buffers { lat, src, .. } = buf;
            surface_terms(n, clean, lat, src, &dirty);
            if p.shadow {
                for (v, row) in clean.data.chunks_exact(w).enumerate() {
                    if dirty[v] {
                        shadow_row(n, row, |u| src[v * w + u] = [0.0, 0.0]);
                    }
                }
            }
            let (lat, src) = (&buf.lat, &buf.src);
            let quant = p.quantise.then(|| Quantiser::new(n));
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

        /// Calls `mark(u)` for every shadowed column `u` of one row of depth.
        fn shadow_row(n: &KinectNoise, row: &[f32], mut mark: impl FnMut(usize)) {
            let fb = n.intrinsics.fx * n.params.baseline_m;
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

        /// Per pixel of `d`: the lateral σ in pixels of `d` (from the normal-vs-axis angle of that
        /// pixel) into `lat`, and `[z, σz]` of the pixel as a lateral source into `src` (`[0, 0]`
        /// where the depth is invalid or the incidence exceeds the limit; the shadow is applied
        /// separately). The same normals as [`Self::angles`], computed with cosines in f32. Only the
        /// rows `v` with `rows[v]` are written.
        fn surface_terms(n: &KinectNoise, d: &DepthImage, lat: &mut [f32], src: &mut [[f32; 2]], rows: &[bool]) {
            let k = &n.intrinsics;
            let p = &n.params;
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
                    let n =
                        [tu[1] * tv[2] - tu[2] * tv[1], tu[2] * tv[0] - tu[0] * tv[2], tu[0] * tv[1] - tu[1] * tv[0]];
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
    }
}
