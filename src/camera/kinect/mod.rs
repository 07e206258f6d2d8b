//! Kinect v1 depth noise on clean rendered frames (shared HARDWARE.md §3.3–3.5, Nguyen et al.
//! 2012): per pixel, in this order, a lateral shift (the pixel samples a neighbour displaced by
//! N(0, σL)), an axial Gaussian N(0, σz), the disparity rounded to 1/8 px, and invalidation (0)
//! outside 0.5–4.0 m, beyond 80° incidence and in the projector's shadow (projector 0.075 m along
//! +x of the optical frame). Normals and shadow come from the clean frame; pixels are independent
//! (the sensor's 9×9 correlation window is not modelled). Planar depth in metres, pixels u right,
//! v down.
//!
//! `model`: the equations; `surface`: the per-pixel surface terms and their cache between
//! frames; `shadow`: the projector's shadow; `rng`: the per-frame random stream; `pixel`: the
//! per-pixel loop; `x86`: its vector kernels.

mod frame;
mod model;
mod pixel;
mod rng;
mod shadow;
mod surface;
#[cfg(target_arch = "x86_64")]
mod x86;

#[cfg(test)]
mod kernel_tests;
#[cfg(test)]
mod tests;

pub use model::{KinectNoiseParams, sigma_axial, sigma_lateral_px640};
pub use surface::NoiseBuffers;

use super::image::DepthImage;
use super::intrinsics::Intrinsics;
use frame::{Frame, Kernel};
use model::MAX_SHIFT_PX;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Errors of the noise model's configuration.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KinectNoiseError {
    /// A noise name that is none of [`NoiseKind`]'s.
    #[error("unknown noise `{name}` (kinect or none)")]
    UnknownKind {
        /// The name given.
        name: String,
    },
}

/// Which noise a simulated Kinect frame gets (scenario and spec files: `noise = "kinect"` or
/// `"none"`; the command line: `--noise kinect|none`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NoiseKind {
    /// The full Kinect v1 model ([`KinectNoise`] with default parameters).
    #[default]
    Kinect,
    /// The renderer's exact depth.
    None,
}

impl NoiseKind {
    /// Every kind, in the order of the names' documentation.
    pub const ALL: [NoiseKind; 2] = [NoiseKind::Kinect, NoiseKind::None];

    /// The kind's name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            NoiseKind::Kinect => "kinect",
            NoiseKind::None => "none",
        }
    }
}

impl std::fmt::Display for NoiseKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for NoiseKind {
    type Err = KinectNoiseError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| KinectNoiseError::UnknownKind { name: s.into() })
    }
}

/// The clean pixels a part of the noisy frame is made from ([`KinectNoise::clean_support`]):
/// the columns `u0..u1` of the rows `v0..v1` (row 0 at the top), and to their right every pixel
/// that can shade one of them (a pixel at depth z shades `shadow_px_m / z` columns to its left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CleanSupport {
    /// First column.
    pub u0: usize,
    /// One past the last column.
    pub u1: usize,
    /// First row.
    pub v0: usize,
    /// One past the last row.
    pub v1: usize,
    /// `fx·b`, px·m (0: no shadow).
    pub shadow_px_m: f64,
}

/// A simulated Kinect v1 depth sensor applied to clean rendered frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectNoise {
    /// Model parameters.
    pub params: KinectNoiseParams,
    /// Intrinsics of the frames it is applied to.
    pub intrinsics: Intrinsics,
}

impl KinectNoise {
    /// The model for frames with intrinsics `k`.
    pub fn new(params: KinectNoiseParams, k: Intrinsics) -> Self {
        Self { params, intrinsics: k }
    }

    /// A noisy frame from a clean rendered frame (same size). Invalid input pixels stay invalid.
    ///
    /// Deterministic in `rng`: it draws one `u64` from it to seed a fast per-frame generator
    /// (SplitMix64) whose every output gives one pixel its three standard normal deviates
    /// (lateral u, lateral v, axial).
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
    /// detector's read region): on row `v`, the columns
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

    /// The clean pixels [`Self::apply_within`] reads for the output `spans` of a `w`×`h` frame:
    /// those of the rectangle it returns, and to its right the pixels whose projector shadow can
    /// fall on one of them. The rectangle is the spans' bounding box grown by the largest lateral
    /// shift ([`MAX_SHIFT_PX`]: a pixel's lateral source) and one pixel more (the normals of those
    /// sources look one pixel to each side, up and down); the shadow's reach is `fx·b` px·m (a
    /// pixel at depth z shades at most `fx·b/z` columns to its left, on its own row; 0 with the
    /// shadow off). `None` when the spans hold no pixel.
    pub fn clean_support(&self, spans: &[(usize, usize)], w: usize, h: usize) -> Option<CleanSupport> {
        let grow = MAX_SHIFT_PX as usize + 1;
        let (u0, u1, v0, v1) = super::image::span_bounds(spans, w, h)?;
        let fb = self.intrinsics.fx * self.params.baseline_m;
        Some(CleanSupport {
            u0: u0.saturating_sub(grow),
            u1: (u1 + grow).min(w),
            v0: v0.saturating_sub(grow),
            v1: (v1 + grow).min(h),
            shadow_px_m: if self.params.shadow && fb > 0.0 { fb } else { 0.0 },
        })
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
        let fresh = buf.stale(self, w, h, spans);
        buf.take_frame(self, clean, spans, fresh);
        let NoiseBuffers { lat, src, pad, ranges, .. } = buf;
        self.surface_terms(w, h, pad, lat, src, ranges);
        if p.shadow {
            self.shadow_into(clean, ranges, src);
        }
        let frame = Frame {
            w,
            h,
            seed,
            lat: &buf.lat,
            src: &buf.src,
            nq: rng::normal_cells(),
            quant: buf.quant.as_ref(),
            zmin: p.z_min_m as f32,
            zmax: p.z_max_m as f32,
            lateral: p.lateral,
            axial: p.axial,
        };
        frame.noise(kernel, spans, &mut buf.scratch, &mut out.data);
        out
    }
}
