//! The trial distribution (a TOML spec file, documented in the README): which objects, their
//! size/mass/friction jitter, the table region and yaw range, how many objects a trial brings
//! and when, camera noise, trial length. Every trial's scenario is drawn from it with the
//! trial's own seed.

use crate::math::ObjectShape;
use crate::task::scenario::{
    FieldError, MAX_MASS, MIN_SIDE_GRASP_HEIGHT, NoiseKind, ObjectEntry, Placement, Preset, SERVED_BOX_YAW_DEG,
    ScenarioFile, TABLE_X, TABLE_Y, grasp_width, max_grasp_width,
};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Errors reading a spec: file and field named.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// Unreadable.
    #[error("spec file {path}: cannot read it ({message})")]
    Unreadable {
        /// File.
        path: PathBuf,
        /// OS message.
        message: String,
    },
    /// Bad field.
    #[error("spec file {path}: {message}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// Field and fix.
        message: String,
    },
}

/// The distribution of trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialSpec {
    /// Object types (the same schema as a scenario file's objects, less `pose` and `arrive_s`).
    #[serde(default = "paper_objects")]
    pub objects: Vec<ObjectEntry>,
    /// Objects per trial, inclusive range.
    #[serde(default = "default_count")]
    pub objects_per_trial: [usize; 2],
    /// Relative size jitter (± fraction of each dimension).
    #[serde(default = "default_size_jitter")]
    pub size_jitter: f64,
    /// Relative mass jitter (± fraction).
    #[serde(default = "default_mass_jitter")]
    pub mass_jitter: f64,
    /// Table friction range.
    #[serde(default = "default_friction")]
    pub friction: [f64; 2],
    /// Region x range of object centres, m (the default: the whole table); centres are drawn
    /// only where it meets the served region (`scenes/served_region.toml`).
    #[serde(default = "default_region_x")]
    pub region_x: [f64; 2],
    /// Region y range, m.
    #[serde(default = "default_region_y")]
    pub region_y: [f64; 2],
    /// Yaw range, degrees (objects may set their own).
    #[serde(default = "default_yaw")]
    pub yaw_deg: [f64; 2],
    /// Free gap kept between the footprints of a trial's objects, m (room for the hand).
    #[serde(default = "default_clearance")]
    pub clearance_m: f64,
    /// Arrival of the first object, s.
    #[serde(default = "default_first")]
    pub first_arrival_s: [f64; 2],
    /// Gap between arrivals, s (short gaps put objects down while the arm is busy).
    #[serde(default = "default_gap")]
    pub arrival_gap_s: [f64; 2],
    /// Camera noise.
    #[serde(default)]
    pub noise: NoiseKind,
    /// Camera frame rate, Hz.
    #[serde(default = "default_hz")]
    pub camera_hz: f64,
    /// Simulated time limit per object, s (the trial gets this × objects + the last arrival).
    #[serde(default = "default_time_per_object")]
    pub time_per_object_s: f64,
}

fn paper_objects() -> Vec<ObjectEntry> {
    [Preset::ChipsCan, Preset::CookieBox, Preset::CannedJar]
        .into_iter()
        .map(|p| ObjectEntry {
            // boxes are served with the long axis within ±30° of the arm (see SERVED_BOX_YAW_DEG)
            yaw_deg: matches!(p.body().0, ObjectShape::Box { .. }).then_some([-SERVED_BOX_YAW_DEG, SERVED_BOX_YAW_DEG]),
            ..ObjectEntry::of_preset(p)
        })
        .collect()
}
fn default_count() -> [usize; 2] {
    [1, 3]
}
fn default_size_jitter() -> f64 {
    0.10
}
fn default_mass_jitter() -> f64 {
    0.25
}
fn default_friction() -> [f64; 2] {
    [0.5, 1.0]
}
fn default_region_x() -> [f64; 2] {
    [TABLE_X.0, TABLE_X.1]
}
fn default_region_y() -> [f64; 2] {
    [TABLE_Y.0, TABLE_Y.1]
}
fn default_yaw() -> [f64; 2] {
    [-180.0, 180.0]
}
fn default_clearance() -> f64 {
    0.03
}
fn default_first() -> [f64; 2] {
    [0.5, 2.0]
}
fn default_gap() -> [f64; 2] {
    [4.0, 25.0]
}
fn default_hz() -> f64 {
    30.0
}
fn default_time_per_object_s() -> f64 {
    45.0
}
use default_time_per_object_s as default_time_per_object;

