//! Off-screen rendering through EGL: the 320×240 depth frame and a 640×480 colour frame (the RGB
//! camera, or the depth camera's own image for calibration). Depth is planar z in metres,
//! `z = near / (1 − d·(1 − near/far))` from the depth-buffer value d (mujoco-rs's `MjRenderer`
//! convention, pinned by tests/it/render.rs), row 0 at the top, 0 where nothing is hit.
//!
//! Rule: the depth frame is `MjRenderer`'s, bit for bit (the unit test below holds it to that),
//! for less work: MuJoCo's segmentation pass into a buffer of exactly 320×240, only the geoms
//! that write depth and can reach the view, the geoms welded to the world drawn once and merged
//! by minimum, and the previous frame returned while the moving geoms are drawn as before.
//! llvmpipe's thread count: [`LP_NUM_THREADS`].

use super::SimError;
use crate::camera::{DepthImage, RgbImage};
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::{MjRenderer, RendererError};
use std::sync::Once;

pub(super) const DEPTH_W: usize = 320;
pub(super) const DEPTH_H: usize = 240;
pub(super) const RGB_W: usize = 640;
pub(super) const RGB_H: usize = 480;

/// Extra geom slots of the depth scene beyond the model's geoms (decorations, sites).
const EXTRA_GEOMS: usize = 100;

#[derive(Default)]
pub(super) struct Renderers {
    depth: Option<DepthRenderer>,
    verify: bool,
    rgb: Option<MjRenderer>,
    rgb_cam: Option<usize>,
}

fn map_build_error(e: RendererError) -> SimError {
    match e {
        RendererError::GlutinError(g) => {
            let why = egl_failure(g.raw_code(), loads);
            SimError::NoEgl { message: g.to_string(), why }
        }
        other => SimError::Render { message: other.to_string() },
    }
}

/// EGL's error code for a context or surface that cannot be made current on this thread.
const EGL_BAD_ACCESS: i64 = 0x3002;

/// What EGL's failure to give a context means, from its error code and from whether the
/// libraries load (`loads` names the `dlopen` error): the Debian packages are named only for a
/// library that is missing.
fn egl_failure(raw_code: Option<i64>, loads: impl Fn(&str) -> Result<(), String>) -> String {
    if let Err(e) = loads("libEGL.so.1") {
        return format!(
            "libEGL.so.1 cannot be loaded ({e}): install the Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri (scripts/setup does)"
        );
    }
    if raw_code == Some(EGL_BAD_ACCESS) {
        return "EGL_BAD_ACCESS: this thread already has an OpenGL context current through GLX (a window's), \
                and libglvnd binds a thread to one window system at a time; render off-screen on a thread \
                without a window's context (as `clean --viewer` does)"
            .into();
    }
    if let Err(e) = loads("libEGL_mesa.so.0") {
        return format!(
            "libEGL.so.1 loads, but Mesa's EGL (the software device that needs no GPU) cannot be loaded ({e}): \
             install the Debian packages libegl-mesa0 libgl1-mesa-dri (scripts/setup does)"
        );
    }
    "libEGL.so.1 and Mesa's EGL load, but none of EGL's devices gave a context (EGL_LOG_LEVEL=debug prints Mesa's reasons)"
        .into()
}

/// Whether the shared library `name` loads; the loader's message when it does not.
fn loads(name: &str) -> Result<(), String> {
    let c_name = std::ffi::CString::new(name).map_err(|e| e.to_string())?;
    // SAFETY: dlopen/dlclose on a NUL-terminated name; the handle is closed at once, and
    // dlerror's message is copied before any other dl call.
    unsafe {
        let handle = libc::dlopen(c_name.as_ptr(), libc::RTLD_LAZY | libc::RTLD_LOCAL);
        if handle.is_null() {
            let e = libc::dlerror();
            return Err(if e.is_null() {
                "unknown error".into()
            } else {
                std::ffi::CStr::from_ptr(e).to_string_lossy().into_owned()
            });
        }
        libc::dlclose(handle);
    }
    Ok(())
}

fn render_error(e: impl std::fmt::Display) -> SimError {
    SimError::Render { message: e.to_string() }
}

static LP_THREADS: Once = Once::new();

/// llvmpipe's rasteriser thread count when the environment does not set `LP_NUM_THREADS`:
/// 0 = rasterise in the rendering thread itself. Measured on the 2-core machines (shared, load
/// 5–6, paired frames in one process): the depth frame took 3.5 ms of CPU and 4.4 ms wall with 0
/// threads against 4.0 ms CPU and 5.6 ms wall with Mesa's default (one thread per core): a frame
/// is too small to pay for handing tiles to worker threads that must first get a core, and the
/// closed loop's budget is CPU time on one core (trial workers already use the others).
const LP_NUM_THREADS: &str = "0";

