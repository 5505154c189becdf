//! blox-robot: Phase III-b of bloxnet, the robot's plan. It turns a design and the
//! blocks perceived on the tray into a checked plan for a UR5e with a suction cup
//! and writes that plan as URScript. Running it is someone else's job: `blox-ur`
//! talks to a real controller (or its loopback one), `blox-twin` executes plans in a
//! physics digital twin with the tilt-plate reset.
//!
//! - [`workcell`]: the cell as JSON (robot base, tray, build area, bracket, tilt
//!   plate, camera, TCP, speeds, force threshold, safety margins), mm/deg in the
//!   file, SI inside.
//! - [`kinematics`]: UR5e forward kinematics from the DH table and the closed-form
//!   8-solution inverse kinematics, joint limits, the nearest solution.
//! - [`scene`], [`orient`], [`assign`], [`planner`], [`plan`]: detected blocks,
//!   re-orientation with the 90-degree bracket, the assignment of design blocks to
//!   detected ones, and the plan (JSON and numbered steps).
//! - [`collision`], [`check`]: tool, wrist and held block against the table, tray,
//!   bracket and blocks, along every move; errors name the step.
//! - [`urscript`], [`script_check`]: the robot program and a structural check of it.
//! - [`footprint`]: block outlines on the tray floor, for free spots.
//!
//! See docs/robot.md for the workcell format, frames, the safety model of the
//! driver and the measured numbers.
//! ```
//! use blox_robot::kinematics::Ur;
//! let ur = Ur::ur5e();
//! let q = [0.3, -1.2, 1.4, -1.8, -1.57, 0.9];
//! let pose = ur.fk(&q);
//! let sols = ur.ik_all(&pose, q[5]).unwrap();
//! assert_eq!(sols.len(), 8);
//! for s in &sols {
//!     let (dp, dr) = ur.fk(&s.q).error_to(&pose);
//!     assert!(dp < 1e-9 && dr < 1e-9);
//! }
//! ```

pub mod assign;
pub mod check;
pub mod collision;
pub mod error;
pub mod footprint;
pub mod kinematics;
pub mod math;
pub mod orient;
pub mod plan;
pub mod planner;
pub mod scene;
pub mod script_check;
pub mod urscript;
pub mod workcell;

pub use check::{CheckError, CheckReport, check_plan};
pub use error::{BracketError, ScriptError};
pub use kinematics::{IkError, JointLimits, Joints, Ur};
pub use plan::{Op, Plan, Step, StepKind};
pub use planner::{PlanError, PlanOptions, plan_assembly};
pub use scene::{Scene, SceneBlock};
pub use workcell::Workcell;
