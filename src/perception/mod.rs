//! Target detection on depth frames (paper §2): background subtraction (eq. 4), segmentation,
//! top-surface extraction, stability by frame differencing (eq. 5) and the grasp point (§4.1).
//! Pure Rust on [`crate::camera::DepthImage`] and a [`CameraCalibration`]; never imports the
//! simulator, so the same code runs on a real Kinect's frames.
//!
//! Frames: every output is in the arm's base frame (m, rad). The table plane is estimated from
//! the background ([`TablePlane`]); heights are measured along its upward normal. "Left" is
//! defined once, here: the LEFT side face of an object is the vertical face whose outward normal
//! points to base +x (toward the arm, image-left of the Kinect). Cylinder: grasp point =
//! axis + r·x̂ at half height, n = x̂ (x̂ = base +x projected into the table plane). Box: its side
//! faces are the two narrow vertical faces at the ends of its long horizontal axis `a`; the left
//! one has `n·x̂ ≥ 0` (tie `n·ŷ > 0`); grasp point = that face's centre at half height. The hand
//! approaches along `v = −n`.
//!
//! Use ([`Detector`]): build a [`Background`] from N frames of the empty table, then
//! `Detector::new(params, calibration, background)` and call [`Detector::process`] on every
//! frame with its timestamp. A component becomes a [`Target`] only once it is unchanged against
//! the frame taken `stable_window_s` earlier, and against the one half as old
//! (`stable_references`).

pub mod background;
pub mod grasp_point;
pub mod outline;
pub mod segment;
pub mod stability;
pub mod top_surface;

pub use background::{Background, TablePlane};
pub use grasp_point::{GraspFace, left_face};
pub use outline::TopOutline;
pub use segment::Mask;

use crate::camera::{CameraCalibration, DepthImage};
use crate::math::Vec3;
use serde::{Deserialize, Serialize};

/// Errors of the detector: input it cannot work with (never a detection outcome).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PerceptionError {
    /// A frame (or mask) has another size than the calibration's intrinsics.
    #[error(
        "{what} is {width}x{height} (with {len} values) but the calibration's depth intrinsics are {expect_w}x{expect_h}: pass frames of the calibrated camera"
    )]
    WrongSize {
        /// What was passed (frame, background frame, ignore mask).
        what: &'static str,
        /// Its width.
        width: usize,
        /// Its height.
        height: usize,
        /// Its number of values.
        len: usize,
        /// Expected width.
        expect_w: usize,
        /// Expected height.
        expect_h: usize,
    },
    /// No background frames.
    #[error("the background model needs at least 1 frame of the empty table, got 0")]
    NoBackgroundFrames,
    /// No table plane found in the background.
    #[error(
        "no table plane in the background: {reason} (the background must show the empty table, and the calibration must be the camera's)"
    )]
    NoTable {
        /// What failed.
        reason: String,
    },
    /// Bad detector parameters.
    #[error("detector parameter {field}: {message}")]
    BadParams {
        /// The field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// Timestamps must not go backward.
    #[error("frame time {time_s} s is before the previous frame's {previous_s} s: timestamps must not decrease")]
    TimeWentBack {
        /// This frame's time.
        time_s: f64,
        /// The previous frame's time.
        previous_s: f64,
    },
}