/// Sets `LP_NUM_THREADS` for this process unless the user set it. Mesa reads it once, when the
/// first EGL display is initialised, so it must be set before the first renderer is built; it
/// cannot be passed any other way, and it is set here rather than in a documented command.
pub(super) fn set_llvmpipe_threads() {
    LP_THREADS.call_once(|| {
        if std::env::var_os("LP_NUM_THREADS").is_none() {
            // SAFETY: runs once per process, before its first EGL context (every renderer is
            // built after this Once, and other threads that build one wait on it); nothing else
            // in the testbed writes the environment.
            unsafe { std::env::set_var("LP_NUM_THREADS", LP_NUM_THREADS) };
        }
    });
}

/// The depth camera's renderer: MuJoCo's scene and context, in the EGL context of `gl`.
struct DepthRenderer {
    // Field order is drop order: the MuJoCo GL objects go before the EGL context that owns them.
    context: MjrContext,
    scene: MjvScene,
    option: MjvOption,
    perturb: MjvPerturb,
    camera: MjvCamera,
    raw: Vec<f32>,
    near: f32,
    far: f32,
    /// Per model geom: on a body welded to the world (it never moves).
    geom_static: Vec<bool>,
    /// The depth buffer of the static geoms alone, and the camera it was drawn from.
    static_raw: Option<(CameraKey, Vec<f32>)>,
    /// The moving geoms of the last frame as drawn, the pixels kept, and the frame: when they
    /// are drawn the same again (objects at rest, the arm still), the frame is the same, value
    /// for value.
    last: Option<(Vec<GeomKey>, Rect, DepthImage)>,
    /// Frames asked for, and of them the ones drawn (the others were the last frame again).
    counts: FrameCounts,
    /// Whether the moving geoms are drawn at their poses snapped to a grid ([`snap_poses`]).
    snap: bool,
    /// Owns the EGL context; it draws nothing (an empty scene) and is used to make its context
    /// current before each frame (the colour renderer has a context of its own).
    gl: MjRenderer,
}

impl Drop for DepthRenderer {
    fn drop(&mut self) {
        // mjr_freeContext needs the context that made `context` current.
        let _ = self.gl.render();
    }
}

impl DepthRenderer {
    fn new(model: &MjModel, cam: usize) -> Result<Self, SimError> {
        // The smallest EGL surface: everything is drawn into the MuJoCo context's own buffer.
        let gl = MjRenderer::builder()
            .width(1)
            .height(1)
            .rgb(false)
            .depth(false)
            .num_visual_internal_geom(0)
            .build(model)
            .map_err(map_build_error)?;
        // SAFETY: `gl.build` made its EGL context current on this thread; `context` is dropped
        // with that context current (Drop above) and lives in the same thread as `gl`.
        let mut context = unsafe { MjrContext::new(model) };
        context.resize_offscreen(DEPTH_W as u32, DEPTH_H as u32);
        context.offscreen();
        let mut scene = MjvScene::new(model, model.ffi().ngeom as usize + EXTRA_GEOMS);
        // SAFETY: only render flags change; the scene's buffers and indices are untouched.
        unsafe {
            let flags = &mut scene.ffi_mut().flags;
            flags[MjtRndFlag::mjRND_SEGMENT as usize] = 1;
            flags[MjtRndFlag::mjRND_IDCOLOR as usize] = 0;
        }
        // sites are markers, not surfaces a Kinect sees (the one in groups 0-2, `flange`, lies
        // inside arm_7's capsule)
        let option = MjvOption { sitegroup: [0; 6], ..Default::default() };
        let vis = model.vis();
        let extent = model.stat().extent as f32;
        Ok(Self {
            context,
            scene,
            option,
            perturb: MjvPerturb::default(),
            camera: MjvCamera::new_fixed(cam),
            raw: vec![0.0; DEPTH_W * DEPTH_H],
            geom_static: {
                let weld = model.body_weldid();
                model.geom_bodyid().iter().map(|&b| weld.get(b as usize) == Some(&0)).collect()
            },
            static_raw: None,
            last: None,
            counts: FrameCounts::default(),
            snap: true,
            near: vis.map.znear * extent,
            far: vis.map.zfar * extent,
            gl,
        })
    }

