//! Scenarios: which objects arrive, where and when, and how the camera behaves. A scenario is a
//! TOML file (documented in the README) or the built-in paper experiment.
//!
//! Table poses are in the base frame: `x, y` of the object's centre on the table (m) and its yaw
//! about z (degrees); the object stands upright on the table top.

pub use super::objects::{
    FieldError, MAX_MASS, MIN_SIDE_GRASP_HEIGHT, ObjectEntry, Placement, Preset, RandomWord, grasp_width,
    max_grasp_width,
};
use crate::math::{ObjectShape, Pose, Vec3};
use crate::sim::ObjectBody;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Height of the table top in the base frame, m (scenes/table_clearing.xml).
pub const TABLE_TOP_Z: f64 = 0.53;
/// The table top's extent, m: x in [-0.95, -0.35], y in [-0.50, 0.30].
pub const TABLE_X: (f64, f64) = (-0.95, -0.35);
/// See [`TABLE_X`].
pub const TABLE_Y: (f64, f64) = (-0.50, 0.30);
/// Where `"random"` placements and the default trial distribution put object centres: the
/// served region of the default scene, measured by `kinect-grasp map` and committed as
/// `scenes/served_region.toml` (see [`super::served::ServedRegion`]).
pub fn served_region() -> &'static super::served::ServedRegion {
    super::served::ServedRegion::default_map()
}

/// A centre drawn uniformly over the served region where a footprint of radius `r` lies wholly
/// on the table and within `[xr, yr]` (`None` after `tries` draws that all fell outside).
pub fn draw_served_centre<R: Rng>(rng: &mut R, r: f64, xr: [f64; 2], yr: [f64; 2], tries: usize) -> Option<(f64, f64)> {
    let region = served_region();
    let b = region.bounds()?;
    let xs = [xr[0].max(TABLE_X.0 + r).max(b[0]), xr[1].min(TABLE_X.1 - r).min(b[1])];
    let ys = [yr[0].max(TABLE_Y.0 + r).max(b[2]), yr[1].min(TABLE_Y.1 - r).min(b[3])];
    if xs[0] > xs[1] || ys[0] > ys[1] {
        return None;
    }
    (0..tries).find_map(|_| {
        let (x, y) = (rng.random_range(xs[0]..=xs[1]), rng.random_range(ys[0]..=ys[1]));
        region.contains(x, y).then_some((x, y))
    })
}
/// Yaw range the arm serves for boxes, degrees: their grasp faces are the ends of the long axis,
/// reachable while that axis points within ±30° of the arm (a box is symmetric under a half
/// turn, so this covers 150°..210° too). Cylinders are served at any yaw.
pub const SERVED_BOX_YAW_DEG: f64 = 30.0;
/// Errors reading a scenario file: they name the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Unreadable file.
    #[error("scenario file {path}: cannot read it ({message})")]
    Unreadable {
        /// File.
        path: PathBuf,
        /// OS message.
        message: String,
    },
    /// Bad TOML or a bad field.
    #[error("scenario file {path}: {message}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// What and where (the field), and the fix.
        message: String,
    },
}

/// Camera noise model (`noise = "kinect"` or `"none"`).
pub use crate::camera::NoiseKind;

/// A scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Seed for random placements and camera noise.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Camera noise.
    #[serde(default)]
    pub noise: NoiseKind,
    /// Camera frame rate, Hz (the Kinect's 30 by default).
    #[serde(default = "default_hz")]
    pub camera_hz: f64,
    /// Simulated time limit, s.
    #[serde(default = "default_max_time")]
    pub max_time_s: f64,
    /// The objects.
    pub objects: Vec<ObjectEntry>,
}

fn default_seed() -> u64 {
    1
}
fn default_hz() -> f64 {
    30.0
}
fn default_max_time() -> f64 {
    150.0
}

/// An object of a resolved scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioObject {
    /// Body to build.
    pub body: ObjectBody,
    /// Where it is put down (centre of its base on the table, yaw about z).
    pub pose: Pose,
    /// When the person starts bringing it, s.
    pub arrive_s: f64,
    /// Why it will not be attempted (too big, off the table, overlapping...), if so.
    pub skip_reason: Option<String>,
}