/// Every threshold of the detector, with its default. Deserialisable from a config file (TOML or
/// JSON); a missing field takes its default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorParams {
    /// Eq. 4 threshold δ(B) = `delta_m + delta_per_m2·B²`, constant part, m (default 0.015).
    /// The quadratic part follows the Kinect's z² noise and depth step.
    pub delta_m: f64,
    /// Eq. 4 threshold, quadratic part, m per m² of background depth (default 0.004).
    pub delta_per_m2: f64,
    /// Morphological opening radius of the foreground mask, px (default 1 = 3×3; 0 = off).
    pub open_radius_px: usize,
    /// Neighbouring foreground pixels whose depths differ by more than this are not connected,
    /// m (default 0.02; 0 or less: off). Two objects whose silhouettes touch in the image (a
    /// tall can's side beside a neighbour) are one blob of the mask, but the nearer one's
    /// outline is a jump in depth; one object's own surface is continuous (its steepest valid
    /// side, at the 80° incidence limit, steps by ~2.5 cm per pixel only at its very edge).
    pub split_depth_jump_m: f64,
    /// Smallest component kept, px (default 30).
    pub min_area_px: usize,
    /// Largest component kept, px (default 12000).
    pub max_area_px: usize,
    /// Lowest object top above the table, m (default 0.03).
    pub min_top_height_m: f64,
    /// Highest object top above the table, m (default 0.40): a hand or arm above is no object.
    pub max_top_height_m: f64,
    /// Top band (paper §2.2): pixels within `max(top_band_min_m, top_band_sigmas·σ_top)` below the
    /// top height belong to the top, m (default 0.001). σ_top is measured on the top itself.
    pub top_band_min_m: f64,
    /// Top band in units of the top's measured height noise (default 1.5).
    pub top_band_sigmas: f64,
    /// Pixels up to this many σ_top above the top height still count as top (default 4).
    pub top_above_sigmas: f64,
    /// Above this σ_top the heights are 3×3-median filtered before the top is labelled, m
    /// (default 0.001: on for a Kinect's noise, off for exact depth).
    pub top_smooth_above_m: f64,
    /// Eq. 5 window: the frame compared against is the newest one at least this old, s
    /// (default 2.0).
    pub stable_window_s: f64,
    /// Eq. 5 is checked against this many frames, `stable_window_s·k/n` old for k = n … 1
    /// (default 2: 2 s and 1 s). With one (the paper's eq. 5 as written) something that swings
    /// to and fro is "unchanged" whenever it passes where it was a window before; it must then
    /// also be where it was half a window before. A component must be stable against each.
    pub stable_references: usize,
    /// Eq. 5 threshold δs(z) = `stable_delta_m + stable_delta_per_m2·z²`, m (default 0.015).
    pub stable_delta_m: f64,
    /// Eq. 5 threshold, quadratic part, m per m² (default 0.004).
    pub stable_delta_per_m2: f64,
    /// Fraction of a component's pixels that must be unchanged for it to be stable (default 0.9).
    pub stable_fraction: f64,
    /// Frames are kept for eq. 5 at most every this many seconds (default 0.1).
    pub history_spacing_s: f64,
    /// Table search: half-width of the central image window whose dominant horizontal surface is
    /// the table, as a fraction of the image size (default 0.25).
    pub table_window_frac: f64,
    /// Table inlier band around the plane, m (default 0.012, widened to 3× the fit's RMS).
    pub table_band_m: f64,
    /// Largest tilt of the table plane from base horizontal, degrees (default 15).
    pub table_max_tilt_deg: f64,
    /// Fit the crease side of the outline (where the top meets a visible side face) to the
    /// measured side-face points instead of the top/side label boundary (default true).
    pub use_side_faces: bool,
    /// Side-face points lie at least `max(side_gap_min_m, 3σ_top, 2·band)` below the top, m
    /// (default 0.005).
    pub side_gap_min_m: f64,
    /// ... and at least this fraction of the top height above the table (default 0.2).
    pub side_min_height_frac: f64,
    /// Kind: a top whose fitted rectangle is at least this elongated (long/short) and fits better
    /// than the circle is a box (default 1.25).
    pub box_min_aspect: f64,
    /// Kind: a top whose 4-fold out-of-roundness mode (see [`outline::roundness_modes`]: the
    /// corners of a rectangle) exceeds this fraction of the fitted circle's radius is a box
    /// (default 0.07; a square gives 0.14, a Kinect-noisy circle ≤ 0.03). Elongation is caught by `box_min_aspect`; the
    /// low modes also carry the sensor's one-sided crease bias, so they are not used.
    pub box_min_roundness: f64,
    /// Fewest top-edge points for an outline fit (default 12).
    pub min_edge_points: usize,
    /// Fit RMS at which the confidence falls to 1/e, m (default 0.006).
    pub confidence_rms_m: f64,
    /// Targets below this confidence are not reported (default 0.2).
    pub min_confidence: f64,
    /// Reuse the last frame's outline fit for a stable component whose box (±2 px) and area
    /// (±10 %) are unchanged (default true; false refits every component on every frame).
    pub reuse_fits: bool,
    /// A reused fit is redone once it is this old, s (default 1.5; must stay below
    /// `stable_window_s` so that no fit outlives a move).
    pub refit_after_s: f64,
    /// A target within this distance of the previous frame's keeps its track id, m (default 0.03).
    pub track_match_m: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            delta_m: 0.015,
            delta_per_m2: 0.004,
            open_radius_px: 1,
            split_depth_jump_m: 0.02,
            min_area_px: 30,
            max_area_px: 12000,
            min_top_height_m: 0.03,
            max_top_height_m: 0.40,
            top_band_min_m: 0.001,
            top_band_sigmas: 1.5,
            top_above_sigmas: 4.0,
            top_smooth_above_m: 0.001,
            stable_window_s: 2.0,
            stable_references: 2,
            stable_delta_m: 0.015,
            stable_delta_per_m2: 0.004,
            stable_fraction: 0.9,
            history_spacing_s: 0.1,
            table_window_frac: 0.25,
            table_band_m: 0.012,
            table_max_tilt_deg: 15.0,
            use_side_faces: true,
            side_gap_min_m: 0.005,
            side_min_height_frac: 0.2,
            box_min_aspect: 1.25,
            box_min_roundness: 0.07,
            min_edge_points: 12,
            confidence_rms_m: 0.006,
            min_confidence: 0.2,
            reuse_fits: true,
            refit_after_s: 1.5,
            track_match_m: 0.03,
        }
    }
}

impl DetectorParams {
    fn validate(&self) -> Result<(), PerceptionError> {
        let pos = |field: &'static str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(PerceptionError::BadParams { field, message: format!("must be finite and > 0, got {x}") })
            }
        };
        let nonneg = |field: &'static str, x: f64| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(PerceptionError::BadParams { field, message: format!("must be finite and >= 0, got {x}") })
            }
        };
        let frac = |field: &'static str, x: f64| {
            if (0.0..=1.0).contains(&x) {
                Ok(())
            } else {
                Err(PerceptionError::BadParams { field, message: format!("must be in [0, 1], got {x}") })
            }
        };
        nonneg("delta_m", self.delta_m)?;
        nonneg("delta_per_m2", self.delta_per_m2)?;
        pos("delta_m + delta_per_m2", self.delta_m + self.delta_per_m2)?;
        nonneg("min_top_height_m", self.min_top_height_m)?;
        pos("max_top_height_m", self.max_top_height_m - self.min_top_height_m)?;
        pos("top_band_min_m", self.top_band_min_m)?;
        nonneg("top_band_sigmas", self.top_band_sigmas)?;
        nonneg("top_above_sigmas", self.top_above_sigmas)?;
        nonneg("stable_window_s", self.stable_window_s)?;
        if self.stable_references == 0 || self.stable_references > 20 {
            return Err(PerceptionError::BadParams {
                field: "stable_references",
                message: format!("must be 1 to 20, got {}", self.stable_references),
            });
        }
        nonneg("stable_delta_m", self.stable_delta_m)?;
        nonneg("stable_delta_per_m2", self.stable_delta_per_m2)?;
        frac("stable_fraction", self.stable_fraction)?;
        frac("min_confidence", self.min_confidence)?;
        pos("history_spacing_s", self.history_spacing_s)?;
        pos("table_band_m", self.table_band_m)?;
        pos("confidence_rms_m", self.confidence_rms_m)?;
        pos("box_min_aspect", self.box_min_aspect)?;
        nonneg("side_gap_min_m", self.side_gap_min_m)?;
        frac("side_min_height_frac", self.side_min_height_frac)?;
        pos("box_min_roundness", self.box_min_roundness)?;
        nonneg("track_match_m", self.track_match_m)?;
        nonneg("refit_after_s", self.refit_after_s)?;
        if self.reuse_fits && !(self.refit_after_s < self.stable_window_s) {
            return Err(PerceptionError::BadParams {
                field: "refit_after_s",
                message: format!(
                    "{} must be below stable_window_s {} so that a fit never outlives a move",
                    self.refit_after_s, self.stable_window_s
                ),
            });
        }
        if !(self.table_window_frac > 0.0 && self.table_window_frac <= 0.5) {
            return Err(PerceptionError::BadParams {
                field: "table_window_frac",
                message: format!("must be in (0, 0.5], got {}", self.table_window_frac),
            });
        }
        if !(self.table_max_tilt_deg > 0.0 && self.table_max_tilt_deg < 90.0) {
            return Err(PerceptionError::BadParams {
                field: "table_max_tilt_deg",
                message: format!("must be in (0, 90), got {}", self.table_max_tilt_deg),
            });
        }
        if self.min_area_px > self.max_area_px {
            return Err(PerceptionError::BadParams {
                field: "min_area_px",
                message: format!("{} exceeds max_area_px {}", self.min_area_px, self.max_area_px),
            });
        }
        Ok(())
    }
}