impl Default for TrialSpec {
    fn default() -> Self {
        // every field's serde default
        toml::from_str("").unwrap_or_else(|_| unreachable!("an empty spec uses the defaults"))
    }
}

/// What was drawn for one object of a trial.
struct Drawn {
    /// Scale of every dimension.
    size_scale: f64,
    /// Scale of the mass.
    mass_scale: f64,
    /// Friction against the table.
    friction: f64,
    /// Where it is put down.
    pose: Placement,
    /// When the person starts bringing it, s.
    arrive_s: f64,
}

fn range_ok(r: [f64; 2], lo: f64, hi: f64) -> bool {
    r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] && r[0] >= lo && r[1] <= hi
}

impl TrialSpec {
    /// Reads and checks a spec file.
    pub fn load(path: &Path) -> Result<Self, SpecError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SpecError::Unreadable { path: path.to_path_buf(), message: e.to_string() })?;
        let s: TrialSpec = toml::from_str(&text)
            .map_err(|e| SpecError::Invalid { path: path.to_path_buf(), message: e.to_string() })?;
        s.check().map_err(|e| SpecError::Invalid { path: path.to_path_buf(), message: e.to_string() })?;
        Ok(s)
    }

    /// Checks ranges and that every object type can ever fit the hand; the error names the field.
    pub fn check(&self) -> Result<(), FieldError> {
        let bad = |field: &str, message: String| Err(FieldError::new(field, message));
        if self.objects.is_empty() {
            return bad("objects", "give at least one [[objects]] entry".into());
        }
        let [n0, n1] = self.objects_per_trial;
        if n0 == 0 || n0 > n1 || n1 > 6 {
            return bad("objects_per_trial", format!("[{n0}, {n1}]: need 1 <= min <= max <= 6"));
        }
        if !(0.0..0.5).contains(&self.size_jitter) {
            return bad("size_jitter", format!("{}: must be in [0, 0.5)", self.size_jitter));
        }
        if !(0.0..0.9).contains(&self.mass_jitter) {
            return bad("mass_jitter", format!("{}: must be in [0, 0.9)", self.mass_jitter));
        }
        if !range_ok(self.friction, 0.05, 3.0) {
            return bad("friction", format!("{:?}: need 0.05 <= min <= max <= 3", self.friction));
        }
        for (field, r, table) in [("region_x", self.region_x, TABLE_X), ("region_y", self.region_y, TABLE_Y)] {
            if !range_ok(r, table.0, table.1) {
                return bad(field, format!("{r:?}: must be an increasing range on the table {table:?}"));
            }
        }
        if !range_ok(self.yaw_deg, -360.0, 360.0) {
            return bad("yaw_deg", format!("{:?}: need an increasing range within [-360, 360]", self.yaw_deg));
        }
        if !(self.clearance_m >= 0.0 && self.clearance_m <= 0.5) {
            return bad("clearance_m", format!("{}: must be in [0, 0.5] m", self.clearance_m));
        }
        for (field, r) in [("first_arrival_s", self.first_arrival_s), ("arrival_gap_s", self.arrival_gap_s)] {
            if !range_ok(r, 0.0, 600.0) {
                return bad(field, format!("{r:?}: need an increasing range within [0, 600] s"));
            }
        }
        if !(self.camera_hz > 0.0 && self.camera_hz <= 120.0) {
            return bad("camera_hz", format!("{}: must be in (0, 120]", self.camera_hz));
        }
        if !(self.time_per_object_s >= 5.0 && self.time_per_object_s <= 600.0) {
            return bad("time_per_object_s", format!("{}: must be in [5, 600]", self.time_per_object_s));
        }
        for (i, o) in self.objects.iter().enumerate() {
            self.check_object(o).map_err(|e| e.within(&format!("objects[{i}]")))?;
        }
        Ok(())
    }

    /// The checks of one object type: its fields, and that the jitter can make it fit the hand.
    fn check_object(&self, o: &ObjectEntry) -> Result<(), FieldError> {
        o.check()?;
        if let Some(e) = o.misplaced_field(false) {
            return Err(e);
        }
        if let Some(w) = o.weight.filter(|w| !(*w > 0.0 && w.is_finite())) {
            return Err(FieldError::new("weight", format!("{w}: must be > 0")));
        }
        if let Some(y) = o.yaw_deg.filter(|y| !range_ok(*y, -360.0, 360.0)) {
            return Err(FieldError::new("yaw_deg", format!("{y:?}: need an increasing range within [-360, 360]")));
        }
        let (shape, mass, _) = o.body()?;
        // the smallest the jitter can make it must fit the hand, and the largest be high enough
        let width = grasp_width(&shape) * (1.0 - self.size_jitter);
        if width > max_grasp_width(&shape) {
            return Err(FieldError::new(
                "size",
                format!(
                    "can never fit the hand: at least {width:.3} m across the grasped face (max {} m)",
                    max_grasp_width(&shape)
                ),
            ));
        }
        let tallest = shape.height() * (1.0 + self.size_jitter);
        if tallest < MIN_SIDE_GRASP_HEIGHT {
            return Err(FieldError::new(
                "height",
                format!("can never be side-grasped: at most {tallest:.3} m tall (min {MIN_SIDE_GRASP_HEIGHT} m)"),
            ));
        }
        if mass * (1.0 - self.mass_jitter) > MAX_MASS {
            return Err(FieldError::new("mass", format!("always too heavy ({mass} kg, max {MAX_MASS} kg)")));
        }
        Ok(())
    }

    /// The scenario entry of object type `o` as drawn: the `k`-th object of its trial.
    fn entry(&self, o: &ObjectEntry, k: usize, d: &Drawn) -> ObjectEntry {
        let base_name = o.name.clone().unwrap_or_else(|| match (o.preset, o.kind) {
            (Some(p), _) => p.name().to_string(),
            (None, Some(kind)) => kind.as_str().to_string(),
            (None, None) => "object".into(),
        });
        // an entry that does not resolve (checked specs have none) keeps what it gives
        let (shape, mass, color) = o.body().map(|(s, m, c)| (Some(s), m, c)).unwrap_or((None, 0.25, [0.6; 3]));
        let (size, radius, height) = match shape {
            Some(ObjectShape::Box { size }) => (Some(size), None, None),
            Some(ObjectShape::Cylinder { radius, height }) => (None, Some(radius), Some(height)),
            None => (o.size, o.radius, o.height),
        };
        ObjectEntry {
            name: Some(format!("{base_name}_{k}")),
            preset: None,
            kind: shape.map(|s| s.kind()).or(o.kind),
            size: size.map(|s| s.map(|x| x * d.size_scale)),
            radius: radius.map(|r| r * d.size_scale),
            height: height.map(|h| h * d.size_scale),
            mass: Some(mass * d.mass_scale),
            friction: Some(o.friction.unwrap_or(d.friction)),
            color: Some(color),
            pose: Some(d.pose),
            arrive_s: Some(d.arrive_s),
            weight: None,
            yaw_deg: None,
        }
    }

    /// Draws one trial's scenario from the distribution.
    pub fn draw(&self, seed: u64) -> ScenarioFile {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = rng.random_range(self.objects_per_trial[0]..=self.objects_per_trial[1]);
        let weight = |o: &ObjectEntry| o.weight.unwrap_or(1.0);
        let total: f64 = self.objects.iter().map(weight).sum();
        let mut t = rng.random_range(self.first_arrival_s[0]..=self.first_arrival_s[1]);
        let mut objects = Vec::with_capacity(n);
        let mut placed: Vec<(f64, f64, f64)> = Vec::new();
        for k in 0..n {
            let mut pick = rng.random_range(0.0..total);
            let mut idx = 0;
            for (i, o) in self.objects.iter().enumerate() {
                if pick < weight(o) {
                    idx = i;
                    break;
                }
                pick -= weight(o);
                idx = i;
            }
            let o = &self.objects[idx];
            // size: jitter within the range, redrawn while the hand could not take it
            let nominal_shape = o.body().map(|b| b.0).ok();
            let mut size_scale = 1.0;
            for _ in 0..100 {
                size_scale = 1.0 + rng.random_range(-self.size_jitter..=self.size_jitter);
                let fits = nominal_shape.as_ref().is_none_or(|sh| {
                    grasp_width(sh) * size_scale <= max_grasp_width(sh)
                        && sh.height() * size_scale >= MIN_SIDE_GRASP_HEIGHT
                });
                if fits {
                    break;
                }
            }
            let mass_scale = 1.0 + rng.random_range(-self.mass_jitter..=self.mass_jitter);
            let friction = rng.random_range(self.friction[0]..=self.friction[1]);
            // place: uniform over the region, redrawn while it would crowd an earlier object
            let r = nominal_shape.as_ref().map(ObjectShape::footprint_radius).unwrap_or(0.05) * size_scale;
            // centres within the region and the served region, whose footprint lies on the table
            let mut spot = None;
            for _ in 0..200 {
                let Some((x, y)) =
                    crate::task::scenario::draw_served_centre(&mut rng, r, self.region_x, self.region_y, 200)
                else {
                    break;
                };
                let free = placed
                    .iter()
                    .all(|(px, py, pr)| ((x - px).powi(2) + (y - py).powi(2)).sqrt() >= r + pr + self.clearance_m);
                if free {
                    spot = Some((x, y));
                    break;
                }
            }
            // no free place left in the region: the trial brings the objects that fit
            let Some((x, y)) = spot else { break };
            placed.push((x, y, r));
            let yr = o.yaw_deg.unwrap_or(self.yaw_deg);
            let yaw = rng.random_range(yr[0]..=yr[1]);
            let pose = Placement::At { x, y, yaw_deg: yaw };
            objects.push(self.entry(o, k, &Drawn { size_scale, mass_scale, friction, pose, arrive_s: t }));
            t += rng.random_range(self.arrival_gap_s[0]..=self.arrival_gap_s[1]);
        }
        let last = objects.last().and_then(|o| o.arrive_s).unwrap_or(0.0);
        ScenarioFile {
            seed,
            noise: self.noise,
            camera_hz: self.camera_hz,
            max_time_s: last + self.time_per_object_s * objects.len() as f64,
            objects,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_spec_is_valid_and_draws_valid_scenarios() {
        let s = TrialSpec::default();
        s.check().expect("valid");
        for seed in 0..50 {
            let f = s.draw(seed);
            f.check().expect("drawn scenario is valid");
            assert_eq!(s.draw(seed), f, "draw is deterministic");
        }
    }

    #[test]
    fn a_region_reaching_the_table_edge_draws_objects_wholly_on_the_table() {
        let s: TrialSpec =
            toml::from_str("region_x = [-0.95, -0.35]\nregion_y = [-0.50, 0.30]\nobjects_per_trial = [5, 5]")
                .expect("parses");
        s.check().expect("valid");
        let mut drawn = 0;
        for seed in 0..40 {
            let r = s.draw(seed).resolve();
            for o in &r.objects {
                assert!(o.skip_reason.is_none(), "seed {seed}: {:?}", o.skip_reason);
                let c = o.pose.translation.vector;
                let rad = o.body.shape.footprint_radius();
                assert!(c.x - rad >= TABLE_X.0 && c.x + rad <= TABLE_X.1, "seed {seed}: x {}", c.x);
                assert!(c.y - rad >= TABLE_Y.0 && c.y + rad <= TABLE_Y.1, "seed {seed}: y {}", c.y);
                drawn += 1;
            }
        }
        assert!(drawn >= 150, "{drawn} objects drawn");
    }

    #[test]
    fn impossible_specs_name_the_field() {
        let bad: Result<TrialSpec, _> = toml::from_str("unknown_field = 1");
        assert!(bad.is_err());
        let s: TrialSpec = toml::from_str("region_x = [-0.4, -0.6]").expect("parses");
        assert_eq!(s.check().expect_err("decreasing").field, "region_x");
        let s: TrialSpec = toml::from_str("[[objects]]\nkind = \"box\"\nsize = [0.3, 0.3, 0.2]").expect("parses");
        assert_eq!(s.check().expect_err("too wide").field, "objects[0].size");
    }
}
