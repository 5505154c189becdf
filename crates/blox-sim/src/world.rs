//! A rapier3d world of blocks with the paper's physical parameters.
//!
//! Units are SI inside (metres, kilograms, seconds) and mm/deg at this module's
//! boundary. Z is up. The parameters that matter for agreeing with the paper's
//! PyBullet setup are documented on [`PhysicsParams`].

use blox_core::{Block, BlockSet, Dimensions};
use rapier3d::geometry::PairContacts;
use rapier3d::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// Physical parameters. Defaults are the paper's (PyBullet) setting.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhysicsParams {
    /// kg/m^3.
    pub density: f64,
    /// Lateral friction per block; a pair's friction is the product (as PyBullet does):
    /// block-block 0.25, block-ground 0.5 with the ground's 1.0.
    pub friction: f64,
    pub ground_friction: f64,
    /// Torsional ("spinning") friction per block; pair value is the product. The
    /// paper's ground (plane.urdf) has none.
    pub spinning_friction: f64,
    pub ground_spinning_friction: f64,
    /// m/s^2 along z.
    pub gravity: f64,
    /// Seconds per step.
    pub dt: f64,
    /// Steps of a stability check.
    pub steps: u32,
    /// A block moved further than this (mm) is unstable.
    pub max_displacement_mm: f64,
    /// A block turned more than this (rad, geodesic angle) is unstable.
    pub max_rotation_rad: f64,
    /// Solver iterations per step (rapier's default, 4).
    pub solver_iterations: usize,
    /// Contact stiffness (natural frequency, Hz) between blocks, and against the
    /// ground. Rapier's default 30 Hz lets a tower of light blocks sink and lean.
    pub contact_hz: f64,
    pub ground_contact_hz: f64,
    /// Materials of block types that set their own density or friction in the block
    /// set (keyed by type name, looked up through `Block::block_type`).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub type_materials: BTreeMap<String, Material>,
}

impl PhysicsParams {
    /// An empty rapier world with these parameters (gravity, step, solver
    /// iterations, contact stiffness) and the given friction model; shared by
    /// [`BlockWorld`] and the digital twin.
    pub fn empty_world(&self, friction: FrictionModel) -> PhysicsWorld {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, self.gravity as f32);
        let ip = &mut world.integration_parameters;
        ip.dt = self.dt as f32;
        ip.num_solver_iterations = self.solver_iterations;
        ip.contact_softness.natural_frequency = self.contact_hz as f32;
        ip.static_contact_softness.natural_frequency = self.ground_contact_hz as f32;
        // Recycled contacts go stale on slowly tipping blocks and flip verdicts.
        ip.contact_recycling = false;
        ip.contact_clustering = false;
        ip.friction_model = friction;
        world
    }

    /// The defaults, with the per-type density and friction extras of a block set.
    pub fn for_blockset(set: &BlockSet) -> PhysicsParams {
        let mut p = PhysicsParams::default();
        for t in &set.types {
            if t.density.is_some() || t.friction.is_some() {
                let m = Material {
                    density: t.density.unwrap_or(p.density),
                    friction: t.friction.unwrap_or(p.friction),
                };
                p.type_materials.insert(t.name.clone(), m);
            }
        }
        p
    }

    /// The material of a block: its type's, else the defaults.
    pub fn material_of(&self, b: &Block) -> Material {
        b.block_type
            .as_ref()
            .and_then(|t| self.type_materials.get(t))
            .copied()
            .unwrap_or(Material {
                density: self.density,
                friction: self.friction,
            })
    }
}

impl Default for PhysicsParams {
    fn default() -> Self {
        PhysicsParams {
            density: 1000.0,
            friction: 0.5,
            ground_friction: 1.0,
            spinning_friction: 0.2,
            ground_spinning_friction: 0.0,
            gravity: -9.81,
            dt: 1.0 / 240.0,
            steps: 500,
            max_displacement_mm: 10.0,
            max_rotation_rad: 0.1,
            solver_iterations: 4,
            contact_hz: 240.0,
            ground_contact_hz: 480.0,
            type_materials: BTreeMap::new(),
        }
    }
}

/// Position (mm) and orientation of a block.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockPose {
    pub position_mm: [f64; 3],
    pub rotation: glam::DQuat,
}

