//! The collision world (the only module that uses `parry3d`): robot link shapes from the URDF
//! posed by FK, static workcell obstacles and the detector's object estimates, with margins.
//!
//! A configuration is *free* when every checked pair is at least `margin` apart (metres,
//! `d(A, B) >= margin`, default [`DEFAULT_MARGIN`] = 1 cm). Checked pairs: every robot shape
//! against every obstacle, and robot shapes of non-adjacent rigid bodies against each other
//! (adjacent bodies and the hand's internal pairs are excluded). A motion between two
//! configurations is checked at steps small enough that no point of the robot moves more than
//! the resolution (= the margin) between checked configurations, bounded by
//! `Σ_i |Δq_i| · r_i` with `r_i` the lever arm of joint i (see [`CollisionWorld::motion_bound`]).
//!
//! Frames: everything is in the arm's base frame; the nalgebra ↔ parry conversion lives in
//! `convert.rs` alone.

mod carried;
mod check;
mod convert;
mod fast;
mod hull;
mod obstacle;
pub mod workcell;
mod world;

pub use carried::{Carried, Slid};
pub use check::{CheckConfig, Collision, DEFAULT_MARGIN};
pub use obstacle::{Obstacle, ObstacleId, PartKind, RobotPartInfo};
pub use workcell::{DEFAULT_WORKCELL, load_workcell, parse_workcell};
pub use world::CollisionWorld;

use std::path::PathBuf;

/// Errors of the collision module: broken input (a workcell file, an obstacle given by the
/// caller), never a collision outcome.
#[derive(Debug, thiserror::Error)]
pub enum CollisionError {
    /// The workcell file is missing or unreadable.
    #[error("workcell file {path}: cannot read it ({message}); pass an existing TOML file such as {default}")]
    WorkcellUnreadable {
        /// The file.
        path: PathBuf,
        /// The OS message.
        message: String,
        /// The default file, as a hint.
        default: &'static str,
    },
    /// The workcell file does not parse.
    #[error("workcell file {path}: malformed TOML ({message})")]
    WorkcellMalformed {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// An obstacle has a bad field.
    #[error("{origin}: obstacle '{name}': field '{field}' {message}")]
    BadObstacle {
        /// Where the obstacle came from (a file, or "caller").
        origin: String,
        /// Obstacle name.
        name: String,
        /// The offending field.
        field: &'static str,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// Two obstacles share a name (names identify the colliding pair, so they must be unique).
    #[error("{origin}: two obstacles are named '{name}': give each a unique name")]
    DuplicateName {
        /// Where they came from.
        origin: String,
        /// The repeated name.
        name: String,
    },
}

#[cfg(test)]
mod testing {
    use crate::kinematics::ArmModel;
    use std::path::PathBuf;

    /// The project's arm.
    pub(super) fn arm() -> ArmModel {
        ArmModel::from_urdf_file(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/powercube_lwa3_bh8.urdf"))
            .expect("urdf")
    }

    /// The project's workcell.
    pub(super) fn workcell() -> Vec<super::Obstacle> {
        super::load_workcell(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(super::DEFAULT_WORKCELL)).expect("workcell")
    }
}
