//! The served region, measured: for an object of a given shape standing alone at a point of the
//! table at a given yaw, whether the planner of the closed loop ([`super::motion::Motion`])
//! finds a sound grasp plan for it from the zero pose (some candidate of [`super::grasps`] with a
//! collision-free IK solution, a path to it, fingers that close without meeting anything else and
//! a straight lift). The object is given to the planner as a perfect detection would give it
//! (its true footprint and the paper's left-face grasp point), so the map measures the arm and
//! the grasps, not the detector. Base frame, metres and radians.

use super::grasps::GraspChoice;
use super::motion::Motion;
use super::perceive::TargetInfo;
use super::scenario::{TABLE_TOP_Z, TABLE_X, TABLE_Y};
use crate::math::{JointVector, ObjectShape, Vec3};

/// The target a perfect detection of `shape` standing at (`x`, `y`) with its long axis at `yaw`
/// gives: its footprint, and the grasp point and normal of the paper's left face (the +x side
/// of a cylinder; the end face of a box's long axis whose normal points to +x, ties to +y).
pub fn ideal_target(shape: ObjectShape, x: f64, y: f64, yaw: f64) -> TargetInfo {
    let base_centre = Vec3::new(x, y, TABLE_TOP_Z);
    let (h, normal, reach) = match shape {
        ObjectShape::Cylinder { radius, height } => (height, Vec3::x(), radius),
        ObjectShape::Box { size } => {
            let axis = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
            (size[2], crate::perception::left_normal_of_axis(&axis), size[0] / 2.0)
        }
    };
    let centre = base_centre + Vec3::new(0.0, 0.0, h / 2.0);
    TargetInfo { id: 0, grasp_point: centre + normal * reach, normal, shape, base_centre, yaw }
}

/// True when `shape` at (`x`, `y`, `yaw`) stands wholly on the table top.
pub fn on_table(shape: &ObjectShape, x: f64, y: f64, yaw: f64) -> bool {
    let (hx, hy) = match *shape {
        ObjectShape::Cylinder { radius, .. } => (radius, radius),
        ObjectShape::Box { size } => {
            let (c, s) = (yaw.cos().abs(), yaw.sin().abs());
            (0.5 * (size[0] * c + size[1] * s), 0.5 * (size[0] * s + size[1] * c))
        }
    };
    x - hx >= TABLE_X.0 && x + hx <= TABLE_X.1 && y - hy >= TABLE_Y.0 && y + hy <= TABLE_Y.1
}

/// What the planner made of one placement.
#[derive(Debug, Clone, PartialEq)]
pub enum Served {
    /// A sound grasp plan: the grasp it took.
    Yes(GraspChoice),
    /// No sound plan: the planner's reason.
    No(String),
    /// The object does not fit on the table there.
    OffTable,
}

impl Served {
    /// True for [`Served::Yes`].
    pub fn is_served(&self) -> bool {
        matches!(self, Served::Yes(_))
    }
}

/// Whether `motion` finds a sound grasp plan, from the zero pose, for `shape` standing alone at
/// (`x`, `y`) with yaw `yaw` (see the module's header).
pub fn served(motion: &mut Motion, shape: ObjectShape, x: f64, y: f64, yaw: f64) -> Served {
    if !on_table(&shape, x, y, yaw) {
        return Served::OffTable;
    }
    let target = ideal_target(shape, x, y, yaw);
    match motion.plan_grasp(&JointVector::zeros(), &target, &[]) {
        Ok(m) => Served::Yes(m.choice),
        Err(e) => Served::No(super::motion::failure_text(&e)),
    }
}

/// A grid of near-square cells over the table top: `nx` columns from `TABLE_X.0`, `ny` rows
/// from `TABLE_Y.0`; cell `k` is column `k % nx` of row `k / nx`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableGrid {
    /// Columns.
    pub nx: usize,
    /// Rows.
    pub ny: usize,
    /// Cell size along x and y, m.
    pub step: (f64, f64),
}

