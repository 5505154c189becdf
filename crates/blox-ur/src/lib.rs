//! blox-ur: the UR controller side of bloxnet. It runs a checked plan
//! (`blox_robot::Plan`, as URScript) on a Universal Robots controller and follows it
//! until the end, a capture, or a fault.
//!
//! - [`rtde`]: the Real-Time Data Exchange client (port 30004, protocol v2): recipes,
//!   the robot state, bloxnet's step and status registers.
//! - [`dashboard`]: the dashboard server (29999): robot mode, safety status, play.
//! - [`driver`]: sends the program on the secondary interface (30002), follows it
//!   over RTDE, stops on a protective stop or a lost connection and writes a state
//!   report; a dry run by default.
//! - [`state`]: where a run got to (steps complete, blocks placed, the block on
//!   the cup), the state report on disk, and the plan that resumes from it.
//! - [`loopback`]: a loopback controller on 127.0.0.1 that speaks the same three
//!   protocols, runs the program's structure, and injects faults, for tests and
//!   rehearsals.
//!
//! See docs/robot.md for the safety model and the wire formats.

pub mod dashboard;
pub mod driver;
pub mod loopback;
pub mod rtde;
pub mod state;