    /// Renders the frame in two parts whose depth buffers are merged by their minimum (what the
    /// depth test of one pass over all geoms keeps, value for value): the geoms welded to the
    /// world (table, bin, floor, mount), drawn once and kept while the camera stays where it
    /// was, and every other geom, drawn each frame.
    ///
    /// With a `window`, only its pixels are read back and kept (every other pixel is 0), and
    /// of the moving geoms only those that can reach one of them are drawn. The viewport, the
    /// projection and the buffer stay the whole frame's: llvmpipe's depth values depend on where
    /// a pixel lies in the buffer (a window drawn into a buffer of its own size, through a
    /// viewport moved to it, differed from the whole frame in the last bit of the 24-bit depth
    /// at 0.1% of the pixels, up to 17 µm), and a geom that covers no pixel of the window
    /// changes none there.
    fn render(&mut self, data: &mut MjData<Box<MjModel>>, window: Option<DepthWindow>) -> Result<DepthImage, SimError> {
        // Make the EGL context current (the empty scene returns at once) and draw into our buffer.
        self.gl.render().map_err(render_error)?;
        self.context.offscreen();
        let vp = MjrRectangle::new(0, 0, DEPTH_W as i32, DEPTH_H as i32);
        self.scene.update(data, &self.option, &self.perturb, &mut self.camera);
        let z_near = keep_depth_writers_in(&mut self.scene, Rect::FULL);
        let rect = window.map_or(Rect::FULL, |w| window_rect(&w, z_near));
        let key = CameraKey::of(&self.scene);
        let geom_static = &self.geom_static;
        let is_static =
            |g: &MjvGeom| g.objtype == MjtObj::mjOBJ_GEOM as i32 && geom_static.get(g.objid as usize) == Some(&true);
        if self.static_raw.as_ref().is_none_or(|(k, _)| *k != key) {
            retain_geoms(&mut self.scene, is_static);
            self.scene.render(&vp, &self.context);
            let mut raw = vec![0.0; DEPTH_W * DEPTH_H];
            self.context.read_pixels(None, Some(&mut raw), &vp).map_err(render_error)?;
            self.static_raw = Some((key, raw));
            self.scene.update(data, &self.option, &self.perturb, &mut self.camera);
        }
        keep_depth_writers_in(&mut self.scene, rect);
        retain_geoms(&mut self.scene, |g| !is_static(g));
        if self.snap {
            snap_poses(&mut self.scene);
        }
        let keys: Vec<GeomKey> = self.scene.geoms().iter().map(GeomKey::of).collect();
        self.counts.frames += 1;
        if let Some((k, r, frame)) = &self.last
            && *k == keys
            && *r == rect
        {
            return Ok(frame.clone());
        }
        self.counts.drawn += 1;
        self.scene.render(&vp, &self.context);
        // OpenGL rows run bottom-up: the window's rows v0..v1 are the buffer's rows
        // DEPTH_H - v1 .. DEPTH_H - v0, read as one block.
        let (bw, bh) = (rect.u1 - rect.u0, rect.v1 - rect.v0);
        let gl_rect = MjrRectangle::new(rect.u0 as i32, (DEPTH_H - rect.v1) as i32, bw as i32, bh as i32);
        let raw = &mut self.raw[..bw * bh];
        self.context.read_pixels(None, Some(&mut *raw), &gl_rect).map_err(render_error)?;
        let (near, far) = (self.near, self.far);
        let cut = far * 0.999;
        let st = self.static_raw.as_ref().map(|(_, st)| st);
        let mut out = vec![0.0f32; DEPTH_W * DEPTH_H];
        for (r, src) in raw.chunks_exact_mut(bw).enumerate() {
            let v = rect.v1 - 1 - r;
            if let Some(st) = st {
                let s0 = (DEPTH_H - 1 - v) * DEPTH_W + rect.u0;
                for (d, &s) in src.iter_mut().zip(&st[s0..s0 + bw]) {
                    *d = d.min(s);
                }
            }
            // the same expression as MjRenderer::render, bit for bit
            for (o, &d) in out[v * DEPTH_W + rect.u0..v * DEPTH_W + rect.u1].iter_mut().zip(&*src) {
                let z = near / (1.0 - d * (1.0 - near / far));
                *o = if z.is_finite() && z < cut { z } else { 0.0 };
            }
        }
        let frame = DepthImage { width: DEPTH_W, height: DEPTH_H, data: out };
        self.last = Some((keys, rect, frame.clone()));
        Ok(frame)
    }

    /// Draws the frame of the current state whole and afresh (no last frame to return, no
    /// window) and counts whether `given` (the frame just returned for it) equals it bit for
    /// bit inside the window it was read through and is 0 outside. The counts and the last frame
    /// are as before the check, so a checked run reuses and draws the same frames as any other.
    fn verify(&mut self, data: &mut MjData<Box<MjModel>>, given: &DepthImage) -> Result<(), SimError> {
        let (last, mut counts) = (self.last.take(), self.counts);
        let rect = last.as_ref().map_or(Rect::FULL, |(_, r, _)| *r);
        let fresh = self.render(data, None)?;
        self.last = last;
        let same = given.data.iter().zip(&fresh.data).enumerate().all(|(i, (a, b))| {
            let (u, v) = (i % DEPTH_W, i / DEPTH_W);
            let inside = (rect.u0..rect.u1).contains(&u) && (rect.v0..rect.v1).contains(&v);
            a.to_bits() == if inside { b.to_bits() } else { 0 }
        });
        counts.verified += 1;
        counts.mismatched += !same as u64;
        self.counts = counts;
        Ok(())
    }
}

