//! Shared by the driver tests: the letter U's plan, a driver configuration for a
//! loopback controller, and a fast loopback.

// Not every test file uses every helper.
#![allow(dead_code)]

use blox_core::{BlockSet, Design, match_inventory};
use blox_robot::plan::Plan;
use blox_robot::planner::{PlanOptions, plan_assembly};
use blox_robot::scene::Scene;
use blox_robot::workcell::Workcell;
use blox_ur::driver::{DriverConfig, Endpoints};
use blox_ur::loopback::{Fault, Loopback, LoopbackConfig};
use std::path::PathBuf;
use std::time::Duration;

/// The letter U from the example scene: 17 steps, two beams re-oriented, a capture
/// at step 10, then pick/place of blocks 0, 1, 2 at steps 11-16, home at 17.
pub fn plan() -> Plan {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let set = BlockSet::printed();
    let mut d = Design::from_file(&root.join("fixtures/handmade/letter_u.json")).unwrap();
    let a = match_inventory(&d, &set).unwrap();
    blox_sim::drop_design(&mut d);
    let scene = Scene::from_file(&root.join("fixtures/workcell/scene_example.json"), &set).unwrap();
    plan_assembly(
        &d,
        &a,
        &set,
        &scene,
        &Workcell::default(),
        &PlanOptions::default(),
    )
    .unwrap()
}

pub fn config(lb: &Loopback) -> DriverConfig {
    let mut c = DriverConfig::new(Endpoints {
        secondary: lb.secondary.to_string(),
        rtde: lb.rtde.to_string(),
        dashboard: lb.dashboard.to_string(),
    });
    c.frequency_hz = 250.0;
    c.data_timeout = Duration::from_millis(300);
    c.program_timeout = Duration::from_secs(60);
    c
}

pub fn fast(fault: Option<Fault>) -> LoopbackConfig {
    LoopbackConfig {
        fault,
        speedup: 50.0,
        ..LoopbackConfig::default()
    }
}
