//! The MuJoCo adapter: the only module that touches `mujoco_rs`.
//!
//! [`Sim`] owns the compiled model, its data and the off-screen renderers. Every name the
//! testbed uses (joints, actuators, sites, cameras, bodies, equality constraints) is resolved
//! to an index once, in [`Sim::load`]; a missing name is a [`SimError::MissingName`] at start-up.
//!
//! Frames: the world frame is the arm's base frame (see `scenes/table_clearing.xml`). Camera
//! poses are returned in the optical convention of [`crate::camera`] (x right, y down, z
//! forward), converted here from MuJoCo's camera frame (x right, y up, looking along −z).

mod board;
mod handles;
mod kinect;
mod objects;
mod render;
mod timers;
#[cfg(feature = "viewer")]
mod viewer;

pub use board::{BOARD_BODY, BOARD_OFFSAMPLES};
pub use handles::{ContactSide, GeomClass, ObjectHandle};
pub use kinect::KinectSensor;
pub use objects::ObjectBody;
pub use render::{DepthWindow, FrameCounts};
pub use timers::PhysicsStages;
use timers::install_timer;
#[cfg(feature = "viewer")]
pub use viewer::{ViewerLink, watch};

use crate::camera::{DepthImage, GrayImage, Intrinsics, RgbImage, kinect_depth_intrinsics};
use crate::math::{ARM_DOF, JointVector, ObjectShape, Pose, Vec3};
use handles::Handles;
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Translation3, UnitQuaternion};
use std::path::{Path, PathBuf};
use std::sync::Once;

/// Errors of the simulator adapter: broken input or a broken set-up, never a trial outcome.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scene file does not exist.
    #[error("scene file {path} not found: pass an existing MJCF file (e.g. scenes/table_clearing.xml)")]
    SceneNotFound {
        /// The path given.
        path: PathBuf,
    },
    /// MuJoCo refused the scene.
    #[error("scene file {path} could not be loaded: {message}")]
    SceneInvalid {
        /// The path given.
        path: PathBuf,
        /// MuJoCo's message.
        message: String,
    },
    /// A name the testbed needs is not in the scene.
    #[error("scene file {path} has no {kind} named '{name}': the testbed needs it (see scenes/table_clearing.xml)")]
    MissingName {
        /// The scene file.
        path: PathBuf,
        /// joint, actuator, site, camera, body, equality.
        kind: &'static str,
        /// The missing name.
        name: String,
    },
    /// The scene is structurally unusable (wrong joint type and the like).
    #[error("scene file {path}: {message}")]
    SceneStructure {
        /// The scene file.
        path: PathBuf,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// The MuJoCo library found at run time is not the version mujoco-rs was built for.
    #[error("libmujoco reports version {found}, but this build needs MuJoCo 3.17.0: run scripts/setup to install it")]
    WrongLibrary {
        /// The version string the library reports.
        found: String,
    },
    /// EGL gave the off-screen renderer no context.
    #[error("the Kinect's off-screen renderer could not start: EGL gave no context ({message}): {why}")]
    NoEgl {
        /// The renderer's message.
        message: String,
        /// What it means and what to do.
        why: String,
    },
    /// The viewer's window could not open or draw.
    #[error("{message}")]
    Viewer {
        /// What failed, and MuJoCo's or the window system's message.
        message: String,
    },
    /// Rendering failed after initialisation.
    #[error("rendering failed: {message}")]
    Render {
        /// The renderer's message.
        message: String,
    },
    /// A value read from the simulation is not finite: the simulation diverged.
    #[error("the simulation became unstable at t = {time:.3} s (non-finite state)")]
    Unstable {
        /// Simulated time, seconds.
        time: f64,
    },
}

/// Which camera of the Kinect to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraKind {
    /// The depth (IR) camera.
    Depth,
    /// The RGB camera, 0.025 m beside the depth camera.
    Rgb,
}

/// State of the BarrettHand as the simulator reports it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HandState {
    /// Spread angle of F1/F2, radians.
    pub spread: f64,
    /// Proximal joint angles of F1, F2, F3, radians (0 = open flat).
    pub proximal: [f64; 3],
    /// Distal joint angles of F1, F2, F3, radians (relative to the fixed 42° bend).
    pub distal: [f64; 3],
    /// Proximal joint velocities, rad/s.
    pub proximal_velocity: [f64; 3],
    /// Actuator torques of the three finger motors, Nm (positive closes).
    pub finger_torque: [f64; 3],
}