/// The part of the depth frame a reader looks at: the noise model's clean support (the columns
/// `u0..u1` of the rows `v0..v1`, row 0 at the top, and to their right as many more columns as
/// a Kinect projector's shadow can reach into them from there: a pixel at depth z shades at
/// most `shadow_px_m / z` columns to its left; `shadow_px_m` = fx·b, px·m, 0 for none).
pub type DepthWindow = crate::camera::CleanSupport;

/// The pixels of `w` to draw when nothing in view is nearer than `z_near` (m; 0: no bound):
/// the window widened right by `⌈shadow_px_m / z_near⌉ + 1` columns (the most a pixel at
/// `z_near` or farther can shade to its left), within the frame (an empty window: the whole
/// frame). (It was widened by half that, which holds only while nothing shaded is more than
/// twice as far as the nearest caster.)
fn window_rect(w: &DepthWindow, z_near: f32) -> Rect {
    let reach = if w.shadow_px_m <= 0.0 {
        0
    } else if z_near > 0.0 {
        ((w.shadow_px_m / z_near as f64).ceil() as usize).saturating_add(1)
    } else {
        DEPTH_W
    };
    let (u1, v1) = (w.u1.saturating_add(reach).min(DEPTH_W), w.v1.min(DEPTH_H));
    if w.u0 >= u1 || w.v0 >= v1 { Rect::FULL } else { Rect { u0: w.u0, u1, v0: w.v0, v1 } }
}

/// A rectangle of pixels of the depth frame: columns `u0..u1`, rows `v0..v1` (row 0 at the top).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rect {
    u0: usize,
    u1: usize,
    v0: usize,
    v1: usize,
}

impl Rect {
    const FULL: Self = Self { u0: 0, u1: DEPTH_W, v0: 0, v1: DEPTH_H };
}

/// How many depth frames were asked for, and how many of them were drawn (the rest were the
/// last frame again: nothing that can be seen had moved, bit for bit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameCounts {
    /// Frames asked for.
    pub frames: u64,
    /// Frames drawn.
    pub drawn: u64,
    /// Frames checked against a fresh whole render ([`super::Sim::verify_depth_frames`]).
    pub verified: u64,
    /// Of them, frames whose pixels (inside the window read) differed from it in any bit, or
    /// that were not 0 outside the window.
    pub mismatched: u64,
}

/// What places the scene's camera: eye positions, axes and frusta (the static part of the frame
/// is redrawn when any of it changes).
#[derive(Clone, Copy, PartialEq)]
struct CameraKey([[f32; 3]; 6], [[f32; 5]; 2]);

impl CameraKey {
    fn of(scene: &MjvScene) -> Self {
        let c = scene.camera();
        Self(
            [c[0].pos, c[0].forward, c[0].up, c[1].pos, c[1].forward, c[1].up],
            [0, 1].map(|i| {
                [c[i].frustum_center, c[i].frustum_width, c[i].frustum_bottom, c[i].frustum_top, c[i].frustum_near]
            }),
        )
    }
}

/// What the depth of a drawn geom depends on: its primitive or mesh, object, size and pose,
/// bit for bit.
#[derive(Clone, Copy, PartialEq)]
struct GeomKey([i32; 4], [u32; 15]);

impl GeomKey {
    fn of(g: &MjvGeom) -> Self {
        let mut f = [0u32; 15];
        for (o, x) in f.iter_mut().zip(g.size.iter().chain(&g.pos).chain(&g.mat)) {
            *o = x.to_bits();
        }
        Self([g.type_, g.dataid, g.objtype, g.objid], f)
    }
}

/// Grid of the drawn geoms' positions, m: 2⁻¹⁷ m (7.6 µm).
const POS_GRID: f32 = 1.0 / 131_072.0;
/// Grid of the entries of the drawn geoms' rotation matrices: 2⁻¹⁸.
const MAT_GRID: f32 = 1.0 / 262_144.0;

/// Moves every geom of the scene to its pose snapped to a grid (positions to [`POS_GRID`],
/// rotation entries to [`MAT_GRID`]), so that a pose that changed by less than the grid (an
/// object at rest, the arm holding still against gravity) is drawn the same, bit for bit, and
/// its frame can be the last one again. A surface point moves by at most 3.8 µm + 1.9 µm per
/// 0.5 m from its geom's centre, far below the Kinect's depth step (1.5 mm at 1 m,
/// HARDWARE.md).
fn snap_poses(scene: &mut MjvScene) {
    let snap = |x: f32, grid: f32| (x / grid).round() * grid;
    // SAFETY: only the poses of geoms mjv_updateScene made change; ids, sizes and the geom count
    // stay as they are.
    unsafe {
        for g in scene.geoms_mut() {
            for x in g.pos.iter_mut() {
                *x = snap(*x, POS_GRID);
            }
            for x in g.mat.iter_mut() {
                *x = snap(*x, MAT_GRID);
            }
        }
    }
}

