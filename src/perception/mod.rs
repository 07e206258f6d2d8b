//! Target detection on depth frames (paper §2): foreground where `B_k − N_k ≥ δ(B_k)` (eq. 4),
//! stable where `|D_k − D'_k| ≤ δs(D_k)` (eq. 5), then the top outline and the grasp point (§4.1).
//! Outputs in the arm's base frame (m, rad); heights along the table's upward normal.
//!
//! Pure Rust on [`crate::camera::DepthImage`] and a [`crate::camera::CameraCalibration`]; never
//! imports the simulator, so the same code runs on a real Kinect's frames. Use ([`Detector`]):
//! build a [`Background`] from N frames of the empty table, then `Detector::new(params,
//! calibration, background)` and call [`Detector::process`] on every frame with its timestamp.
//! A component becomes a [`Target`] only once it is unchanged against the frame taken
//! `stable_window_s` earlier, and against the one half as old (`stable_references`). The
//! grasped face is the LEFT one, defined once in [`grasp_point`].

pub mod background;
mod detections;
mod detector;
pub mod footprint;
pub mod geometry;
pub mod grasp_point;
pub mod mask;
pub mod outline;
mod params;
pub mod segment;
pub mod stability;
pub mod top_surface;
mod tracking;

#[cfg(test)]
pub(crate) mod tests;

pub use background::{Background, TablePlane};
pub use detections::{Component, ComponentStatus, DebugImages, Detections, ObjectKind, PixelBox, Target};
pub use detector::Detector;
pub use footprint::Footprint;
pub use grasp_point::{GraspFace, left_face, left_normal_of_axis};
pub use mask::Mask;
pub use outline::TopOutline;
pub use params::DetectorParams;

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
