//! The camera model (paper §2.1): pinhole intrinsics (eq. 1–2), the camera → base transform
//! (eq. 3), the Kinect v1 noise model and Zhang calibration. Pure Rust on images: nothing here
//! knows the simulator, so the same code serves a real Kinect's frames.
//!
//! Conventions: pixel (u, v) has its centre at integer coordinates, u to the right, v down, row 0
//! at the top. Camera optical frame: x right, y down, z forward (depth = z, planar, metres).

pub mod calibration;
pub mod extrinsics;
pub mod image;
pub mod intrinsics;
pub mod kinect;

pub use extrinsics::{CalibrationFileError, CameraCalibration};
pub use image::{DepthImage, GrayImage, RgbImage, grow_spans, span_bounds};
pub use intrinsics::{Intrinsics, kinect_depth_intrinsics, kinect_ir_intrinsics, kinect_rgb_intrinsics};
pub use kinect::{CleanSupport, KinectNoise, KinectNoiseParams, NoiseBuffers, NoiseKind};
