//! The table-clearing task of the paper's §4.4: scenarios (what arrives where and when), the
//! person who brings the objects, the state machine that clears the table ([`machine`]), the
//! detector's and the planner's adapters it decides with ([`perceive`], [`motion`]), and the
//! world loop that runs it all against the simulator ([`run()`]).

pub mod error;
pub mod grasps;
pub mod log;
pub mod machine;
pub mod mask;
pub mod motion;
pub mod objects;
pub mod outcome;
pub mod perceive;
pub mod person;
pub mod run;
pub mod scenario;
pub mod served;
pub mod video;

pub use error::RunError;
pub use outcome::{
    Event, FailureStage, GraspChoice, GraspFace, GraspKind, Milestone, Observer, StageProfile, TaskState,
};
pub use run::{RunOptions, RunReport, run};
pub use scenario::{NoiseKind, Scenario, ScenarioError, ScenarioFile, ScenarioObject};