/// Keeps the scene's geoms for which `keep` holds, in their order.
fn retain_geoms(scene: &mut MjvScene, keep: impl Fn(&MjvGeom) -> bool) {
    let flags: Vec<bool> = scene.geoms().iter().map(&keep).collect();
    if flags.iter().all(|&k| k) {
        return;
    }
    // SAFETY: the geoms are only reordered (kept ones first, in their order) and ngeom shrinks;
    // every geom stays one that mjv_updateScene made for this scene's model, so its material,
    // texture and object ids stay valid.
    unsafe {
        let geoms = scene.geoms_mut();
        let mut j = 0;
        for (i, &k) in flags.iter().enumerate() {
            if k {
                geoms.swap(i, j);
                j += 1;
            }
        }
        scene.ffi_mut().ngeom = j as i32;
    }
}

/// Radius of a sphere about the geom's centre that contains it (its tessellation's vertices lie
/// on the surface); `None` for types not bounded here (planes, meshes, flex, …): never dropped.
fn bounding_radius(g: &MjvGeom) -> Option<f32> {
    let s = g.size;
    let t = g.type_;
    if t == MjtGeom::mjGEOM_SPHERE as i32 {
        Some(s[0])
    } else if t == MjtGeom::mjGEOM_CAPSULE as i32 {
        Some(s[0] + s[2])
    } else if t == MjtGeom::mjGEOM_ELLIPSOID as i32 {
        Some(s[0].max(s[1]).max(s[2]))
    } else if t == MjtGeom::mjGEOM_CYLINDER as i32 {
        Some((s[0] * s[0] + s[2] * s[2]).sqrt())
    } else if t == MjtGeom::mjGEOM_BOX as i32 {
        Some((s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt())
    } else {
        None
    }
}

/// Keeps the geoms that can write a depth value into the pixels of `rect`, in their order:
/// drops the ones MuJoCo's normal pass draws without depth writes (alpha < 0.995, planes seen
/// from behind: the segmentation pass would write them) and the ones entirely outside the part
/// of the view frustum through `rect`'s pixels. Returns a depth (m, along the view axis) that no
/// kept geom comes nearer than, 0 when some kept geom has no bound.
fn keep_depth_writers_in(scene: &mut MjvScene, rect: Rect) -> f32 {
    // mjr_render draws from the average of the two eye cameras (mjv_averageCamera).
    let [c0, c1] = scene.camera();
    let cam = c0;
    let mid = |a: [f32; 3], b: [f32; 3]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])];
    let unit = |a: [f32; 3]| {
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt().max(f32::MIN_POSITIVE);
        [a[0] / n, a[1] / n, a[2] / n]
    };
    let (pos, fwd, up) = (mid(c0.pos, c1.pos), unit(mid(c0.forward, c1.forward)), unit(mid(c0.up, c1.up)));
    let right = [fwd[1] * up[2] - fwd[2] * up[1], fwd[2] * up[0] - fwd[0] * up[2], fwd[0] * up[1] - fwd[1] * up[0]];
    let dot = |a: &[f32; 3], b: &[f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    // Frustum at unit distance: x in [-hw, hw] (mjr_render's width for a viewport of this aspect
    // when frustum_width is 0), y in [bottom, top].
    let (n, top, bottom) = (cam.frustum_near, cam.frustum_top, cam.frustum_bottom);
    let hw = if cam.frustum_width > 0.0 {
        cam.frustum_width
    } else {
        0.5 * DEPTH_W as f32 / DEPTH_H as f32 * (top - bottom)
    };
    let center = 0.5 * (c0.frustum_center + c1.frustum_center);
    let (cx, t, b) = (center / n, top / n, bottom / n);
    let (l, r) = (cx - hw / n, cx + hw / n);
    // the part through the rectangle's pixels: columns run left to right, rows top to bottom
    let (wl, wr) = (l + (r - l) * rect.u0 as f32 / DEPTH_W as f32, l + (r - l) * rect.u1 as f32 / DEPTH_W as f32);
    let (wb, wt) = (t - (t - b) * rect.v1 as f32 / DEPTH_H as f32, t - (t - b) * rect.v0 as f32 / DEPTH_H as f32);
    // a plane's points in the frustum at distance d from the eye have depth ≥ d·cos of the
    // widest angle from the axis
    let cos_widest = 1.0 / (1.0 + l.abs().max(r.abs()).powi(2) + b.abs().max(t.abs()).powi(2)).sqrt();
    // Outside the half-space of a side plane through the eye, with inward normal (a, b) in the
    // (lateral, forward) plane: distance < -radius.
    let outside = |lat: f32, z: f32, slope_lo: f32, slope_hi: f32, rad: f32| {
        let d_lo = (lat - slope_lo * z) / (1.0 + slope_lo * slope_lo).sqrt();
        let d_hi = (slope_hi * z - lat) / (1.0 + slope_hi * slope_hi).sqrt();
        d_lo < -rad || d_hi < -rad
    };
    let z_near = std::cell::Cell::new(f32::INFINITY);
    let nearer = |z: f32| z_near.set(z_near.get().min(z.max(0.0)));
    retain_geoms(scene, |g| {
        if g.rgba[3] < 0.995 {
            return false;
        }
        let rel = [g.pos[0] - pos[0], g.pos[1] - pos[1], g.pos[2] - pos[2]];
        if g.type_ == MjtGeom::mjGEOM_PLANE as i32 {
            // mjr_render's isBehind: the head is below the plane.
            let normal = [g.mat[2], g.mat[5], g.mat[8]];
            let d = dot(&rel, &normal);
            if d <= 0.0 {
                nearer(-d * cos_widest * 0.999);
            }
            return d <= 0.0;
        }
        let Some(rad) = bounding_radius(g) else {
            nearer(0.0);
            return true;
        };
        // margin against rounding: a geom on the frustum's edge is kept
        let rad = rad * 1.01 + 1e-3;
        let (x, y, z) = (dot(&rel, &right), dot(&rel, &up), dot(&rel, &fwd));
        let keep = !(z < n - rad || outside(x, z, wl, wr, rad) || outside(y, z, wb, wt, rad));
        if keep {
            nearer(z - rad);
        }
        keep
    });
    z_near.get()
}

