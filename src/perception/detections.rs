//! What the detector reports: targets with their left-face grasp point `g`, outward normal `n`
//! and approach `v = −n` (base frame, m, rad), and every component with the reason it is or is
//! not one. Confidence = stable fraction × `exp(−rms / confidence_rms_m)`, halved when occluded.

use super::background::TablePlane;
use super::grasp_point::left_face;
use super::outline::TopOutline;
use super::params::DetectorParams;
use super::segment::Blob;
use super::top_surface::TopFit;
use crate::math::Vec3;
use serde::{Deserialize, Serialize};

pub use crate::math::ObjectKind;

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
    /// Its visible points as an upright solid on the table (every component of at least
    /// `min_area_px`, whatever its status; `None` for smaller ones).
    pub footprint: Option<super::Footprint>,
    /// The track id of the target it became (status `Target`).
    pub track_id: Option<u64>,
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

/// How far a fitted component is to be trusted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Score {
    /// Stable fraction × exp(−fit RMS / `confidence_rms_m`), halved when occluded.
    pub confidence: f64,
    /// The fit or the component touches ignored pixels, something above its top, or the border.
    pub occluded: bool,
}

impl Score {
    /// The score of `fit` of `blob`, a component `stable_fraction` of whose pixels are unchanged.
    pub fn of(fit: &TopFit, blob: &Blob, stable_fraction: f64, p: &DetectorParams) -> Self {
        let occluded = fit.touches_ignored || blob.touches_ignored || blob.touches_border;
        let mut confidence = stable_fraction * (-fit.rms_m / p.confidence_rms_m).exp();
        if occluded {
            confidence *= 0.5;
        }
        Self { confidence, occluded }
    }
}

impl Target {
    /// The estimated shape: a box of `size_m`, or an upright cylinder of diameter `size_m[0]`
    /// and height `size_m[2]`.
    pub fn shape(&self) -> crate::math::ObjectShape {
        use crate::math::ObjectShape;
        match self.kind {
            ObjectKind::Box => ObjectShape::Box { size: self.size_m },
            ObjectKind::Cylinder => ObjectShape::Cylinder { radius: self.size_m[0] / 2.0, height: self.size_m[2] },
        }
    }

    /// The target of the top `fit` of component `blob`, in the base frame over `table`; its
    /// track id is `track_of` its centre.
    pub(super) fn from_fit(
        fit: &TopFit,
        blob: &Blob,
        table: &TablePlane,
        score: Score,
        track_of: impl FnOnce(&Vec3) -> u64,
    ) -> Self {
        let outline = fit.outline.to_base(table, fit.top_height_m);
        let face = left_face(&outline, table, fit.top_height_m);
        let centre = face.centre;
        let track_id = track_of(&centre);
        let (kind, size, yaw) = match outline {
            TopOutline::Circle { radius, .. } => {
                (ObjectKind::Cylinder, [2.0 * radius, 2.0 * radius, fit.top_height_m], 0.0)
            }
            TopOutline::Rectangle { length, width, yaw, .. } => {
                (ObjectKind::Box, [length, width, fit.top_height_m], yaw)
            }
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
            confidence: score.confidence,
            fit_rms_m: fit.rms_m,
            alt_fit_rms_m: fit.alt_rms_m,
            edge_points: fit.edge_points,
            roundness: fit.roundness,
            bbox: blob.bbox,
            area_px: blob.pixels.len(),
            occluded: score.occluded,
        }
    }
}