/// A resolved scenario: every object with a concrete pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Seed (placements were drawn from it; the camera noise uses it too).
    pub seed: u64,
    /// Camera noise.
    pub noise: NoiseKind,
    /// Camera frame rate, Hz.
    pub camera_hz: f64,
    /// Time limit, s.
    pub max_time_s: f64,
    /// Objects in arrival order.
    pub objects: Vec<ScenarioObject>,
}

/// Table pose of an upright object whose base centre is at (x, y) with yaw (rad).
pub fn table_pose(shape: &ObjectShape, x: f64, y: f64, yaw: f64) -> Pose {
    Pose::from_parts(
        nalgebra::Translation3::new(x, y, TABLE_TOP_Z + shape.height() / 2.0),
        nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    )
}

impl ScenarioFile {
    /// Reads and checks a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Unreadable { path: path.to_path_buf(), message: e.to_string() })?;
        let f: ScenarioFile = toml::from_str(&text)
            .map_err(|e| ScenarioError::Invalid { path: path.to_path_buf(), message: e.to_string() })?;
        f.check().map_err(|e| ScenarioError::Invalid { path: path.to_path_buf(), message: e.to_string() })?;
        Ok(f)
    }

    /// Field-level checks; the error names the field.
    pub fn check(&self) -> Result<(), FieldError> {
        if !(self.camera_hz > 0.0 && self.camera_hz <= 120.0) {
            return Err(FieldError::new("camera_hz", format!("{}: must be in (0, 120]", self.camera_hz)));
        }
        if !(self.max_time_s > 0.0 && self.max_time_s <= 3600.0) {
            return Err(FieldError::new("max_time_s", format!("{}: must be in (0, 3600]", self.max_time_s)));
        }
        if self.objects.is_empty() {
            return Err(FieldError::new("objects", "at least one [[objects]] entry is needed"));
        }
        let mut names = std::collections::HashSet::new();
        for (i, o) in self.objects.iter().enumerate() {
            let at = format!("objects[{i}]");
            Self::check_object(o, i, &mut names).map_err(|e| e.within(&at))?;
        }
        Ok(())
    }

    /// The checks of object `i` of a scenario file; `names` holds the names seen before it.
    fn check_object(
        o: &ObjectEntry,
        i: usize,
        names: &mut std::collections::HashSet<String>,
    ) -> Result<(), FieldError> {
        o.check()?;
        if let Some(e) = o.misplaced_field(true) {
            return Err(e);
        }
        match o.arrive_s {
            None => return Err(FieldError::new("arrive_s", "give when the person starts bringing it, s")),
            Some(t) if !(t >= 0.0 && t.is_finite()) => {
                return Err(FieldError::new("arrive_s", format!("{t}: must be a time >= 0 s")));
            }
            Some(_) => {}
        }
        match o.pose {
            None => return Err(FieldError::new("pose", "give a table pose { x, y, yaw_deg } or \"random\"")),
            Some(Placement::At { x, y, yaw_deg }) if ![x, y, yaw_deg].iter().all(|v| v.is_finite()) => {
                return Err(FieldError::new("pose", "x, y and yaw_deg must be finite numbers"));
            }
            Some(_) => {}
        }
        let name = o.resolved_name(i);
        if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') || name.is_empty() {
            return Err(FieldError::new("name", format!("'{name}': use letters, digits and '_'")));
        }
        if !names.insert(name.clone()) {
            return Err(FieldError::new("name", format!("'{name}': names must be unique")));
        }
        Ok(())
    }

    /// Draws the random placements and checks what can be attempted.
    pub fn resolve(&self) -> Scenario {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed ^ 0x5ce7_a410);
        let mut placed: Vec<(Vec3, f64)> = Vec::new();
        let mut objects = Vec::new();
        let mut order: Vec<usize> = (0..self.objects.len()).collect();
        let arrival = |o: &ObjectEntry| o.arrive_s.unwrap_or(0.0);
        order.sort_by(|a, b| arrival(&self.objects[*a]).total_cmp(&arrival(&self.objects[*b])));
        for i in order {
            let o = &self.objects[i];
            let Ok((shape, mass, color)) = o.body() else { continue };
            let name = o.resolved_name(i);
            let r = shape.footprint_radius();
            let mut skip: Option<String> = None;
            let pose = match o.pose.unwrap_or(Placement::Random(RandomWord::Random)) {
                Placement::At { x, y, yaw_deg } => {
                    let p = table_pose(&shape, x, y, yaw_deg.to_radians());
                    let on_table = x - r >= TABLE_X.0 && x + r <= TABLE_X.1 && y - r >= TABLE_Y.0 && y + r <= TABLE_Y.1;
                    if !on_table {
                        skip = Some(format!("off the table: ({x:.3}, {y:.3}) with footprint radius {r:.3} m"));
                    } else if placed.iter().any(|(c, rr)| (c.xy() - p.translation.vector.xy()).norm() < r + rr + 0.01) {
                        skip = Some(format!("overlaps an earlier object at ({x:.3}, {y:.3})"));
                    }
                    p
                }
                Placement::Random(_) => {
                    let mut pose = None;
                    for _ in 0..500 {
                        let Some((x, y)) =
                            draw_served_centre(&mut rng, r, [TABLE_X.0, TABLE_X.1], [TABLE_Y.0, TABLE_Y.1], 200)
                        else {
                            break;
                        };
                        let yaw = match shape {
                            ObjectShape::Box { .. } => {
                                let m = SERVED_BOX_YAW_DEG.to_radians();
                                rng.random_range(-m..=m)
                            }
                            ObjectShape::Cylinder { .. } => {
                                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
                            }
                        };
                        let p = table_pose(&shape, x, y, yaw);
                        if placed.iter().all(|(c, rr)| (c.xy() - p.translation.vector.xy()).norm() >= r + rr + 0.04) {
                            pose = Some(p);
                            break;
                        }
                    }
                    match pose {
                        Some(p) => p,
                        None => {
                            skip = Some("no free place on the table for a random placement".into());
                            table_pose(&shape, TABLE_X.0 + r, TABLE_Y.0 + r, 0.0)
                        }
                    }
                }
            };
            let width = grasp_width(&shape);
            let max_width = max_grasp_width(&shape);
            if skip.is_none() && width > max_width {
                skip =
                    Some(format!("too big for the hand: {width:.3} m across the grasped face (at most {max_width} m)"));
            }
            if skip.is_none() && shape.height() < MIN_SIDE_GRASP_HEIGHT {
                skip = Some(format!(
                    "too low for a side grasp: {:.3} m tall (at least {MIN_SIDE_GRASP_HEIGHT} m)",
                    shape.height()
                ));
            }
            if skip.is_none() && mass > MAX_MASS {
                skip = Some(format!("too heavy: {mass:.2} kg (at most {MAX_MASS} kg)"));
            }
            if skip.is_none() {
                placed.push((pose.translation.vector, r));
            }
            objects.push(ScenarioObject {
                body: ObjectBody {
                    name,
                    shape,
                    mass,
                    friction: o.friction.unwrap_or(0.8),
                    rgba: [color[0], color[1], color[2], 1.0],
                },
                pose,
                arrive_s: arrival(o),
                skip_reason: skip,
            });
        }
        Scenario { seed: self.seed, noise: self.noise, camera_hz: self.camera_hz, max_time_s: self.max_time_s, objects }
    }

    /// The paper's experiment: chips can, cookie box, canned jar placed one after another, the
    /// second while the arm is busy with the first.
    pub fn paper_experiment(seed: u64) -> Self {
        let at = |x: f64, y: f64, yaw_deg: f64| Placement::At { x, y, yaw_deg };
        let entry = |preset: Preset, pose: Placement, arrive_s: f64| ObjectEntry {
            pose: Some(pose),
            arrive_s: Some(arrive_s),
            ..ObjectEntry::of_preset(preset)
        };
        ScenarioFile {
            seed,
            noise: NoiseKind::Kinect,
            camera_hz: 30.0,
            max_time_s: 150.0,
            objects: vec![
                // the chips can at the paper's grasp point (-0.587, -0.260, 0.642)
                entry(Preset::ChipsCan, at(-0.6245, -0.26, 0.0), 1.0),
                entry(Preset::CookieBox, at(-0.62, 0.05, 20.0), 8.0),
                entry(Preset::CannedJar, at(-0.68, -0.12, 0.0), 45.0),
            ],
        }
    }
}