impl TableGrid {
    /// The grid of cells about `step` m on a side that fits the table top exactly.
    pub fn new(step: f64) -> Self {
        let nx = ((TABLE_X.1 - TABLE_X.0) / step).round().max(1.0) as usize;
        let ny = ((TABLE_Y.1 - TABLE_Y.0) / step).round().max(1.0) as usize;
        TableGrid { nx, ny, step: ((TABLE_X.1 - TABLE_X.0) / nx as f64, (TABLE_Y.1 - TABLE_Y.0) / ny as f64) }
    }

    /// The cells' centres, row by row (y outer).
    pub fn centres(&self) -> Vec<(f64, f64)> {
        (0..self.nx * self.ny).map(|k| self.centre(k)).collect()
    }

    /// The centre of cell `k`.
    pub fn centre(&self, k: usize) -> (f64, f64) {
        let (i, j) = (k % self.nx, k / self.nx);
        (TABLE_X.0 + self.step.0 * (i as f64 + 0.5), TABLE_Y.0 + self.step.1 * (j as f64 + 0.5))
    }

    /// Cell `k` as a rectangle `[x0, y0, x1, y1]`.
    pub fn rect(&self, k: usize) -> [f64; 4] {
        let (x, y) = self.centre(k);
        let (hx, hy) = (self.step.0 / 2.0, self.step.1 / 2.0);
        [x - hx, y - hy, x + hx, y + hy]
    }
}

/// The served region as a map of the table top: square cells, each served or not. Random
/// placements put object centres only in served cells. Written by `kinect-grasp map
/// --write-region` and read from `scenes/served_region.toml`, which is built into the program
/// (`ServedRegion::default_map`), so a batch draws the same placements wherever it runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ServedRegion {
    /// Cell size, m.
    pub step: f64,
    /// x of the first column's left edge, m.
    pub x0: f64,
    /// y of the first row's lower edge, m.
    pub y0: f64,
    /// Columns.
    pub nx: usize,
    /// Rows.
    pub ny: usize,
    /// Served flags, row by row from `y0` up, column by column from `x0`.
    pub cells: Vec<bool>,
}

/// Errors reading a served-region file.
#[derive(Debug, thiserror::Error)]
pub enum RegionError {
    /// The file cannot be read.
    #[error("cannot read the served region {path}: {message}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// The file is not a served region.
    #[error("{path}: field `{field}`: {message}")]
    Field {
        /// The file.
        path: String,
        /// The field at fault.
        field: String,
        /// What is wrong and how to mend it.
        message: String,
    },
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RegionFile {
    step_m: f64,
    x0: f64,
    y0: f64,
    rows: Vec<String>,
}

/// The committed served region of the default scene (see [`ServedRegion::default_map`]).
const DEFAULT_REGION_TOML: &str = include_str!("../../scenes/served_region.toml");

impl ServedRegion {
    /// The served region of the default scene, `scenes/served_region.toml` as built in.
    pub fn default_map() -> &'static ServedRegion {
        static MAP: std::sync::OnceLock<ServedRegion> = std::sync::OnceLock::new();
        MAP.get_or_init(|| {
            // the file is checked by a unit test; a broken one serves nothing rather than panic
            Self::parse(DEFAULT_REGION_TOML, "scenes/served_region.toml").unwrap_or(ServedRegion {
                step: 1.0,
                x0: 0.0,
                y0: 0.0,
                nx: 0,
                ny: 0,
                cells: Vec::new(),
            })
        })
    }