impl Renderers {
    pub fn depth(
        &mut self,
        data: &mut MjData<Box<MjModel>>,
        cam: usize,
        window: Option<DepthWindow>,
    ) -> Result<DepthImage, SimError> {
        if self.depth.is_none() {
            set_llvmpipe_threads();
            self.depth = Some(DepthRenderer::new(data.model(), cam)?);
        }
        let Some(r) = self.depth.as_mut() else {
            return Err(SimError::Render { message: "depth renderer missing".into() });
        };
        let frame = r.render(data, window)?;
        if self.verify {
            r.verify(data, &frame)?;
        }
        Ok(frame)
    }

    /// Whether every depth frame is also drawn whole and afresh and compared with the one given
    /// ([`FrameCounts::verified`], [`FrameCounts::mismatched`]): a check, at about twice the cost.
    pub fn set_verify(&mut self, on: bool) {
        self.verify = on;
    }

    /// The depth renderer's frame counts (zero before its first frame).
    pub fn depth_counts(&self) -> FrameCounts {
        self.depth.as_ref().map(|d| d.counts).unwrap_or_default()
    }

    pub fn rgb(&mut self, data: &mut MjData<Box<MjModel>>, cam: usize) -> Result<RgbImage, SimError> {
        if self.rgb.is_none() {
            set_llvmpipe_threads();
            let r = MjRenderer::builder()
                .width(RGB_W as u32)
                .height(RGB_H as u32)
                .rgb(true)
                .depth(false)
                .camera(MjvCamera::new_fixed(cam))
                .build(data.model())
                .map_err(map_build_error)?;
            self.rgb = Some(r);
            self.rgb_cam = Some(cam);
        }
        let Some(r) = self.rgb.as_mut() else {
            return Err(SimError::Render { message: "rgb renderer missing".into() });
        };
        if self.rgb_cam != Some(cam) {
            r.set_camera(MjvCamera::new_fixed(cam));
            self.rgb_cam = Some(cam);
        }
        r.sync_data(data).map_err(render_error)?;
        r.render().map_err(render_error)?;
        let raw = r.rgb_flat().ok_or_else(|| SimError::Render { message: "no rgb buffer".into() })?;
        Ok(RgbImage { width: RGB_W, height: RGB_H, data: raw.to_vec() })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::math::{JointVector, Pose};
    use crate::sim::Sim;
    use rand::{Rng, SeedableRng};

    /// The depth frame as `MjRenderer` renders it (the implementation this module replaced):
    /// lit colour pass into the model's off-screen buffer, all of mjv_updateScene's geoms and
    /// sites, then mujoco-rs's own flip and linearisation.
    fn reference(r: &mut MjRenderer, data: &mut MjData<Box<MjModel>>) -> Vec<f32> {
        r.sync_data(data).expect("sync");
        r.render().expect("render");
        let far = data.model().vis().map.zfar * data.model().stat().extent as f32 * 0.999;
        let raw = r.depth_flat().expect("depth buffer");
        raw.iter().map(|&z| if z.is_finite() && z < far { z } else { 0.0 }).collect()
    }

    #[test]
    fn egl_failure_names_packages_only_for_a_library_that_does_not_load() {
        let all = |_: &str| Ok(());
        let no_mesa = |name: &str| if name == "libEGL_mesa.so.0" { Err("not found".to_string()) } else { Ok(()) };
        let none = |_: &str| Err("not found".to_string());
        // a window's GLX context current on the thread: no package list, the cause
        let busy = egl_failure(Some(EGL_BAD_ACCESS), all);
        assert!(busy.contains("GLX") && !busy.contains("install"), "{busy}");
        assert!(!egl_failure(None, all).contains("install"));
        assert!(egl_failure(None, none).contains("libEGL.so.1 cannot be loaded (not found): install"));
        assert!(egl_failure(None, no_mesa).contains("install the Debian packages libegl-mesa0"));
        // the libraries of this machine load
        assert_eq!(loads("libEGL.so.1"), Ok(()));
        assert!(loads("libno-such-library.so.9").is_err());
    }

    /// A random state of the scene: the arm anywhere in its limits, most objects somewhere on or
    /// above the table (some left parked out of view, some at the frame's edges), the person's
    /// hand anywhere around it.
    pub(crate) fn random_state(sim: &mut Sim, rng: &mut impl Rng) {
        let (lo, hi) = sim.arm_limits();
        let names = ["chips_can", "cookie_box", "canned_jar"];
        let q = JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i]));
        sim.reset_arm(&q);
        for name in names {
            let i = sim.object_index(name).expect("object");
            // most on the table, some left parked out of view, some at the frame's edges
            if rng.random_bool(0.8) {
                let pose = Pose::from_parts(
                    nalgebra::Translation3::new(
                        rng.random_range(-1.3..-0.1),
                        rng.random_range(-0.9..0.6),
                        rng.random_range(0.6..0.9),
                    ),
                    nalgebra::UnitQuaternion::from_euler_angles(
                        rng.random_range(-1.5..1.5),
                        rng.random_range(-1.5..1.5),
                        rng.random_range(-3.0..3.0),
                    ),
                );
                sim.set_object_pose(i, &pose);
            }
        }
        let hand = Pose::from_parts(
            nalgebra::Translation3::new(
                rng.random_range(-1.0..0.0),
                rng.random_range(-1.6..0.4),
                rng.random_range(0.7..1.4),
            ),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, rng.random_range(-1.0..1.0)),
        );
        sim.set_human_hand(&hand);
        sim.forward();
    }

    #[test]
    fn depth_frame_equals_mjrenderer_bit_for_bit_over_random_states() {
        let mut sim = Sim::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/table_clearing.xml")).expect("scene");
        let cam = sim.h.depth_cam;
        let mut reference_renderer = MjRenderer::builder()
            .width(DEPTH_W as u32)
            .height(DEPTH_H as u32)
            .rgb(false)
            .depth(true)
            .camera(MjvCamera::new_fixed(cam))
            .build(sim.data.model())
            .expect("reference renderer");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        // MjRenderer draws the poses as they are
        sim.render_depth().expect("depth");
        sim.renderers.depth.as_mut().expect("renderer").snap = false;
        let mut dropped_some = false;
        let mut moving_pixels = 0usize;
        let mut previous: Option<Vec<f32>> = None;
        for k in 0..40 {
            random_state(&mut sim, &mut rng);
            let want = reference(&mut reference_renderer, &mut sim.data);
            let got = sim.render_depth().expect("depth");
            let r = sim.renderers.depth.as_ref().expect("depth renderer");
            // the scene now holds the moving geoms in view (the static ones are drawn once)
            let moving_geoms = reference_renderer
                .scene()
                .geoms()
                .iter()
                .filter(|g| g.objtype == MjtObj::mjOBJ_GEOM as i32 && !r.geom_static[g.objid as usize])
                .count();
            dropped_some |= (r.scene.ngeom() as usize) < moving_geoms;
            let differing = got.data.iter().zip(&want).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
            assert_eq!(differing, 0, "state {k}: {differing} pixels differ from MjRenderer's frame");
            if let Some(p) = &previous {
                moving_pixels += p.iter().zip(&want).filter(|(a, b)| a != b).count();
            }
            previous = Some(want);
        }
        // the comparison covered frustum culling and frames that change
        assert!(dropped_some, "no state had a geom outside the view");
        assert!(moving_pixels > 10_000, "the random states hardly changed the frame ({moving_pixels} pixels)");
    }

    /// The window reaches right by as many columns as a caster at the nearest depth can shade
    /// (fx·b / z_near, and one more), within the frame; no bound on the depth: the frame's width.
    #[test]
    fn the_window_reaches_as_far_right_as_the_nearest_caster_shades() {
        let w = DepthWindow { u0: 10, u1: 40, v0: 5, v1: 20, shadow_px_m: 21.6 };
        for z in [0.6f32, 1.0, 1.3, 2.0] {
            let r = window_rect(&w, z);
            assert_eq!(r.u1, 40 + (21.6 / z as f64).ceil() as usize + 1, "z_near {z}");
            assert_eq!((r.u0, r.v0, r.v1), (10, 5, 20));
        }
        assert_eq!(window_rect(&w, 0.0).u1, DEPTH_W);
        assert_eq!(window_rect(&DepthWindow { shadow_px_m: 0.0, ..w }, 1.0).u1, 40);
        assert_eq!(window_rect(&DepthWindow { u1: DEPTH_W - 2, ..w }, 1.0).u1, DEPTH_W);
    }

    #[test]
    fn a_window_of_the_depth_frame_equals_the_whole_frame_there_bit_for_bit() {
        let mut sim = Sim::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/table_clearing.xml")).expect("scene");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let (mut compared, mut culled) = (0usize, 0usize);
        for k in 0..40 {
            random_state(&mut sim, &mut rng);
            let whole = sim.render_depth().expect("depth");
            let drawn_whole = sim.renderers.depth.as_ref().expect("renderer").scene.ngeom();
            // windows of every size, at the frame's edges too, one pixel alone, and one reaching
            // right by a projector's shadow
            let mut windows = vec![DepthWindow { u0: 5, u1: 6, v0: 7, v1: 8, shadow_px_m: 0.0 }];
            for _ in 0..3 {
                let (u0, v0) = (rng.random_range(0..DEPTH_W), rng.random_range(0..DEPTH_H));
                let (u1, v1) = (rng.random_range(u0 + 1..=DEPTH_W), rng.random_range(v0 + 1..=DEPTH_H));
                windows.push(DepthWindow { u0, u1, v0, v1, shadow_px_m: 0.0 });
            }
            windows.push(DepthWindow { u0: 24, u1: 274, v0: 0, v1: 193, shadow_px_m: 21.6 });
            for w in windows {
                let part = sim.render_depth_within(w).expect("window");
                let r = sim.renderers.depth.as_ref().expect("renderer");
                let rect = r.last.as_ref().expect("last frame").1;
                assert!(rect.u0 == w.u0 && rect.v0 == w.v0 && rect.v1 == w.v1 && rect.u1 >= w.u1, "{w:?}: {rect:?}");
                culled += drawn_whole.saturating_sub(r.scene.ngeom()) as usize;
                for (i, (a, b)) in part.data.iter().zip(&whole.data).enumerate() {
                    let (u, v) = (i % DEPTH_W, i / DEPTH_W);
                    let inside = (rect.u0..rect.u1).contains(&u) && (rect.v0..rect.v1).contains(&v);
                    let want = if inside { b.to_bits() } else { 0 };
                    assert_eq!(a.to_bits(), want, "state {k}, window {w:?}: pixel ({u}, {v}) {a} against {b}");
                    compared += (inside && *b > 0.0) as usize;
                }
            }
        }
        assert!(compared > 1_000_000, "only {compared} pixels with depth compared");
        assert!(culled > 100, "windows dropped only {culled} geoms");
    }

    #[test]
    fn snapped_poses_move_the_depth_frame_by_microns_and_a_still_scene_is_reused() {
        let mut sim = Sim::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/table_clearing.xml")).expect("scene");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let (mut surface, mut flipped, mut valid, mut over_50um) = (0usize, 0usize, 0usize, 0usize);
        for _ in 0..30 {
            random_state(&mut sim, &mut rng);
            let snapped = sim.render_depth().expect("snapped");
            sim.renderers.depth.as_mut().expect("renderer").snap = false;
            let exact = sim.render_depth().expect("exact");
            sim.renderers.depth.as_mut().expect("renderer").snap = true;
            for (a, b) in snapped.data.iter().zip(&exact.data) {
                valid += (*b > 0.0) as usize;
                let d = (a - b).abs();
                if d > 0.01 {
                    // a pixel on an outline that went to the surface behind
                    flipped += 1;
                } else if d > 0.0 {
                    surface += 1;
                    over_50um += (d > 5e-5) as usize;
                }
            }
        }
        // a grid of 7.6 µm: surfaces move by microns (more only where a ray grazes them: a
        // can's side seen from above), outlines by a pixel at a few of their pixels
        eprintln!("valid {valid}, changed {surface}, over 50 µm {over_50um}, changed surface {flipped}");
        assert!((over_50um as f64) < 5e-4 * valid as f64, "{over_50um} of {valid} pixels moved over 50 µm");
        assert!((flipped as f64) < 1e-4 * valid as f64, "{flipped} of {valid} pixels changed surface");
        assert!(surface > 0, "snapping changed nothing: the test compares nothing");
        // the arm held still within the grid: the frame is the last one again, bit for bit
        let q = sim.arm_q();
        let before = sim.render_depth().expect("depth");
        let drawn = sim.depth_frame_counts().drawn;
        let mut q2 = q;
        q2[0] += 1e-7;
        sim.reset_arm(&q2);
        sim.forward();
        let after = sim.render_depth().expect("depth");
        assert_eq!(sim.depth_frame_counts().drawn, drawn, "a 0.1 µrad move was drawn again");
        assert!(before.data.iter().zip(&after.data).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