/// Object kind, decided from the top outline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectKind {
    /// A rectangular top: a box.
    Box,
    /// A circular top: an upright cylinder.
    Cylinder,
}

/// A pixel bounding box, inclusive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PixelBox {
    /// Leftmost column.
    pub u_min: usize,
    /// Top row.
    pub v_min: usize,
    /// Rightmost column.
    pub u_max: usize,
    /// Bottom row.
    pub v_max: usize,
}

/// A detected object ready to be grasped. All geometry in the base frame, metres / radians.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Id kept across frames while the target stays within `track_match_m`.
    pub track_id: u64,
    /// Box or cylinder.
    pub kind: ObjectKind,
    /// The top outline fitted in the top's plane (base frame).
    pub outline: TopOutline,
    /// Height of the top above the table plane, m.
    pub top_height_m: f64,
    /// Base-frame z of the table plane under the object's centre, m.
    pub table_z_m: f64,
    /// Estimated size: box (length, width, height), cylinder (diameter, diameter, height), m.
    pub size_m: [f64; 3],
    /// Yaw of the long horizontal axis about base z, rad in (−π/2, π/2] (cylinder: 0).
    pub yaw_rad: f64,
    /// Object centre at half height (the paper's feature point O), base frame, m.
    pub centre: Vec3,
    /// Grasp point: centre of the LEFT side face at half height, base frame, m.
    pub grasp_point: Vec3,
    /// Outward unit normal n of that face (horizontal); the approach direction is v = −n.
    pub normal: Vec3,
    /// Approach direction v = −n, unit.
    pub approach: Vec3,
    /// Confidence in [0, 1]: stable fraction × exp(−fit RMS / `confidence_rms_m`), halved when
    /// the object touches ignored pixels or the image border.
    pub confidence: f64,
    /// RMS distance of the top-edge points to the fitted outline, m.
    pub fit_rms_m: f64,
    /// RMS distance of the same points to the other shape's best fit (rectangle for a cylinder,
    /// circle for a box), m: the margin of the kind decision.
    pub alt_fit_rms_m: f64,
    /// Number of top-edge points the outline was fitted to.
    pub edge_points: usize,
    /// 4-fold out-of-roundness amplitude over the radius (the kind decision's evidence; ∞ when
    /// no circle could be fitted).
    pub roundness: f64,
    /// Pixel bounding box of the component.
    pub bbox: PixelBox,
    /// Component area, px.
    pub area_px: usize,
    /// True when the component touches ignored pixels or the image border (possibly occluded).
    pub occluded: bool,
}

/// Why a component is not a target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ComponentStatus {
    /// Became a target.
    Target,
    /// Outside [min_area_px, max_area_px].
    Area,
    /// Its fitted centre does not stand on the table.
    OffTable,
    /// No frame `stable_window_s` old yet.
    NoReference,
    /// Changed against the reference frame (eq. 5): still moving.
    Moving,
    /// Top below `min_top_height_m` or above `max_top_height_m`.
    Height,
    /// Too few top-edge points for a fit.
    NoOutline,
    /// Confidence below `min_confidence`.
    LowConfidence,
}

/// One foreground component (for debugging and figures).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Component {
    /// Pixel bounding box.
    pub bbox: PixelBox,
    /// Area, px.
    pub area_px: usize,
    /// Fraction of pixels unchanged against the reference frame (NaN-free: 0 when none).
    pub stable_fraction: f64,
    /// What became of it.
    pub status: ComponentStatus,
    /// Confidence of its fit (0 when not fitted).
    pub confidence: f64,
    /// RMS of its outline fit, m (0 when not fitted).
    pub fit_rms_m: f64,
    /// Touches ignored pixels, something above its top, or the image border.
    pub occluded: bool,
}

/// The detector's output for one frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Detections {
    /// Frame time, s.
    pub time_s: f64,
    /// Stable, fitted objects.
    pub targets: Vec<Target>,
    /// Every foreground component with its status.
    pub components: Vec<Component>,
    /// Time of the frame eq. 5 compared against, s (`None`: none old enough yet).
    pub reference_time_s: Option<f64>,
    /// Components whose top outline was fitted on this frame (the others reused a fit).
    pub fits: usize,
}

/// Per-frame intermediate images, for people (debug figures).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DebugImages {
    /// Foreground mask after the opening (eq. 4), row-major.
    pub foreground: Vec<bool>,
    /// Component label per pixel (0 = none, i = `components[i-1]`).
    pub labels: Vec<u32>,
    /// Top-surface mask per pixel.
    pub top: Vec<bool>,
}