/// One contact between two geoms, classified.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    /// First geom's class.
    pub a: GeomClass,
    /// Second geom's class.
    pub b: GeomClass,
    /// First geom's name.
    pub geom_a: String,
    /// Second geom's name.
    pub geom_b: String,
    /// Signed distance, metres (negative = penetration).
    pub dist: f64,
    /// Normal force, newtons.
    pub normal_force: f64,
}

/// MuJoCo geom type, as far as the testbed's cross-checks need it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeomKind {
    /// Infinite plane (size: half extents of the rendered patch, grid spacing).
    Plane,
    /// Sphere (size\[0\] = radius).
    Sphere,
    /// Capsule along the geom's z (radius, half length of the cylindrical part).
    Capsule,
    /// Cylinder along the geom's z (radius, half length).
    Cylinder,
    /// Box (half extents x, y, z).
    Box,
    /// Any other type (mesh, ellipsoid, height field, SDF).
    Other,
}

/// One geom of the compiled model: name, type, MuJoCo size parameters (metres) and pose in the
/// world (= base) frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GeomInfo {
    /// Geom name ("" when unnamed).
    pub name: String,
    /// Geom type.
    pub kind: GeomKind,
    /// MuJoCo `size` parameters, metres (meaning per [`GeomKind`]).
    pub size: [f64; 3],
    /// Pose in the world frame.
    pub pose: Pose,
}

/// Command to the hand's four motors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandCommand {
    /// Spread target, radians.
    pub spread: f64,
    /// Proximal targets of F1, F2, F3, radians.
    pub fingers: [f64; 3],
}

pub(crate) static LOG_HANDLER: Once = Once::new();

fn log_handler(message: &MjLogMessage) {
    if !matches!(message.level(), MjtLogLevel::mjLOG_WARNING | MjtLogLevel::mjLOG_ERROR) {
        return;
    }
    let subject = message.subject();
    // The scene composes the arm and hand with MuJoCo's `attach`; an empty prefix only
    // matters for saving the model back to XML, which the testbed never does.
    if subject.contains("empty prefix") {
        return;
    }
    eprintln!("MuJoCo: {subject}");
}

pub(crate) fn install_log_handler() {
    LOG_HANDLER.call_once(|| {
        // SAFETY: called once, before any model is loaded by this process (Once guards it);
        // the handler is thread-safe (it only writes to stderr).
        unsafe { set_log_handler(log_handler) };
    });
}

/// Checks that the loaded libmujoco is 3.17.0.
pub fn check_library() -> Result<(), SimError> {
    // SAFETY: mj_version has no preconditions.
    let v = unsafe { mujoco_rs::mujoco_c::mj_version() };
    if v as u32 != mujoco_rs::mujoco_c::mjVERSION_HEADER {
        return Err(SimError::WrongLibrary { found: format!("{v}") });
    }
    Ok(())
}