    /// Reads a served-region file.
    pub fn load(path: &std::path::Path) -> Result<Self, RegionError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RegionError::Read { path: path.display().to_string(), message: e.to_string() })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses the text of a served-region file (`path` names it in errors): `step_m`, `x0`,
    /// `y0` and `rows`, one string per row from the highest y down, one character per column
    /// from `x0` on, `#` served and `.` not.
    pub fn parse(text: &str, path: &str) -> Result<Self, RegionError> {
        let bad = |field: &str, message: String| RegionError::Field {
            path: path.to_string(),
            field: field.to_string(),
            message,
        };
        let f: RegionFile = toml::from_str(text).map_err(|e| bad("(file)", e.message().to_string()))?;
        if !(f.step_m > 0.001 && f.step_m < 1.0) {
            return Err(bad("step_m", format!("{} m: give a cell size between 0.001 and 1 m", f.step_m)));
        }
        if !f.x0.is_finite() || !f.y0.is_finite() {
            return Err(bad("x0", "the origin must be finite numbers (m)".into()));
        }
        let nx = f.rows.first().map(|r| r.chars().count()).unwrap_or(0);
        if nx == 0 {
            return Err(bad("rows", "no rows: give one string of '#' (served) and '.' per row".into()));
        }
        let ny = f.rows.len();
        let mut cells = vec![false; nx * ny];
        for (k, row) in f.rows.iter().enumerate() {
            if row.chars().count() != nx {
                return Err(bad("rows", format!("row {k} has {} cells, the first has {nx}", row.chars().count())));
            }
            let j = ny - 1 - k;
            for (i, c) in row.chars().enumerate() {
                cells[j * nx + i] = match c {
                    '#' => true,
                    '.' => false,
                    other => return Err(bad("rows", format!("row {k}: '{other}' is neither '#' (served) nor '.'"))),
                };
            }
        }
        Ok(ServedRegion { step: f.step_m, x0: f.x0, y0: f.y0, nx, ny, cells })
    }

    /// The file text of the region, after a header of comment lines `header`.
    pub fn to_toml(&self, header: &str) -> String {
        let mut out = String::new();
        for line in header.lines() {
            out.push_str(&format!("# {line}\n").replace("# \n", "#\n"));
        }
        let round = |v: f64| (v * 1e9).round() / 1e9;
        out.push_str(&format!("step_m = {}\nx0 = {}\ny0 = {}\n", round(self.step), round(self.x0), round(self.y0)));
        out.push_str("# one row per string, the highest y first; '#' served, '.' not\nrows = [\n");
        for j in (0..self.ny).rev() {
            let row: String = (0..self.nx).map(|i| if self.cells[j * self.nx + i] { '#' } else { '.' }).collect();
            out.push_str(&format!("  \"{row}\",\n"));
        }
        out.push_str("]\n");
        out
    }

    /// True when the point (`x`, `y`) lies in a served cell.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (u, v) = ((x - self.x0) / self.step, (y - self.y0) / self.step);
        if !(u >= 0.0 && v >= 0.0) {
            return false;
        }
        let (i, j) = (u as usize, v as usize);
        i < self.nx && j < self.ny && self.cells[j * self.nx + i]
    }

    /// The bounding box of the served cells, `[x_lo, x_hi, y_lo, y_hi]` (`None`: none served).
    pub fn bounds(&self) -> Option<[f64; 4]> {
        self.served_rects()
            .into_iter()
            .map(|r| [r[0], r[2], r[1], r[3]])
            .reduce(|a, b| [a[0].min(b[0]), a[1].max(b[1]), a[2].min(b[2]), a[3].max(b[3])])
    }

    /// Area of the served cells, m².
    pub fn area(&self) -> f64 {
        self.cells.iter().filter(|c| **c).count() as f64 * self.step * self.step
    }

    /// The served cells as rectangles `[x0, y0, x1, y1]`, for drawing.
    pub fn served_rects(&self) -> Vec<[f64; 4]> {
        let mut out = Vec::new();
        for j in 0..self.ny {
            for i in 0..self.nx {
                if self.cells[j * self.nx + i] {
                    let (x, y) = (self.x0 + self.step * i as f64, self.y0 + self.step * j as f64);
                    out.push([x, y, x + self.step, y + self.step]);
                }
            }
        }
        out
    }

    /// The region of a map over `grid` (square cells): `outcome(cell)` is `None` where some
    /// placement of the cell failed, `Some(true)` where every placement that fits there was
    /// served, `Some(false)` where nothing fits. A cell is served when its placements all were,
    /// and no cell within `margin` cells of it (its eight neighbours for 1) has a failure.
    pub fn from_map(grid: &TableGrid, outcome: &[Option<bool>], margin: usize) -> Self {
        let (nx, ny) = (grid.nx, grid.ny);
        let failed = |i: isize, j: isize| {
            i >= 0
                && j >= 0
                && (i as usize) < nx
                && (j as usize) < ny
                && outcome[j as usize * nx + i as usize].is_none()
        };
        let mut cells = vec![false; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let m = margin as isize;
                let near_failure = (-m..=m).any(|dj| (-m..=m).any(|di| failed(i as isize + di, j as isize + dj)));
                cells[j * nx + i] = outcome[j * nx + i] == Some(true) && !near_failure;
            }
        }
        ServedRegion { step: grid.step.0, x0: TABLE_X.0, y0: TABLE_Y.0, nx, ny, cells }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ideal_target_takes_the_papers_left_face() {
        let can = ideal_target(ObjectShape::Cylinder { radius: 0.0375, height: 0.23 }, -0.6245, -0.26, 1.0);
        assert!((can.grasp_point - Vec3::new(-0.587, -0.26, 0.645)).norm() < 1e-12);
        assert_eq!(can.normal, Vec3::x());
        // a box turned 120°: its long axis points to -x, +y; the left face is the other end
        let b = ideal_target(ObjectShape::Box { size: [0.16, 0.06, 0.20] }, -0.7, 0.0, 120f64.to_radians());
        assert!(b.normal.x > 0.0 && (b.normal.norm() - 1.0).abs() < 1e-12);
        assert!(((b.grasp_point - b.base_centre).xy().norm() - 0.08).abs() < 1e-12);
        assert!((b.grasp_point.z - (TABLE_TOP_Z + 0.10)).abs() < 1e-12);
    }

    #[test]
    fn the_committed_region_parses_covers_half_the_table_and_round_trips() {
        let r = ServedRegion::parse(DEFAULT_REGION_TOML, "scenes/served_region.toml").expect("parses");
        assert_eq!(&r, ServedRegion::default_map());
        let table = (TABLE_X.1 - TABLE_X.0) * (TABLE_Y.1 - TABLE_Y.0);
        assert!(r.area() / table >= 0.5, "{:.3} of the table", r.area() / table);
        let again = ServedRegion::parse(&r.to_toml("a header"), "again").expect("round trip");
        assert_eq!(again, r);
        // cell lookup: a point in a served cell, one off the map
        let c = r.served_rects()[0];
        assert!(r.contains((c[0] + c[2]) / 2.0, (c[1] + c[3]) / 2.0));
        assert!(!r.contains(TABLE_X.1 + 0.1, 0.0) && !r.contains(f64::NAN, 0.0));
    }

    #[test]
    fn a_region_keeps_a_cell_clear_of_failures_and_names_bad_fields() {
        // a 3 x 2 table of 0.2 m cells: one failure in the corner
        let mut outcome = vec![Some(true); 3 * 4];
        outcome[0] = None;
        outcome[11] = Some(false);
        let bare = ServedRegion::from_map(&TableGrid::new(0.2), &outcome, 0);
        assert_eq!(bare.cells.iter().filter(|c| !**c).count(), 2, "only the failed and the empty cell");
        let r = ServedRegion::from_map(&TableGrid::new(0.2), &outcome, 1);
        assert_eq!((r.nx, r.ny), (3, 4));
        // the failed cell and its neighbours are out, nothing-fits cells are out
        assert!(!r.cells[0] && !r.cells[1] && !r.cells[3] && !r.cells[4] && !r.cells[11]);
        assert!(r.cells[2] && r.cells[5] && r.cells[6]);
        let e =
            ServedRegion::parse("step_m = 0.1\nx0 = 0\ny0 = 0\nrows = [\"#.\", \"#\"]", "f.toml").expect_err("ragged");
        assert!(e.to_string().contains("f.toml") && e.to_string().contains("rows"), "{e}");
        let e = ServedRegion::parse("step_m = 0\nx0 = 0\ny0 = 0\nrows = [\"#\"]", "f.toml").expect_err("step");
        assert!(e.to_string().contains("step_m"), "{e}");
    }

    fn motion(seed: u64) -> Motion {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let arm =
            crate::kinematics::ArmModel::from_urdf_file(root.join("models/powercube_lwa3_bh8.urdf")).expect("urdf");
        Motion::new(arm, &root.join("scenes/table_clearing_workcell.toml"), seed).expect("workcell")
    }

    /// The committed region against the planner as it is now: the paper's objects at cells of
    /// the region (every seventh, at a yaw of the map) get a sound plan, and the far corner of the
    /// table, outside it, gets none. A planner change that shrinks what the arm serves fails
    /// here: map the table again (`kinect-grasp map --write-region`).
    #[test]
    fn the_committed_region_is_served_by_the_planner_and_its_far_corner_is_not() {
        use crate::task::objects::Preset;
        let r = ServedRegion::default_map();
        let presets = [Preset::ChipsCan, Preset::CookieBox, Preset::CannedJar];
        let mut planned = 0;
        for (k, c) in r.served_rects().iter().enumerate().step_by(7) {
            let (x, y) = ((c[0] + c[2]) / 2.0, (c[1] + c[3]) / 2.0);
            let p = presets[k % 3];
            let yaw = (15.0 * (k % 12) as f64).to_radians();
            let (shape, _, _) = p.body();
            if !on_table(&shape, x, y, yaw) {
                continue;
            }
            let out = served(&mut motion(k as u64), shape, x, y, yaw);
            assert!(out.is_served(), "{} at ({x:.3}, {y:.3}) yaw {:.0}: {out:?}", p.name(), yaw.to_degrees());
            planned += 1;
        }
        assert!(planned >= 40, "{planned} placements planned");
        let corner = (TABLE_X.0 + 0.05, TABLE_Y.0 + 0.05);
        assert!(!r.contains(corner.0, corner.1));
        let jar = Preset::CannedJar.body().0;
        assert!(!served(&mut motion(1), jar, corner.0, corner.1, 0.0).is_served());
    }

    #[test]
    fn the_grid_covers_the_table_and_placements_off_it_are_refused() {
        let grid = TableGrid::new(0.05);
        let g = grid.centres();
        assert_eq!(g.len(), 12 * 16);
        // cell 13: column 1 of row 1
        let want = [TABLE_X.0 + 0.05, TABLE_Y.0 + 0.05, TABLE_X.0 + 0.10, TABLE_Y.0 + 0.10];
        assert!(grid.rect(13).iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12), "{:?}", grid.rect(13));
        assert!(g.iter().all(|&(x, y)| x > TABLE_X.0 && x < TABLE_X.1 && y > TABLE_Y.0 && y < TABLE_Y.1));
        let b = ObjectShape::Box { size: [0.16, 0.06, 0.20] };
        assert!(on_table(&b, -0.65, -0.10, 0.0));
        // 0.08 m of half length does not fit 0.05 m from the edge along x, but does across
        assert!(!on_table(&b, TABLE_X.0 + 0.05, -0.10, 0.0));
        assert!(on_table(&b, TABLE_X.0 + 0.05, -0.10, std::f64::consts::FRAC_PI_2));
    }
}