/// The stateful detector: background, table plane, precomputed per-pixel rays and thresholds,
/// and the frame history for eq. 5.
#[derive(Debug, Clone)]
pub struct Detector {
    params: DetectorParams,
    calib: CameraCalibration,
    background: Background,
    table: TablePlane,
    geom: segment::PixelGeometry,
    history: stability::History,
    seg: segment::Segmenter,
    last_targets: Vec<(u64, Vec3)>,
    next_track: u64,
    last_time: Option<f64>,
    fit_cache: Vec<CachedFit>,
}

/// The last frame's fits, reused while their component stays put.
#[derive(Debug, Clone)]
struct CachedFit {
    bbox: PixelBox,
    area: usize,
    fit: top_surface::TopFit,
    time_s: f64,
}

impl Detector {
    /// A detector for frames of the calibrated camera, with the background of the empty table.
    pub fn new(
        params: DetectorParams,
        calibration: CameraCalibration,
        background: Background,
    ) -> Result<Self, PerceptionError> {
        params.validate()?;
        let k = calibration.intrinsics;
        if background.width != k.width || background.height != k.height {
            return Err(PerceptionError::WrongSize {
                what: "background",
                width: background.width,
                height: background.height,
                len: background.depth.len(),
                expect_w: k.width,
                expect_h: k.height,
            });
        }
        let table = TablePlane::estimate(&background, &calibration, &params)?;
        let geom = segment::PixelGeometry::new(&calibration, &table, &background, &params);
        Ok(Self {
            params,
            calib: calibration,
            background,
            table,
            geom,
            history: stability::History::default(),
            seg: segment::Segmenter::new(k.width, k.height),
            last_targets: Vec::new(),
            next_track: 1,
            last_time: None,
            fit_cache: Vec::new(),
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// The pixels [`Detector::process`] reads: per row `v`, the columns `lo..hi` of
    /// `read_region()[v]` (the search region grown by one pixel). Every other pixel of a frame
    /// is read as invalid, so a frame that holds depth only there (a camera model that computes
    /// only those pixels) gives the same detections as the whole frame.
    pub fn read_region(&self) -> &[(usize, usize)] {
        &self.geom.read_spans
    }

    /// The table plane estimated from the background.
    pub fn table(&self) -> &TablePlane {
        &self.table
    }

    /// The calibration in use.
    pub fn calibration(&self) -> &CameraCalibration {
        &self.calib
    }

    /// The background model.
    pub fn background(&self) -> &Background {
        &self.background
    }

    /// Forgets the frame history and the tracks (a new scene; the background is kept).
    pub fn reset(&mut self) {
        self.history = stability::History::default();
        self.last_targets.clear();
        self.last_time = None;
        self.fit_cache.clear();
    }

    /// Processes one frame taken at `time_s` (s, non-decreasing). `ignore` marks pixels to
    /// disregard (e.g. the projection of the arm and hand); they are never foreground and never
    /// count for or against a fit. Frames of the wrong size are an error; NaN, negative or zero
    /// depths are invalid pixels.
    pub fn process(
        &mut self,
        frame: &DepthImage,
        time_s: f64,
        ignore: Option<&Mask>,
    ) -> Result<Detections, PerceptionError> {
        self.process_inner(frame, time_s, ignore, None)
    }

    /// [`Detector::process`] that also returns the intermediate images.
    pub fn process_debug(
        &mut self,
        frame: &DepthImage,
        time_s: f64,
        ignore: Option<&Mask>,
    ) -> Result<(Detections, DebugImages), PerceptionError> {
        let mut dbg = DebugImages::default();
        let d = self.process_inner(frame, time_s, ignore, Some(&mut dbg))?;
        Ok((d, dbg))
    }

    fn check_size(&self, what: &'static str, w: usize, h: usize, len: usize) -> Result<(), PerceptionError> {
        let k = &self.calib.intrinsics;
        if w != k.width || h != k.height || len != w * h {
            return Err(PerceptionError::WrongSize {
                what,
                width: w,
                height: h,
                len,
                expect_w: k.width,
                expect_h: k.height,
            });
        }
        Ok(())
    }

    fn process_inner(
        &mut self,
        frame: &DepthImage,
        time_s: f64,
        ignore: Option<&Mask>,
        dbg: Option<&mut DebugImages>,
    ) -> Result<Detections, PerceptionError> {
        self.check_size("frame", frame.width, frame.height, frame.data.len())?;
        if let Some(m) = ignore {
            self.check_size("ignore mask", m.width, m.height, m.data.len())?;
        }
        if !time_s.is_finite() {
            return Err(PerceptionError::TimeWentBack { time_s, previous_s: self.last_time.unwrap_or(0.0) });
        }
        if let Some(prev) = self.last_time
            && time_s < prev
        {
            return Err(PerceptionError::TimeWentBack { time_s, previous_s: prev });
        }
        self.last_time = Some(time_s);
        let p = self.params;
        let reference = self.history.reference(time_s, p.stable_window_s);
        let reference_time_s = reference.map(|r| r.0);
        let comps = self.seg.segment(frame, ignore, &self.geom, &p);
        let labels = dbg.as_ref().map(|_| segment::labels_of(&comps, frame.data.len()));
        let mut out = Detections { time_s, reference_time_s, ..Default::default() };
        let mut top_dbg = dbg.as_ref().map(|_| vec![false; frame.data.len()]);
        let mut new_tracks = Vec::new();
        let mut new_cache = Vec::new();
        // eq. 5's other references (younger), checked only where the window's own one holds
        let younger: Vec<&DepthImage> = (1..p.stable_references)
            .rev()
            .filter_map(|k| {
                let age = p.stable_window_s * k as f64 / p.stable_references as f64;
                self.history.reference(time_s, age).map(|(_, f)| f)
            })
            .collect();
        // eq. 5 per component, and per blob of the mask: a component cut (at a depth jump)
        // from a blob with a moving part counts as moving too, as the whole blob did before the
        // cut (a person's hand that pauses above the object it lets go of is not an object)
        let stable: Vec<Option<f64>> = comps
            .iter()
            .map(|c| {
                let sized = c.pixels.len() >= p.min_area_px && c.pixels.len() <= p.max_area_px;
                match reference {
                    Some((_, r)) if sized => {
                        let mut f = stability::unchanged_fraction(frame, r, &c.pixels, &p);
                        for y in &younger {
                            if f < p.stable_fraction {
                                break;
                            }
                            f = f.min(stability::unchanged_fraction(frame, y, &c.pixels, &p));
                        }
                        Some(f)
                    }
                    _ => None,
                }
            })
            .collect();
        let moving_groups: std::collections::HashSet<usize> = comps
            .iter()
            .zip(&stable)
            .filter(|(_, s)| s.is_some_and(|s| s < p.stable_fraction))
            .map(|(c, _)| c.group)
            .collect();
        for (c, stable) in comps.into_iter().zip(stable) {
            let mut comp = Component {
                bbox: c.bbox,
                area_px: c.pixels.len(),
                stable_fraction: 0.0,
                status: ComponentStatus::Target,
                confidence: 0.0,
                fit_rms_m: 0.0,
                occluded: false,
            };
            if c.pixels.len() < p.min_area_px || c.pixels.len() > p.max_area_px {
                comp.status = ComponentStatus::Area;
                out.components.push(comp);
                continue;
            }
            let Some(stable) = stable else {
                comp.status = ComponentStatus::NoReference;
                out.components.push(comp);
                continue;
            };
            comp.stable_fraction = stable;
            if comp.stable_fraction < p.stable_fraction || moving_groups.contains(&c.group) {
                comp.status = ComponentStatus::Moving;
                out.components.push(comp);
                continue;
            }
            // a stable component that matches the last frame's fit (same box ±2 px, area ±10 %,
            // fitted less than `refit_after_s` ago) keeps that fit. A moved object is unstable
            // for `stable_window_s` > `refit_after_s`, so a fit never survives a move.
            let cached = if p.reuse_fits && top_dbg.is_none() {
                self.fit_cache
                    .iter()
                    .find(|f| {
                        let b = &f.bbox;
                        time_s - f.time_s < p.refit_after_s
                            && b.u_min.abs_diff(c.bbox.u_min) <= 2
                            && b.u_max.abs_diff(c.bbox.u_max) <= 2
                            && b.v_min.abs_diff(c.bbox.v_min) <= 2
                            && b.v_max.abs_diff(c.bbox.v_max) <= 2
                            && (f.area as f64 - c.pixels.len() as f64).abs() <= 0.10 * f.area as f64
                    })
                    .map(|f| (f.fit.clone(), f.time_s))
            } else {
                None
            };
            let (result, fitted_at) = match cached {
                Some((fit, t)) => (Ok(fit), t),
                None => {
                    out.fits += 1;
                    (top_surface::fit_component(frame, ignore, &c, &self.geom, &p, top_dbg.as_mut()), time_s)
                }
            };
            if let Ok(fit) = &result {
                new_cache.push(CachedFit { bbox: c.bbox, area: c.pixels.len(), fit: fit.clone(), time_s: fitted_at });
            }
            match result {
                Err(status) => comp.status = status,
                Ok(fit) if !self.geom.on_table([fit.outline.centre().x, fit.outline.centre().y]) => {
                    comp.status = ComponentStatus::OffTable;
                }
                Ok(fit) => {
                    let occluded = fit.touches_ignored || c.touches_ignored || c.touches_border;
                    let mut confidence = comp.stable_fraction * (-fit.rms_m / p.confidence_rms_m).exp();
                    if occluded {
                        confidence *= 0.5;
                    }
                    comp.confidence = confidence;
                    comp.fit_rms_m = fit.rms_m;
                    comp.occluded = occluded;
                    if !(confidence >= p.min_confidence) {
                        comp.status = ComponentStatus::LowConfidence;
                    } else {
                        let t = make_target(
                            &p,
                            &self.table,
                            &self.last_targets,
                            &mut self.next_track,
                            &fit,
                            &c,
                            confidence,
                            occluded,
                            &mut new_tracks,
                        );
                        out.targets.push(t);
                    }
                }
            }
            out.components.push(comp);
        }
        self.last_targets = new_tracks;
        self.fit_cache = new_cache;
        self.history.push(time_s, frame, p.history_spacing_s, p.stable_window_s);
        if let Some(d) = dbg {
            d.foreground = self.seg.foreground_vec();
            d.labels = labels.unwrap_or_default();
            d.top = top_dbg.unwrap_or_default();
        }
        Ok(out)
    }
}

#[allow(clippy::too_many_arguments)]
fn make_target(
    p: &DetectorParams,
    table: &TablePlane,
    last_targets: &[(u64, Vec3)],
    next_track: &mut u64,
    fit: &top_surface::TopFit,
    c: &segment::Blob,
    confidence: f64,
    occluded: bool,
    new_tracks: &mut Vec<(u64, Vec3)>,
) -> Target {
    let outline = fit.outline.to_base(table, fit.top_height_m);
    let face = left_face(&outline, table, fit.top_height_m);
    let centre = face.centre;
    let track_id = last_targets
        .iter()
        .filter(|(_, q)| (q - centre).norm() <= p.track_match_m)
        .min_by(|a, b| (a.1 - centre).norm().total_cmp(&(b.1 - centre).norm()))
        .map(|t| t.0)
        .unwrap_or_else(|| {
            let id = *next_track;
            *next_track += 1;
            id
        });
    new_tracks.push((track_id, centre));
    let (kind, size, yaw) = match outline {
        TopOutline::Circle { radius, .. } => {
            (ObjectKind::Cylinder, [2.0 * radius, 2.0 * radius, fit.top_height_m], 0.0)
        }
        TopOutline::Rectangle { length, width, yaw, .. } => (ObjectKind::Box, [length, width, fit.top_height_m], yaw),
    };
    Target {
        track_id,
        kind,
        outline,
        top_height_m: fit.top_height_m,
        table_z_m: table.z_at(&centre),
        size_m: size,
        yaw_rad: yaw,
        centre,
        grasp_point: face.point,
        normal: face.normal,
        approach: -face.normal,
        confidence,
        fit_rms_m: fit.rms_m,
        alt_fit_rms_m: fit.alt_rms_m,
        edge_points: fit.edge_points,
        roundness: fit.roundness,
        bbox: c.bbox,
        area_px: c.pixels.len(),
        occluded,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::camera::kinect_depth_intrinsics;
    use crate::math::Pose;
    use proptest::prelude::*;

    /// An upright prism standing on the plane z = 0.53 (base frame).
    #[derive(Debug, Clone, Copy)]
    pub(crate) enum Solid {
        /// Box: centre xy, yaw, half length, half width, height.
        Box { x: f64, y: f64, yaw: f64, hl: f64, hw: f64, h: f64 },
        /// Cylinder: axis xy, radius, height.
        Cyl { x: f64, y: f64, r: f64, h: f64 },
    }

    pub(crate) const TABLE_Z: f64 = 0.53;

    /// A camera like the scene's Kinect: at (-0.40, 0.55, 1.95), looking at the table centre.
    pub(crate) fn oblique_camera() -> CameraCalibration {
        looking_at(Vec3::new(-0.40, 0.55, 1.95), Vec3::new(-0.62, -0.12, TABLE_Z))
    }

    /// A Kinect at `eye` looking at `target` (base frame), image right horizontal.
    fn looking_at(eye: Vec3, target: Vec3) -> CameraCalibration {
        let z = (target - eye).normalize();
        let x = z.cross(&Vec3::z()).normalize(); // image right
        let y = z.cross(&x);
        let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
        CameraCalibration {
            intrinsics: kinect_depth_intrinsics(),
            base_from_camera: Pose::from_parts(eye.into(), nalgebra::UnitQuaternion::from_rotation_matrix(&r)),
            reprojection_rms_px: 0.0,
            views: 0,
        }
    }

    /// Ray-cast depth of a table (x in [-0.95,-0.35], y in [-0.5,0.3]) over a floor at -0.22,
    /// with the given solids on it: planar depth per pixel.
    pub(crate) fn render(calib: &CameraCalibration, solids: &[Solid]) -> DepthImage {
        let k = calib.intrinsics;
        let c = calib.base_from_camera.translation.vector;
        let mut d = DepthImage::new(k.width, k.height);
        for v in 0..k.height {
            for u in 0..k.width {
                let ray = calib.base_from_camera.rotation * k.backproject(u as f64, v as f64, 1.0);
                // t is planar depth since ray has unit optical z
                let mut best = f64::INFINITY;
                let t_table = (TABLE_Z - c.z) / ray.z;
                let p = c + ray * t_table;
                if t_table > 0.0 && (-0.95..=-0.35).contains(&p.x) && (-0.5..=0.3).contains(&p.y) {
                    best = t_table;
                } else {
                    let t_floor = (-0.22 - c.z) / ray.z;
                    if t_floor > 0.0 {
                        best = t_floor;
                    }
                }
                for s in solids {
                    if let Some(t) = hit(&c, &ray, s) {
                        best = best.min(t);
                    }
                }
                if best.is_finite() {
                    d.data[v * k.width + u] = best as f32;
                }
            }
        }
        d
    }

    fn hit(c: &Vec3, ray: &Vec3, s: &Solid) -> Option<f64> {
        match *s {
            Solid::Box { x, y, yaw, hl, hw, h } => {
                // slab test in the box frame
                let (sn, cs) = yaw.sin_cos();
                let to_local = |v: &Vec3| Vec3::new(cs * v.x + sn * v.y, -sn * v.x + cs * v.y, v.z);
                let o = to_local(&(c - Vec3::new(x, y, TABLE_Z)));
                let d = to_local(ray);
                let (lo, hi) = (Vec3::new(-hl, -hw, 0.0), Vec3::new(hl, hw, h));
                let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
                for i in 0..3 {
                    if d[i].abs() < 1e-12 {
                        if o[i] < lo[i] || o[i] > hi[i] {
                            return None;
                        }
                    } else {
                        let (a, b) = ((lo[i] - o[i]) / d[i], (hi[i] - o[i]) / d[i]);
                        t0 = t0.max(a.min(b));
                        t1 = t1.min(a.max(b));
                    }
                }
                (t0 <= t1).then_some(t0)
            }
            Solid::Cyl { x, y, r, h } => {
                let o = c - Vec3::new(x, y, TABLE_Z);
                // top cap
                let mut best: Option<f64> = None;
                let t_top = (h - o.z) / ray.z;
                let p = o + ray * t_top;
                if t_top > 0.0 && p.x * p.x + p.y * p.y <= r * r {
                    best = Some(t_top);
                }
                let (a, b, cc) =
                    (ray.x * ray.x + ray.y * ray.y, 2.0 * (o.x * ray.x + o.y * ray.y), o.x * o.x + o.y * o.y - r * r);
                let disc = b * b - 4.0 * a * cc;
                if disc >= 0.0 && a > 0.0 {
                    let t = (-b - disc.sqrt()) / (2.0 * a);
                    let z = o.z + ray.z * t;
                    if t > 0.0 && (0.0..=h).contains(&z) {
                        best = Some(best.map_or(t, |bb: f64| bb.min(t)));
                    }
                }
                best
            }
        }
    }

    pub(crate) fn detector_for(calib: &CameraCalibration) -> Detector {
        let bg = Background::from_frames(&[render(calib, &[])]).expect("background");
        Detector::new(DetectorParams::default(), *calib, bg).expect("detector")
    }

    fn truth_grasp(s: &Solid) -> Vec3 {
        match *s {
            Solid::Cyl { x, y, r, h } => Vec3::new(x + r, y, TABLE_Z + h / 2.0),
            Solid::Box { x, y, yaw, hl, h, .. } => {
                let a = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
                let n = if a.x > 0.0 || (a.x == 0.0 && a.y > 0.0) { a } else { -a };
                Vec3::new(x, y, TABLE_Z + h / 2.0) + n * hl
            }
        }
    }

    #[test]
    fn the_search_region_is_every_ray_over_the_table_and_the_read_spans_hold_it_grown_by_a_pixel() {
        // the region's definition, sample by sample for every pixel, against the constructor's
        // (which skips the rays whose samples cannot reach a table pixel)
        let overhead = looking_at(Vec3::new(-0.60, -0.05, 2.40), Vec3::new(-0.64, -0.10, TABLE_Z));
        for calib in [oblique_camera(), overhead] {
            let det = detector_for(&calib);
            let (g, p) = (&det.geom, det.params);
            let (w, h) = (g.width, g.height);
            let steps = ((p.max_top_height_m / 0.02).ceil() as usize).max(1);
            let mut n = 0;
            for i in 0..w * h {
                let want = (0..=steps).any(|j| {
                    let hh = p.max_top_height_m * j as f64 / steps as f64;
                    g.on_plane(i, hh).is_some_and(|q| g.on_table(q))
                });
                assert_eq!(g.roi[i], want, "pixel ({}, {})", i % w, i / w);
                n += usize::from(want);
            }
            assert!(n > 1000 && n < w * h / 2, "{n} pixels in the search region");
            // pixel (u, v) or one of its 8 neighbours is in the region
            let near = |u: usize, v: usize| {
                (v.saturating_sub(1)..=(v + 1).min(h - 1))
                    .any(|y| (u.saturating_sub(1)..=(u + 1).min(w - 1)).any(|x| g.roi[y * w + x]))
            };
            for v in 0..h {
                for u in 0..w {
                    assert!(!near(u, v) || g.readable(v * w + u), "({u}, {v}) is next to the region but not read");
                }
                // and no wider than that: each end of a span is next to a region pixel
                let (lo, hi) = g.read_spans[v];
                for u in [lo, hi.saturating_sub(1)].into_iter().filter(|_| lo < hi) {
                    assert!(near(u, v), "row {v}: span {lo}..{hi} ends at {u}, away from the region");
                }
            }
        }
    }

    #[test]
    fn ray_cast_scene_gives_left_face_grasp_points_within_2mm() {
        let calib = oblique_camera();
        let mut det = detector_for(&calib);
        let solids = [
            Solid::Cyl { x: -0.70, y: -0.30, r: 0.0375, h: 0.23 },
            Solid::Box { x: -0.50, y: 0.05, yaw: 0.6, hl: 0.08, hw: 0.03, h: 0.20 },
            Solid::Cyl { x: -0.52, y: -0.22, r: 0.0425, h: 0.11 },
        ];
        let f = render(&calib, &solids);
        let none = det.process(&f, 0.0, None).expect("frame");
        assert!(none.targets.is_empty(), "no target before a 2 s old frame exists");
        assert_eq!(none.components.len(), 3);
        let d = det.process(&f, 2.0, None).expect("frame");
        assert_eq!(d.targets.len(), 3, "{:?}", d.components);
        for s in &solids {
            let g = truth_grasp(s);
            let t = d.targets.iter().min_by(|a, b| (a.grasp_point - g).norm().total_cmp(&(b.grasp_point - g).norm()));
            let t = t.expect("a target");
            let e = (t.grasp_point - g).norm();
            assert!(e < 0.002, "{s:?}: grasp point {:?} vs {g:?}: {e} m", t.grasp_point);
            let want = if matches!(s, Solid::Box { .. }) { ObjectKind::Box } else { ObjectKind::Cylinder };
            assert_eq!(t.kind, want);
            assert!(t.normal.x >= 0.0 && (t.approach + t.normal).norm() < 1e-12);
            assert!(t.confidence > 0.5 && t.confidence <= 1.0);
        }
        // tracks persist across frames
        let d2 = det.process(&f, 2.1, None).expect("frame");
        let ids = |d: &Detections| {
            let mut v: Vec<u64> = d.targets.iter().map(|t| t.track_id).collect();
            v.sort();
            v
        };
        assert_eq!(ids(&d), ids(&d2));
    }

    #[test]
    fn a_box_seen_end_on_picks_the_plus_x_face_and_ignored_pixels_are_never_targets() {
        let calib = oblique_camera();
        let mut det = detector_for(&calib);
        let s = Solid::Box { x: -0.62, y: -0.15, yaw: 0.0, hl: 0.08, hw: 0.03, h: 0.20 };
        let f = render(&calib, &[s]);
        det.process(&f, 0.0, None).expect("frame");
        let d = det.process(&f, 2.0, None).expect("frame");
        assert_eq!(d.targets.len(), 1);
        assert!((d.targets[0].grasp_point - Vec3::new(-0.54, -0.15, 0.63)).norm() < 0.002);
        assert!((d.targets[0].normal - Vec3::x()).norm() < 0.01);
        // ignore everything: nothing is foreground
        let all = Mask { width: f.width, height: f.height, data: vec![true; f.data.len()] };
        let d = det.process(&f, 2.2, Some(&all)).expect("frame");
        assert!(d.targets.is_empty() && d.components.is_empty());
    }

    #[test]
    fn a_moving_object_is_not_stable() {
        let calib = oblique_camera();
        let mut det = detector_for(&calib);
        let a = render(&calib, &[Solid::Cyl { x: -0.62, y: -0.15, r: 0.04, h: 0.12 }]);
        let b = render(&calib, &[Solid::Cyl { x: -0.60, y: -0.15, r: 0.04, h: 0.12 }]);
        det.process(&a, 0.0, None).expect("frame");
        let d = det.process(&b, 2.0, None).expect("frame");
        assert!(d.targets.is_empty());
        assert_eq!(d.components.first().map(|c| c.status), Some(ComponentStatus::Moving));
        assert!(det.process(&b, 1.0, None).is_err(), "time going back is an error");
    }

    /// An object swinging to and fro (a column, 10 cm either way, period 4.8 s) passes where it
    /// was 2 s before twice a period. Eq. 5 against that one frame takes it for stable there and
    /// reports it; against the frames 2 s and 1 s old it is never stable while it swings, and is
    /// reported once it stands still.
    #[test]
    fn something_swinging_to_and_fro_is_not_stable_against_two_references() {
        let calib = oblique_camera();
        let column = |y: f64| Solid::Box { x: -0.60, y, yaw: 0.0, hl: 0.05, hw: 0.04, h: 0.30 };
        let swing = |t: f64| -0.15 + 0.10 * (2.0 * std::f64::consts::PI * t / 4.8).sin();
        let run = |references: usize| {
            let bg = Background::from_frames(&[render(&calib, &[])]).expect("background");
            let params = DetectorParams { stable_references: references, ..DetectorParams::default() };
            let mut det = Detector::new(params, calib, bg).expect("detector");
            let mut reported_swinging = Vec::new();
            let mut k = 0;
            while (k as f64) / 30.0 < 12.0 {
                let t = k as f64 / 30.0;
                let d = det.process(&render(&calib, &[column(swing(t))]), t, None).expect("frame");
                if !d.targets.is_empty() {
                    reported_swinging.push(t);
                }
                k += 1;
            }
            // it stops where it is at 12 s
            let still = column(swing(12.0));
            let mut reported_at = None;
            while reported_at.is_none() && (k as f64) / 30.0 < 16.0 {
                let t = k as f64 / 30.0;
                let d = det.process(&render(&calib, &[still]), t, None).expect("frame");
                reported_at = d.targets.first().map(|_| t);
                k += 1;
            }
            (reported_swinging, reported_at)
        };
        let (one, _) = run(1);
        assert!(!one.is_empty(), "against one reference the swinging column is taken for stable at times");
        let (two, still) = run(2);
        assert!(two.is_empty(), "reported while swinging at {two:?}");
        let still = still.expect("reported once it stands still");
        assert!(still <= 12.0 + 2.0 + 0.2, "reported at {still:.2} s");
        println!("one reference: reported while swinging at {:.2?}; two: once still, at {still:.2} s", one);
    }

    #[test]
    fn bad_params_and_frames_are_errors() {
        let calib = oblique_camera();
        let bg = Background::from_frames(&[render(&calib, &[])]).expect("bg");
        let bad = DetectorParams { stable_fraction: 1.5, ..Default::default() };
        assert!(matches!(Detector::new(bad, calib, bg.clone()), Err(PerceptionError::BadParams { .. })));
        let mut det = Detector::new(DetectorParams::default(), calib, bg).expect("detector");
        assert!(matches!(det.process(&DepthImage::new(640, 480), 0.0, None), Err(PerceptionError::WrongSize { .. })));
        let blank = DepthImage::new(320, 240);
        assert!(det.process(&blank, 0.0, None).expect("all invalid is fine").targets.is_empty());
        assert!(
            Detector::new(DetectorParams::default(), calib, Background::from_frames(&[blank]).expect("bg")).is_err()
        );
        // parameters parse from TOML with defaults for the rest
        let p: DetectorParams = toml::from_str("stable_window_s = 1.5").expect("toml");
        assert_eq!(p.stable_window_s, 1.5);
        assert_eq!(p.delta_m, DetectorParams::default().delta_m);
        assert!(toml::from_str::<DetectorParams>("no_such_field = 1").is_err());
    }

    fn finite_target(t: &Target) -> bool {
        let v = [t.grasp_point, t.normal, t.approach, t.centre, t.outline.centre()];
        v.iter().all(|x| x.iter().all(|c| c.is_finite()))
            && t.size_m.iter().all(|x| x.is_finite())
            && t.yaw_rad.is_finite()
            && t.confidence.is_finite()
            && t.top_height_m.is_finite()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        #[test]
        fn detector_never_panics_or_returns_nan(
            seed in any::<u64>(),
            w in prop_oneof![Just(320usize), 0usize..400],
            h in prop_oneof![Just(240usize), 0usize..300],
            blobs in 0usize..6,
            junk in 0.0f64..0.3,
        ) {
            use rand::{Rng, SeedableRng};
            static TEMPLATE: std::sync::OnceLock<(Detector, DepthImage)> = std::sync::OnceLock::new();
            let (template, base) = TEMPLATE.get_or_init(|| {
                let calib = oblique_camera();
                (detector_for(&calib), render(&calib, &[]))
            });
            let mut det = template.clone();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut f = if w == 320 && h == 240 { base.clone() } else { DepthImage::new(w, h) };
            // random slabs of random depth (objects, holes, garbage) and junk pixels
            for _ in 0..blobs {
                if f.width == 0 || f.height == 0 { break; }
                let (u0, v0) = (rng.random_range(0..f.width), rng.random_range(0..f.height));
                let (bw, bh) = (rng.random_range(1..60), rng.random_range(1..60));
                let z: f32 = rng.random_range(0.2..3.0);
                for v in v0..(v0 + bh).min(f.height) {
                    for u in u0..(u0 + bw).min(f.width) {
                        let i = v * f.width + u;
                        f.data[i] = if rng.random_bool(0.5) { z } else { f.data[i] - rng.random_range(0.0..0.3) };
                    }
                }
            }
            for z in f.data.iter_mut() {
                if rng.random_bool(junk) {
                    *z = [f32::NAN, -1.0, f32::INFINITY, f32::NEG_INFINITY, 0.0, 1e30, -0.0][rng.random_range(0..7)];
                }
            }
            let ignore = rng.random_bool(0.3).then(|| Mask {
                width: f.width, height: f.height, data: (0..f.data.len()).map(|_| rng.random_bool(0.1)).collect(),
            });
            for t in [0.0, 2.5] {
                match det.process(&f, t, ignore.as_ref()) {
                    Ok(d) => {
                        prop_assert!(f.width == 320 && f.height == 240);
                        for tg in &d.targets {
                            prop_assert!(finite_target(tg), "{tg:?}");
                        }
                        for c in &d.components {
                            prop_assert!(c.stable_fraction.is_finite() && c.confidence.is_finite());
                        }
                    }
                    Err(e) => prop_assert!(matches!(e, PerceptionError::WrongSize { .. }), "{e}"),
                }
            }
        }
    }
}