use rand::SeedableRng;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_experiment_resolves_with_nothing_skipped() {
        let s = ScenarioFile::paper_experiment(1);
        s.check().expect("valid");
        let r = s.resolve();
        assert_eq!(r.objects.len(), 3);
        assert!(r.objects.iter().all(|o| o.skip_reason.is_none()), "{:?}", r.objects);
        // the chips can's left face centre is the paper's grasp point (x, y) within 1 cm
        let can = &r.objects[0];
        let c = can.pose.translation.vector;
        assert!((c.x + 0.0375 - (-0.587)).abs() < 0.01 && (c.y - (-0.26)).abs() < 0.01);
        assert!((c.z - 0.645).abs() < 0.005);
    }

    #[test]
    fn the_scenario_file_is_the_built_in_experiment() {
        let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/paper_experiment.toml");
        let f = ScenarioFile::load(&p).expect("loads");
        assert_eq!(f.resolve(), ScenarioFile::paper_experiment(1).resolve());
    }

    #[test]
    fn bad_fields_are_named() {
        let text = r#"
            [[objects]]
            kind = "sphere"
            pose = "random"
            arrive_s = 1.0
        "#;
        let e = toml::from_str::<ScenarioFile>(text).expect_err("sphere is not a kind");
        assert!(e.to_string().contains("sphere"), "{e}");
        let f: ScenarioFile =
            toml::from_str(&text.replace("kind = \"sphere\"", "preset = \"chips_can\"\nmass = -2.0")).expect("parses");
        let e = f.check().expect_err("negative mass");
        assert_eq!(e.field, "objects[0].mass", "{e}");
        let f: ScenarioFile =
            toml::from_str(&text.replace("kind = \"sphere\"", "preset = \"chips_can\"\nweight = 2.0")).expect("parses");
        assert_eq!(f.check().expect_err("a spec's field").field, "objects[0].weight");
        let unknown =
            toml::from_str::<ScenarioFile>("colour = 3\n[[objects]]\npreset='chips_can'\npose='random'\narrive_s=0");
        assert!(unknown.is_err());
    }

    #[test]
    fn too_big_off_table_and_overlapping_objects_are_skipped_with_reasons() {
        let text = r#"
            seed = 3
            [[objects]]
            name = "wide"
            kind = "box"
            size = [0.3, 0.25, 0.2]
            pose = { x = -0.6, y = -0.2 }
            arrive_s = 0.0
            [[objects]]
            preset = "chips_can"
            pose = { x = -1.5, y = 0.0 }
            arrive_s = 1.0
            [[objects]]
            preset = "canned_jar"
            pose = { x = -0.6, y = -0.2 }
            arrive_s = 2.0
            [[objects]]
            name = "ok"
            kind = "cylinder"
            radius = 0.03
            height = 0.15
            pose = "random"
            arrive_s = 3.0
        "#;
        let f: ScenarioFile = toml::from_str(text).expect("parses");
        f.check().expect("valid fields");
        let r = f.resolve();
        assert!(r.objects[0].skip_reason.as_deref().unwrap_or("").contains("too big"));
        assert!(r.objects[1].skip_reason.as_deref().unwrap_or("").contains("off the table"));
        // the jar is placed where "wide" would be: "wide" is skipped, so it does not overlap,
        // but it is too low? No: 0.11 m >= 0.10 m. It must be accepted.
        assert!(r.objects[2].skip_reason.is_none(), "{:?}", r.objects[2].skip_reason);
        assert!(r.objects[3].skip_reason.is_none());
    }

    #[test]
    fn random_placements_are_seeded() {
        let mut f = ScenarioFile::paper_experiment(9);
        for o in &mut f.objects {
            o.pose = Some(Placement::Random(RandomWord::Random));
        }
        assert_eq!(f.resolve(), f.resolve());
        let mut g = f.clone();
        g.seed = 10;
        assert_ne!(f.resolve().objects[0].pose, g.resolve().objects[0].pose);
    }
}
