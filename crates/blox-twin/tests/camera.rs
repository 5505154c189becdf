//! The twin's camera is the wrist camera as mounted: its pose follows the capture
//! TCP and the workcell's `flange_to_camera`, and perception finds the tray's blocks
//! from a tilted, offset camera as well as from the default one.

use blox_core::BlockSet;
use blox_perception::PerceptionParams;
use blox_perception::synth::NoiseModel;
use blox_robot::math::{MM_PER_M, Pose, PoseSpec, rot_z};
use blox_robot::scene::type_extents;
use blox_robot::workcell::Workcell;
use blox_sim::PhysicsParams;
use blox_twin::vision::Vision;
use blox_twin::world::TwinWorld;
use glam::DVec3;

/// Six blocks lying apart on the tray floor (type, x, y in mm from the tray centre,
/// yaw deg).
const LAYOUT: [(&str, f64, f64, f64); 6] = [
    ("small-25x25x25-cuboid", -120.0, -80.0, 10.0),
    ("small-25x25x50-cuboid", -20.0, -90.0, 35.0),
    ("large-100x25x25-cuboid", 100.0, -70.0, -20.0),
    ("medium-40x40x40-cylinder", -110.0, 70.0, 0.0),
    ("large-90x70x20-cuboid", 10.0, 60.0, 15.0),
    ("large-80x80x10-cylinder", 120.0, 75.0, 0.0),
];

/// Position error (mm) of the detection of each block, or `None` when missed.
fn detect(w: &Workcell) -> Vec<Option<f64>> {
    let set = BlockSet::printed();
    let mut world = TwinWorld::new(w, &PhysicsParams::for_blockset(&set));
    let c = w.tray.center_mm;
    for (name, x, y, yaw) in LAYOUT {
        let t = set.get(name).unwrap();
        let ext = type_extents(t);
        let z = w.tray_floor_z() + ext.z / 2.0 + 1e-5;
        let pos = DVec3::new((c[0] + x) / MM_PER_M, (c[1] + y) / MM_PER_M, z);
        world.add_block(
            name,
            t.shape,
            ext,
            &Pose::new(rot_z(yaw.to_radians()), pos),
            1000.0,
            0.5,
            [0.8, 0.3, 0.2],
        );
    }
    world.settle(480);
    let vision = Vision::new(w, NoiseModel::default(), PerceptionParams::default());
    // The tray's corners are in the picture.
    let (lo, hi) = w.tray_bounds(0.0);
    for (x, y) in [
        (lo[0], lo[1]),
        (lo[0], hi[1]),
        (hi[0], lo[1]),
        (hi[0], hi[1]),
    ] {
        let p = DVec3::new(x, y, w.tray_floor_z()) * MM_PER_M;
        let px = vision.camera.project(p).expect("in front of the camera");
        assert!(
            px.x >= 0.0
                && px.y >= 0.0
                && px.x < vision.camera.width as f64
                && px.y < vision.camera.height as f64,
            "tray corner ({x:.3}, {y:.3}) m is outside the image at {px:?}"
        );
    }
    let mut rng = blox_core::rng::seeded(5);
    let frame = vision.frame(&world, w, &mut rng);
    let rep = vision.perceive(&frame, &set, 5);
    (0..LAYOUT.len())
        .map(|i| {
            let b = world.pose(i).pos * MM_PER_M;
            rep.detections
                .iter()
                .filter(|d| d.matched_type.as_deref() == Some(LAYOUT[i].0))
                .map(|d| (d.position_mm[0] - b.x).hypot(d.position_mm[1] - b.y))
                .fold(None, |m: Option<f64>, e| Some(m.map_or(e, |m| m.min(e))))
        })
        .collect()
}

#[test]
fn the_camera_is_where_the_wrist_holds_it() {
    let w = Workcell::default();
    let v = Vision::new(&w, NoiseModel::default(), PerceptionParams::default());
    let cam = w.capture_camera();
    assert!((v.camera.position_mm - cam.pos * MM_PER_M).length() < 1e-9);
    // Its view axis is the optical frame's z, whatever the mount.
    let view = v.camera.rotation * DVec3::Z;
    assert!((view - cam.rot.z_axis).length() < 1e-9);
    // A tilted mount turns the view.
    let mut tilted = w.clone();
    tilted.camera.flange_to_camera.rpy_deg = [10.0, 0.0, 0.0];
    let t = Vision::new(&tilted, NoiseModel::default(), PerceptionParams::default());
    let angle = (t.camera.rotation * DVec3::Z)
        .angle_between(view)
        .to_degrees();
    assert!((angle - 10.0).abs() < 1e-6, "{angle}");
}

#[test]
fn perception_finds_the_blocks_from_the_default_and_a_tilted_camera() {
    let w = Workcell::default();
    let straight = detect(&w);
    // Tilted 10 degrees about the flange's x and moved along y so that it still
    // looks at the tray's centre: a perspective with one side nearer.
    let mut tilted = w.clone();
    let (tcp_z, floor) = (w.camera.capture_tcp_mm[2], w.tray.floor_z_mm);
    let height = tcp_z + w.tool.tcp_offset_mm[2] - 20.0 - floor;
    let shift = height * 10f64.to_radians().tan();
    tilted.camera.flange_to_camera = PoseSpec {
        position_mm: [0.0, -70.0 + shift, 20.0],
        rpy_deg: [10.0, 0.0, 0.0],
    };
    let oblique = detect(&tilted);
    for (name, errs) in [("straight", &straight), ("tilted", &oblique)] {
        println!("{name}: {errs:.1?}");
        for (i, e) in errs.iter().enumerate() {
            let e = e.unwrap_or_else(|| panic!("{name}: {} not detected", LAYOUT[i].0));
            assert!(e < 3.0, "{name}: {} off by {e:.1} mm", LAYOUT[i].0);
        }
    }
}