impl BlockPose {
    /// The pose a block of a design has before simulation (upright, yawed).
    pub fn of(b: &Block) -> BlockPose {
        BlockPose {
            position_mm: [b.position.x, b.position.y, b.z()],
            rotation: glam::DQuat::from_rotation_z(b.yaw_rad()),
        }
    }
    /// Yaw (deg) of the block's own x axis projected on the ground.
    pub fn yaw_deg(&self) -> f64 {
        let x = self.rotation * glam::DVec3::X;
        x.y.atan2(x.x).to_degrees()
    }
    /// Geodesic angle (rad) between two orientations: 0..pi, a flip reads as pi.
    ///
    /// From the relative rotation's half-angle by atan2, which stays exact for small
    /// turns: `2 acos(|q1 . q2|)` of two f32 rotations read as f64 has a noise floor
    /// of about 6e-4 rad (the rounding of a dot product near 1), above the rest
    /// tests' 2e-5 rad, so a still block could read as turning.
    pub fn angle_to(&self, other: &BlockPose) -> f64 {
        let r = self.rotation.conjugate() * other.rotation;
        2.0 * r.xyz().length().atan2(r.w.abs())
    }
    pub fn distance_mm(&self, other: &BlockPose) -> f64 {
        let [a, b, c] = self.position_mm;
        let [x, y, z] = other.position_mm;
        ((a - x).powi(2) + (b - y).powi(2) + (c - z).powi(2)).sqrt()
    }
}

/// Per-block material, from the block set's extras or the defaults.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Material {
    pub density: f64,
    pub friction: f64,
}

/// A physics world holding a ground plane and blocks.
pub struct BlockWorld {
    world: PhysicsWorld,
    params: PhysicsParams,
    blocks: Vec<RigidBodyHandle>,
    /// The torsional-friction impulses of a step, kept so the step loop does not
    /// allocate.
    kicks: Vec<(RigidBodyHandle, Vector)>,
}

const MM: f64 = 1e-3;

/// Blocks of a design are spawned with their centre height scaled by 1 + this, which
/// opens a gap of this fraction of the two half-heights at every contact (10 um for
/// two 10 mm discs) and so avoids exactly-touching contacts (see
/// [`BlockWorld::add_block_at`]). The fall is far below every threshold.
pub const SPAWN_LIFT: f64 = 1e-3;

fn spin_bits(x: f64) -> u128 {
    (x as f32).to_bits() as u128
}
fn spin_of(c: &Collider) -> f32 {
    f32::from_bits(c.user_data as u32)
}