/// The version string of the loaded libmujoco (e.g. `3.17.0`).
pub fn library_version() -> String {
    // SAFETY: mj_versionString has no preconditions; it returns a static NUL-terminated string.
    let p = unsafe { mujoco_rs::mujoco_c::mj_versionString() };
    if p.is_null() {
        return "unknown".into();
    }
    // SAFETY: non-null, NUL-terminated and static (checked above, MuJoCo's API).
    unsafe { std::ffi::CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// The simulated robot cell.
pub struct Sim {
    data: MjData<Box<MjModel>>,
    h: Handles,
    renderers: render::Renderers,
    path: PathBuf,
    #[cfg(feature = "viewer")]
    viewer: Option<ViewerLink>,
    /// The calibration board's body, in the board variant only.
    board_body: Option<usize>,
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim").field("path", &self.path).field("time", &self.time()).finish()
    }
}

impl Sim {
    /// Loads and compiles a scene, binds every name, and places the arm at the zero pose.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = path.as_ref().to_path_buf();
        if !path.is_file() {
            return Err(SimError::SceneNotFound { path });
        }
        check_library()?;
        install_log_handler();
        let model = MjModel::from_xml(&path)
            .map_err(|e| SimError::SceneInvalid { path: path.clone(), message: e.to_string() })?;
        Self::from_model(model, path)
    }

    /// Compiles a scene given as an MJCF string (tests); `origin` names it in errors.
    pub fn from_xml_string(xml: &str, origin: &str) -> Result<Self, SimError> {
        check_library()?;
        install_log_handler();
        let path = PathBuf::from(origin);
        let model = MjModel::from_xml_string(xml)
            .map_err(|e| SimError::SceneInvalid { path: path.clone(), message: e.to_string() })?;
        Self::from_model(model, path)
    }

    fn from_model(model: MjModel, path: PathBuf) -> Result<Self, SimError> {
        install_timer();
        let model = Box::new(model);
        let h = Handles::bind(&model, &path)?;
        let mut data = MjData::new(model);
        data.forward();
        let mut sim = Self {
            data,
            h,
            renderers: render::Renderers::default(),
            path,
            #[cfg(feature = "viewer")]
            viewer: None,
            board_body: None,
        };
        sim.reset_arm(&JointVector::zeros());
        Ok(sim)
    }

    /// The scene file this simulation came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Simulated time, seconds.
    pub fn time(&self) -> f64 {
        self.data.ffi().time
    }

    /// Physics timestep, seconds.
    pub fn timestep(&self) -> f64 {
        self.data.model().opt().timestep
    }

    /// Advances the physics by `n` steps; fails when the state stops being finite.
    pub fn step(&mut self, n: usize) -> Result<(), SimError> {
        for _ in 0..n {
            self.data.step();
        }
        if !self.data.qpos().iter().all(|x| x.is_finite()) || !self.data.qvel().iter().all(|x| x.is_finite()) {
            return Err(SimError::Unstable { time: self.time() });
        }
        Ok(())
    }

    /// Recomputes positions, contacts and forces for the current state without advancing time.
    pub fn forward(&mut self) {
        self.data.forward();
    }

    // ---- arm ----------------------------------------------------------------------------

    /// Teleports the arm to `q` at rest with matching servo targets (set-up only, never
    /// during a trial).
    pub fn reset_arm(&mut self, q: &JointVector) {
        for i in 0..ARM_DOF {
            self.data.qpos_mut()[self.h.arm_qpos[i]] = q[i];
            self.data.qvel_mut()[self.h.arm_dof[i]] = 0.0;
        }
        self.set_arm_reference(q, &JointVector::zeros());
        self.data.forward();
    }

    /// Sets the arm servos' reference position `q` (rad) and velocity `qd` (rad/s). The
    /// velocity enters as feed-forward: the position actuator's force is
    /// `kp (ctrl − q) − kv q̇` and the joint's viscous friction `−d q̇`, so
    /// `ctrl = q_ref + ((kv + d)/kp) q̇_ref` makes the net torque `kp e + kv ė` (+ d ė).
    pub fn set_arm_reference(&mut self, q: &JointVector, qd: &JointVector) {
        for i in 0..ARM_DOF {
            let c = q[i] + self.h.arm_kv_over_kp[i] * qd[i];
            self.data.ctrl_mut()[self.h.arm_act[i]] = c;
        }
    }

    /// Arm joint angles, rad.
    pub fn arm_q(&self) -> JointVector {
        JointVector::from_fn(|i, _| self.data.qpos()[self.h.arm_qpos[i]])
    }

    /// Arm joint velocities, rad/s.
    pub fn arm_qd(&self) -> JointVector {
        JointVector::from_fn(|i, _| self.data.qvel()[self.h.arm_dof[i]])
    }

    /// Arm actuator torques, Nm (including the gravity compensation routed through them).
    pub fn arm_torque(&self) -> JointVector {
        JointVector::from_fn(|i, _| self.data.actuator_force()[self.h.arm_act[i]])
    }

    /// Arm joint limits from the model, rad: (lower, upper).
    pub fn arm_limits(&self) -> (JointVector, JointVector) {
        let r = self.data.model().jnt_range();
        let lo = JointVector::from_fn(|i, _| r[self.h.arm_joint[i]][0]);
        let hi = JointVector::from_fn(|i, _| r[self.h.arm_joint[i]][1]);
        (lo, hi)
    }

    /// Ground-truth pose of the `tcp` site in the base frame (for tests and scoring only).
    pub fn tcp_pose_truth(&self) -> Pose {
        let p = self.data.site_xpos()[self.h.tcp_site];
        let m = self.data.site_xmat()[self.h.tcp_site];
        pose_from_mj(&p, &m)
    }

    // ---- hand ---------------------------------------------------------------------------

    /// Sends targets to the hand's spread and finger motors.
    pub fn set_hand(&mut self, cmd: &HandCommand) {
        self.data.ctrl_mut()[self.h.hand_spread_act] = cmd.spread;
        for i in 0..3 {
            self.data.ctrl_mut()[self.h.hand_finger_act[i]] = cmd.fingers[i];
        }
    }

    /// Current hand command (the servo targets).
    pub fn hand_command(&self) -> HandCommand {
        HandCommand {
            spread: self.data.ctrl()[self.h.hand_spread_act],
            fingers: [0, 1, 2].map(|i| self.data.ctrl()[self.h.hand_finger_act[i]]),
        }
    }

    /// Teleports the hand joints to a state at rest (set-up only).
    pub fn reset_hand(&mut self, spread: f64, proximal: f64) {
        for &a in &self.h.hand_spread_qpos {
            self.data.qpos_mut()[a] = spread;
        }
        for i in 0..3 {
            self.data.qpos_mut()[self.h.hand_prox_qpos[i]] = proximal;
            self.data.qpos_mut()[self.h.hand_dist_qpos[i]] = proximal / 3.0;
        }
        self.set_hand(&HandCommand { spread, fingers: [proximal; 3] });
        self.data.forward();
    }

    /// Hand joint state and finger motor torques.
    pub fn hand_state(&self) -> HandState {
        let q = self.data.qpos();
        let qd = self.data.qvel();
        let f = self.data.actuator_force();
        HandState {
            spread: q[self.h.hand_spread_qpos[0]],
            proximal: [0, 1, 2].map(|i| q[self.h.hand_prox_qpos[i]]),
            distal: [0, 1, 2].map(|i| q[self.h.hand_dist_qpos[i]]),
            proximal_velocity: [0, 1, 2].map(|i| qd[self.h.hand_prox_dof[i]]),
            finger_torque: [0, 1, 2].map(|i| f[self.h.hand_finger_act[i]]),
        }
    }

    // ---- objects ------------------------------------------------------------------------

    /// The free objects of the scene, in model order.
    pub fn objects(&self) -> &[ObjectHandle] {
        &self.h.objects
    }

    /// Index of the object named `name`.
    pub fn object_index(&self, name: &str) -> Option<usize> {
        self.h.objects.iter().position(|o| o.name == name)
    }

    /// Ground-truth pose of object `i` (scoring and scenario set-up only).
    pub fn object_pose_truth(&self, i: usize) -> Pose {
        let o = &self.h.objects[i];
        let q = &self.data.qpos()[o.qpos..o.qpos + 7];
        Pose::from_parts(
            Translation3::new(q[0], q[1], q[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6])),
        )
    }

    /// Ground-truth shape of object `i` (its first geom), for scoring only: `None` when the
    /// geom is neither a box nor a cylinder.
    pub fn object_shape_truth(&self, i: usize) -> Option<ObjectShape> {
        let model = self.data.model();
        let body = self.h.objects.get(i)?.body;
        let g = model.geom_bodyid().iter().position(|b| *b as usize == body)?;
        let s = model.geom_size()[g];
        match model.geom_type()[g] {
            MjtGeomBase::mjGEOM_BOX => Some(ObjectShape::Box { size: [2.0 * s[0], 2.0 * s[1], 2.0 * s[2]] }),
            MjtGeomBase::mjGEOM_CYLINDER => Some(ObjectShape::Cylinder { radius: s[0], height: 2.0 * s[1] }),
            _ => None,
        }
    }

    /// Linear speed of object `i`, m/s.
    pub fn object_speed(&self, i: usize) -> f64 {
        let o = &self.h.objects[i];
        let v = &self.data.qvel()[o.qvel..o.qvel + 3];
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }

    /// Teleports object `i` to `pose` at rest (scenario set-up only: parking, or placing
    /// before a run starts).
    pub fn set_object_pose(&mut self, i: usize, pose: &Pose) {
        let o = self.h.objects[i].clone();
        let t = pose.translation.vector;
        let r = pose.rotation;
        let q = self.data.qpos_mut();
        q[o.qpos..o.qpos + 7].copy_from_slice(&[t.x, t.y, t.z, r.w, r.i, r.j, r.k]);
        self.data.qvel_mut()[o.qvel..o.qvel + 6].fill(0.0);
        self.data.forward();
    }

    /// Sets object `i`'s linear velocity (m/s), its spin to zero (scenario set-up and tests).
    pub fn set_object_velocity(&mut self, i: usize, v: &Vec3) {
        let o = self.h.objects[i].clone();
        let q = self.data.qvel_mut();
        q[o.qvel..o.qvel + 3].copy_from_slice(&[v.x, v.y, v.z]);
        q[o.qvel + 3..o.qvel + 6].fill(0.0);
    }

    // ---- the person's hand that brings objects (mocap) ----------------------------------

    /// Moves the mocap "human hand" to `pose`.
    pub fn set_human_hand(&mut self, pose: &Pose) {
        let t = pose.translation.vector;
        let r = pose.rotation;
        let m = self.h.human_mocap;
        self.data.mocap_pos_mut()[m] = [t.x, t.y, t.z];
        self.data.mocap_quat_mut()[m] = [r.w, r.i, r.j, r.k];
    }

    /// Pose of the mocap human hand.
    pub fn human_hand_pose(&self) -> Pose {
        let m = self.h.human_mocap;
        let p = self.data.mocap_pos()[m];
        let q = self.data.mocap_quat()[m];
        Pose::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])),
        )
    }

    /// Switches the weld that lets the human hand carry object `i` (the person holding it).
    /// Switching on keeps the current relative pose.
    pub fn set_carried(&mut self, i: usize, carried: bool) {
        let eq = self.h.objects[i].carry_weld;
        if carried {
            // Relative pose object-in-hand, written into the weld's data (relpos, relquat).
            let hand = self.human_hand_pose();
            let obj = self.object_pose_truth(i);
            let rel = hand.inverse() * obj;
            let t = rel.translation.vector;
            let r = rel.rotation;
            // SAFETY: eq_data is plain numeric model data that mj_step reads at the next
            // step; nothing else holds a reference into the model while this runs.
            let d = unsafe { &mut self.data.model_mut().eq_data_mut()[eq] };
            // weld data: anchor(3), relpos(3), relquat(4), torquescale(1)
            d[..11].copy_from_slice(&[0.0, 0.0, 0.0, t.x, t.y, t.z, r.w, r.i, r.j, r.k, 1.0]);
        }
        self.data.eq_active_mut()[eq] = carried;
    }

    // ---- contacts -----------------------------------------------------------------------

    /// Every current contact, classified by what touches what.
    pub fn contacts(&self) -> Vec<Contact> {
        let model = self.data.model();
        // SAFETY: the contact array is valid after any step/forward, which every public
        // method that changes the state runs.
        let contacts = self.data.contact();
        let mut out = Vec::with_capacity(contacts.len());
        for (k, c) in contacts.iter().enumerate() {
            let g1 = c.geom[0];
            let g2 = c.geom[1];
            if g1 < 0 || g2 < 0 {
                continue;
            }
            let (g1, g2) = (g1 as usize, g2 as usize);
            let force = self.data.contact_force(k);
            out.push(Contact {
                a: self.h.geom_class[g1],
                b: self.h.geom_class[g2],
                geom_a: model.id_to_name(MjtObjBase::mjOBJ_GEOM, g1).unwrap_or("?").to_string(),
                geom_b: model.id_to_name(MjtObjBase::mjOBJ_GEOM, g2).unwrap_or("?").to_string(),
                dist: c.dist,
                normal_force: force[0],
            });
        }
        out
    }

    /// Every current contact as (class a, class b, geom a, geom b), without names (cheap).
    pub fn contact_classes(&self) -> Vec<(GeomClass, GeomClass, usize, usize)> {
        self.data
            .contact()
            .iter()
            .filter(|c| c.geom[0] >= 0 && c.geom[1] >= 0)
            .map(|c| {
                let (a, b) = (c.geom[0] as usize, c.geom[1] as usize);
                (self.h.geom_class[a], self.h.geom_class[b], a, b)
            })
            .collect()
    }

    // ---- camera ---------------------------------------------------------------------------

    /// Ground-truth pose of a Kinect camera in the base frame, optical convention
    /// (scoring of the calibration only; the pipeline reads its calibration file).
    pub fn camera_pose_truth(&self, cam: CameraKind) -> Pose {
        let id = match cam {
            CameraKind::Depth => self.h.depth_cam,
            CameraKind::Rgb => self.h.rgb_cam,
        };
        self.camera_pose(id)
    }

    /// The pose of MuJoCo camera `id` in the base frame, optical convention.
    fn camera_pose(&self, id: usize) -> Pose {
        let p = self.data.cam_xpos()[id];
        let m = self.data.cam_xmat()[id];
        // MuJoCo camera frame: x right, y up, looking along -z. Optical: x right, y down, z forward.
        let r = Matrix3::new(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]);
        let flip = Matrix3::from_diagonal(&Vec3::new(1.0, -1.0, -1.0));
        crate::math::pose_from_parts(Vec3::new(p[0], p[1], p[2]), r * flip)
    }

    /// Renders the 320×240 Kinect depth frame: planar depth in metres, 0 where nothing is hit.
    pub fn render_depth(&mut self) -> Result<DepthImage, SimError> {
        self.renderers.depth(&mut self.data, self.h.depth_cam, None)
    }

    /// [`Sim::render_depth`] with only the pixels of `window` drawn (the same values as the
    /// whole frame's, bit for bit); every other pixel is 0, as where nothing is hit.
    pub fn render_depth_within(&mut self, window: DepthWindow) -> Result<DepthImage, SimError> {
        self.renderers.depth(&mut self.data, self.h.depth_cam, Some(window))
    }

    /// Draws every later depth frame also whole and afresh and compares the frame given with it
    /// (counted in [`Self::depth_frame_counts`]): a check that a frame reused or read through a
    /// window is the render, bit for bit.
    pub fn verify_depth_frames(&mut self, on: bool) {
        self.renderers.set_verify(on);
    }

    /// How many depth frames were asked for, and how many of them were drawn.
    pub fn depth_frame_counts(&self) -> FrameCounts {
        self.renderers.depth_counts()
    }

    /// Renders the 640×480 RGB frame of the Kinect's colour camera.
    pub fn render_rgb(&mut self) -> Result<RgbImage, SimError> {
        self.renderers.rgb(&mut self.data, self.h.rgb_cam)
    }

    /// The camera that [`Sim::render_view`] draws from: the scene's `overview` camera (a fixed
    /// third-person view for people), or the Kinect's colour camera where it has none.
    fn view_cam(&self) -> usize {
        self.h.view_cam.unwrap_or(self.h.rgb_cam)
    }

    /// Renders the 640×480 colour frame people watch a run by (see [`Sim::view_camera`]).
    pub fn render_view(&mut self) -> Result<RgbImage, SimError> {
        let cam = self.view_cam();
        self.renderers.rgb(&mut self.data, cam)
    }

    /// The pose (base frame, optical convention) and the intrinsics of [`Sim::render_view`]'s
    /// frame, to draw points of the world into it: a pinhole at the image centre with the
    /// camera's vertical field of view.
    pub fn view_camera(&self) -> (Pose, Intrinsics) {
        let id = self.view_cam();
        let fovy = self.data.model().cam_fovy()[id].to_radians();
        let focal = render::RGB_H as f64 / 2.0 / (fovy / 2.0).tan();
        (self.camera_pose(id), Intrinsics::centred(render::RGB_W, render::RGB_H, focal))
    }

    /// Renders the depth camera's own 640×480 grayscale image (the IR image with the
    /// projector covered, as used for calibration).
    pub fn render_ir(&mut self) -> Result<GrayImage, SimError> {
        let rgb = self.renderers.rgb(&mut self.data, self.h.depth_cam)?;
        Ok(GrayImage::from_rgb(&rgb))
    }

    /// Intrinsics of the rendered depth frame.
    pub fn depth_intrinsics(&self) -> Intrinsics {
        kinect_depth_intrinsics()
    }

    /// Depth at pixel (u, v) of the depth frame by a MuJoCo ray cast through the pixel centre
    /// (independent of the renderer): planar depth, metres; `None` when the ray hits nothing
    /// among the rendered geom groups (0–2).
    pub fn ray_depth(&mut self, u: f64, v: f64) -> Option<f64> {
        let k = kinect_depth_intrinsics();
        let cam = self.camera_pose_truth(CameraKind::Depth);
        let dir_cam = k.ray(u, v);
        let dir = cam.rotation * dir_cam;
        let origin = cam.translation.vector;
        let groups: [u8; 6] = [1, 1, 1, 0, 0, 0];
        let (geom, dist) =
            self.data.ray(&[origin.x, origin.y, origin.z], &[dir.x, dir.y, dir.z], Some(&groups), true, None, None);
        geom?;
        if dist < 0.0 {
            return None;
        }
        Some(dist * dir_cam.z)
    }

    /// Shows this simulation in the viewer's window from now on (feature `viewer`): sends the
    /// window a copy of the model; fails when the window is gone.
    #[cfg(feature = "viewer")]
    pub fn open_viewer(&mut self, link: ViewerLink) -> Result<(), SimError> {
        link.open(self.data.model())?;
        self.viewer = Some(link);
        Ok(())
    }

    /// Sends the current state to the viewer's window, once it is due at the viewer's speed
    /// (this waits); false once the window was closed, true when no viewer is open.
    #[cfg(feature = "viewer")]
    pub fn sync_viewer(&mut self) -> bool {
        match self.viewer.as_mut() {
            Some(link) => link.show(&self.data),
            None => true,
        }
    }

    /// What the ray through depth pixel (u, v) hits first (tests and scoring).
    pub fn ray_class(&mut self, u: f64, v: f64) -> Option<GeomClass> {
        let k = kinect_depth_intrinsics();
        let cam = self.camera_pose_truth(CameraKind::Depth);
        let dir = cam.rotation * k.ray(u, v);
        let o = cam.translation.vector;
        let groups: [u8; 6] = [1, 1, 1, 0, 0, 0];
        let (geom, _) = self.data.ray(&[o.x, o.y, o.z], &[dir.x, dir.y, dir.z], Some(&groups), true, None, None);
        geom.map(|g| self.h.geom_class[g])
    }

    /// Number of geoms in the model.
    pub fn geom_count(&self) -> usize {
        self.data.model().ffi().ngeom as usize
    }

    /// Every geom of the model with its type, MuJoCo size parameters and world pose at the
    /// current state (read-only; tests cross-check the planner's workcell file against it).
    pub fn geoms(&self) -> Vec<GeomInfo> {
        let model = self.data.model();
        let types = model.geom_type();
        let sizes = model.geom_size();
        let xpos = self.data.geom_xpos();
        let xmat = self.data.geom_xmat();
        (0..self.geom_count())
            .map(|g| GeomInfo {
                name: model.id_to_name(MjtObjBase::mjOBJ_GEOM, g).unwrap_or("").to_string(),
                kind: match types[g] {
                    MjtGeomBase::mjGEOM_PLANE => GeomKind::Plane,
                    MjtGeomBase::mjGEOM_SPHERE => GeomKind::Sphere,
                    MjtGeomBase::mjGEOM_CAPSULE => GeomKind::Capsule,
                    MjtGeomBase::mjGEOM_CYLINDER => GeomKind::Cylinder,
                    MjtGeomBase::mjGEOM_BOX => GeomKind::Box,
                    _ => GeomKind::Other,
                },
                size: sizes[g],
                pose: pose_from_mj(&xpos[g], &xmat[g]),
            })
            .collect()
    }
}

fn pose_from_mj(p: &[f64; 3], m: &[f64; 9]) -> Pose {
    let r = Matrix3::new(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]);
    crate::math::pose_from_parts(Vec3::new(p[0], p[1], p[2]), r)
}