impl BlockWorld {
    pub fn new(params: &PhysicsParams) -> BlockWorld {
        // rapier's simplified friction (one Coulomb cone per manifold plus a twist
        // constraint) agreed with the PyBullet labels at least as well as per-point
        // Coulomb friction (473/473 against 472/473 clear prefixes) and is faster.
        let mut world = params.empty_world(FrictionModel::Simplified);
        // Ground: a thick slab whose top face is z = 0.
        let ground =
            world.insert_body(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.5)));
        let collider = ColliderBuilder::cuboid(5.0, 5.0, 0.5)
            .friction(params.ground_friction as f32)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .user_data(spin_bits(params.ground_spinning_friction))
            .build();
        world.insert_collider(collider, Some(ground));
        BlockWorld {
            world,
            params: params.clone(),
            blocks: Vec::new(),
            kicks: Vec::new(),
        }
    }

    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }

    /// Adds a block at its design pose (which must already carry its resting z),
    /// lifted by [`SPAWN_LIFT`] of its height so that it starts a hair above its support.
    pub fn add_block(&mut self, b: &Block) -> usize {
        let mut pose = BlockPose::of(b);
        pose.position_mm[2] *= 1.0 + SPAWN_LIFT;
        self.add_block_at(b, &pose, self.params.material_of(b))
    }

    /// Adds a block's shape at an arbitrary pose with a given material; returns its index.
    ///
    /// Avoid poses exactly touching another shape: parry's contact normal for two
    /// convex shapes at exactly zero distance with aligned centres is degenerate and
    /// kicks the block sideways (a cylinder centred on a plate slid 2.9 mm and turned
    /// 0.14 rad). Start a few micrometres apart, as [`BlockWorld::add_block`] does.
    pub fn add_block_at(&mut self, b: &Block, pose: &BlockPose, m: Material) -> usize {
        let [x, y, z] = pose.position_mm;
        let q = pose.rotation;
        let body = RigidBodyBuilder::dynamic()
            .pose(Pose::from_parts(
                Vector::new((x * MM) as f32, (y * MM) as f32, (z * MM) as f32),
                Rotation::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
            ))
            .can_sleep(false)
            .build();
        let h = self.world.insert_body(body);
        let builder = match b.dimensions {
            Dimensions::Cuboid { x, y, z } => ColliderBuilder::cuboid(
                (x * MM / 2.0) as f32,
                (y * MM / 2.0) as f32,
                (z * MM / 2.0) as f32,
            ),
            // rapier's cylinder axis is y: turn it to z.
            Dimensions::Cylinder { radius, height } => {
                ColliderBuilder::cylinder((height * MM / 2.0) as f32, (radius * MM) as f32)
                    .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
            }
        };
        let collider = builder
            .density(m.density as f32)
            .friction(m.friction as f32)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .user_data(spin_bits(self.params.spinning_friction))
            .build();
        self.world.insert_collider(collider, Some(h));
        self.blocks.push(h);
        self.blocks.len() - 1
    }

    pub fn len(&self) -> usize {
        self.blocks.len()
    }
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    pub fn pose(&self, i: usize) -> BlockPose {
        let p = self.world.bodies[self.blocks[i]].position();
        let t = p.translation;
        let r = p.rotation;
        BlockPose {
            position_mm: [t.x as f64 / MM, t.y as f64 / MM, t.z as f64 / MM],
            rotation: glam::DQuat::from_xyzw(r.x as f64, r.y as f64, r.z as f64, r.w as f64),
        }
    }

    /// Sets a block's linear velocity (m/s), e.g. to push it in a test or a probe.
    pub fn push(&mut self, i: usize, velocity: [f64; 3]) {
        let v = Vector::new(velocity[0] as f32, velocity[1] as f32, velocity[2] as f32);
        self.world.bodies[self.blocks[i]].set_linvel(v, true);
    }

    pub fn poses(&self) -> Vec<BlockPose> {
        (0..self.blocks.len()).map(|i| self.pose(i)).collect()
    }

    /// One time step, then torsional friction at every contact.
    pub fn step(&mut self) {
        self.world.step();
        self.apply_spinning_friction();
    }

    /// Changes the solver iterations of the steps to come (see
    /// [`PhysicsParams::solver_iterations`]).
    pub fn set_solver_iterations(&mut self, iterations: usize) {
        self.world.integration_parameters.num_solver_iterations = iterations;
    }

    pub fn run(&mut self, steps: u32) {
        for _ in 0..steps {
            self.step();
        }
    }

    /// rapier has no spinning friction: after each step, each contact's relative spin
    /// about its normal is braked by an angular impulse of at most mu_spin * J_n
    /// (J_n the contact's normal impulse of this step), like Bullet's spinning friction.
    fn apply_spinning_friction(&mut self) {
        let mut kicks = std::mem::take(&mut self.kicks);
        kicks.clear();
        let bodies = &self.world.bodies;
        for pair in self.world.narrow_phase.contact_pairs() {
            let PairContacts::Rigid(rigid) = &pair.contacts else {
                continue;
            };
            let (c1, c2) = (
                &self.world.colliders[pair.collider1],
                &self.world.colliders[pair.collider2],
            );
            let mu = spin_of(c1) * spin_of(c2);
            if mu <= 0.0 {
                continue;
            }
            let (Some(h1), Some(h2)) = (c1.parent(), c2.parent()) else {
                continue;
            };
            let (b1, b2) = (&bodies[h1], &bodies[h2]);
            for m in rigid.solver_manifolds() {
                let jn: f32 = m.points.iter().map(|p| p.data.impulse).sum();
                if jn <= 0.0 {
                    continue;
                }
                let n = m.data.normal;
                let inv = |b: &RigidBody| {
                    if b.is_dynamic() {
                        n.dot(b.mass_properties().effective_world_inv_inertia * n)
                    } else {
                        0.0
                    }
                };
                let k = inv(b1) + inv(b2);
                if k <= 0.0 {
                    continue;
                }
                let w_rel = (b1.angvel() - b2.angvel()).dot(n);
                let lambda = (w_rel / k).clamp(-mu * jn, mu * jn);
                if b1.is_dynamic() {
                    kicks.push((h1, -lambda * n));
                }
                if b2.is_dynamic() {
                    kicks.push((h2, lambda * n));
                }
            }
        }
        for &(h, imp) in &kicks {
            self.world.bodies[h].apply_torque_impulse(imp, false);
        }
        self.kicks = kicks;
    }
}
