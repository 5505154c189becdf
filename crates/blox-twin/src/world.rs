//! The digital twin's physics world (rapier3d, SI, world = workcell frame): the
//! table, the tray, the tilt plate (a kinematic body that tips about its hinge),
//! the bracket (fixed), the blocks (dynamic), and the robot: kinematic colliders
//! for the suction cup, the gripper body and the camera housing (one body at the
//! TCP, which a held block is fixed to by a joint while the vacuum holds it) and
//! for the wrist links and the forearm (capsules posed from the joints), all of
//! the workcell's own sizes. The robot's parts touch blocks only (the planner's
//! checks keep them off the fixtures); every contact of a part with a block is
//! reported by [`TwinWorld::robot_contacts`], so a gripper that brushes a
//! neighbour pushes it and the trial knows.
//!
//! Contact parameters follow blox-sim's `BlockWorld` (the paper's values, 240 Hz
//! contact stiffness, no contact recycling) except the friction model: per-point
//! Coulomb, because the simplified model lets lying cylinders roll faster and
//! faster. rapier has no spinning or rolling friction; the twin damps the blocks'
//! rotation instead ([`ROLLING_DAMPING`]).
//!
//! Most of a trial is the robot carrying a block through free air over blocks at
//! rest. [`TwinWorld::advance`] skips the solver for such a step: when every block
//! has been at rest for [`QUIET_STEPS`] and no robot part, nor the held block, comes
//! within [`SKIP_CLEARANCE_M`] of another block (or the held block of a fixture), the
//! robot moves to where the step would put it, the held block rigidly with it, and
//! nothing else changes, which is what the solver would compute up to creep. The
//! first step near anything, or after anything moved, is simulated again.

use blox_core::Shape;
use blox_robot::collision::{ShapeKind, Solid, bracket_solids, robot_parts};
use blox_robot::kinematics::Joints;
use blox_robot::math::{MM_PER_M, Pose, orthonormalize, rot_x};
use blox_robot::workcell::Workcell;
use blox_sim::PhysicsParams;
use glam::{DMat3, DQuat, DVec3};
use rapier3d::prelude::*;

fn to_rp(p: &Pose) -> rapier3d::math::Pose {
    let q = DQuat::from_mat3(&p.rot).normalize();
    rapier3d::math::Pose::from_parts(
        Vector::new(p.pos.x as f32, p.pos.y as f32, p.pos.z as f32),
        Rotation::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

fn from_rp(p: &rapier3d::math::Pose) -> Pose {
    let t = p.translation;
    let r = p.rotation;
    let q = DQuat::from_xyzw(r.x as f64, r.y as f64, r.z as f64, r.w as f64).normalize();
    Pose::new(
        orthonormalize(&DMat3::from_quat(q)),
        DVec3::new(t.x as f64, t.y as f64, t.z as f64),
    )
}

/// One block in the twin.
#[derive(Clone, Debug)]
pub struct TwinBlock {
    pub type_name: String,
    pub shape: Shape,
    /// Extents along the type axes (m).
    pub ext: DVec3,
    pub color: [f64; 3],
    density: f32,
    friction: f32,
    body: RigidBodyHandle,
    collider: ColliderHandle,
    /// A cylinder currently simulated as a prism (see [`PRISM_SIDES`]).
    prism: bool,
    /// Placed in the structure.
    built: bool,
    /// The robot passes through it: held, or just let go and the cup not yet clear.
    robot_passes: bool,
}

/// Collision groups: the robot's parts meet blocks only (fixtures are the planner's
/// checks' business; a kinematic body never pushes a fixed one anyway).
const BLOCKS: Group = Group::GROUP_1;
const FIXTURES: Group = Group::GROUP_2;
const ROBOT: Group = Group::GROUP_3;

fn block_groups(robot_passes: bool) -> InteractionGroups {
    let filter = if robot_passes {
        Group::ALL.difference(ROBOT)
    } else {
        Group::ALL
    };
    InteractionGroups::new(BLOCKS, filter, InteractionTestMode::And)
}

fn fixture_groups() -> InteractionGroups {
    InteractionGroups::new(
        FIXTURES,
        Group::ALL.difference(ROBOT),
        InteractionTestMode::And,
    )
}

/// One moving part of the robot as a kinematic collider.
#[derive(Clone, Debug)]
pub struct RobotPart {
    /// As the planner's checks name it ("the gripper body", "wrist 2").
    pub name: String,
    collider: ColliderHandle,
    /// A link of the arm has its own body, posed from the joints; `None`: the part
    /// rides on the tool body (the TCP).
    link: Option<RigidBodyHandle>,
}

/// A robot part touching a block: one record per part, block and activity of the
/// robot (see [`TwinWorld::begin_activity`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Touch {
    /// Index into [`TwinWorld::robot`].
    pub part: usize,
    pub block: usize,
    /// The activity it happened in (0 before the first).
    pub activity: usize,
    /// The block was part of the structure (see [`TwinWorld::mark_built`]).
    pub in_structure: bool,
    pub max_force_n: f64,
    pub seconds: f64,
    /// How far (m) the block moved from where it was at the first touch, until the
    /// activity ended.
    pub pushed_m: f64,
    start: DVec3,
}

/// The cup lets go of a block's contact (the robot stops passing through it) once
/// it is this far (m) from it.
const CUP_CLEAR_M: f64 = 0.003;

/// A cylinder that lies (axis within ~25 deg of level) is simulated as a prism with
/// this many sides: two of rapier's native cylinders side by side push each other
/// apart and roll away (measured: 134 mm in 10 s), a prism rests on a facet. Upright
/// cylinders, the ones structures are made of, stay native (blox-sim's agreement
/// with the paper's simulator was measured with them).
pub const PRISM_SIDES: usize = 24;

fn block_collider(
    shape: Shape,
    ext: DVec3,
    prism: bool,
    density: f32,
    friction: f32,
) -> ColliderBuilder {
    let b = match shape {
        Shape::Cuboid => ColliderBuilder::cuboid(
            (ext.x / 2.0) as f32,
            (ext.y / 2.0) as f32,
            (ext.z / 2.0) as f32,
        ),
        Shape::Cylinder if prism => {
            // Same cross-section area as the disc.
            let n = PRISM_SIDES as f64;
            let r = ext.x / 2.0
                * (std::f64::consts::TAU / (n * (std::f64::consts::TAU / n).sin())).sqrt();
            let mut pts = Vec::with_capacity(2 * PRISM_SIDES);
            for k in 0..PRISM_SIDES {
                let a = (k as f64 + 0.5) * std::f64::consts::TAU / n;
                for z in [-ext.z / 2.0, ext.z / 2.0] {
                    pts.push(Vector::new(
                        (r * a.cos()) as f32,
                        (r * a.sin()) as f32,
                        z as f32,
                    ));
                }
            }
            ColliderBuilder::convex_hull(&pts).expect("a prism is convex")
        }
        Shape::Cylinder => ColliderBuilder::cylinder((ext.z / 2.0) as f32, (ext.x / 2.0) as f32)
            .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0)),
    };
    b.density(density)
        .friction(friction)
        .friction_combine_rule(CoefficientCombineRule::Multiply)
}

/// Steps in a row every block must have been at rest (below [`REST_SPEED_M_S`])
/// before a step may be skipped (0.1 s at 240 Hz, what `settle` waits for).
pub const QUIET_STEPS: u32 = 24;
/// A block moving slower than this (m/s, and 0.05 m times its spin) is at rest.
pub const REST_SPEED_M_S: f64 = 2e-3;
/// How far (m) the moving robot and its block keep from everything else (their
/// bounding boxes, loosened by this) for a step to be skipped: more than a step at
/// the carry speed (1.7 mm), so the first simulated step near a block starts with a
/// gap no step closes (rapier's speculative contacts push only then).
pub const SKIP_CLEARANCE_M: f64 = 0.005;

/// Boxes of the blocks (all but the held one) and of the fixtures.
struct Still {
    blocks: Vec<Aabb>,
    fixtures: Vec<Aabb>,
}

pub struct TwinWorld {
    world: PhysicsWorld,
    /// The table, the tray, the bracket and the plate (a held block meets them).
    fixtures: Vec<ColliderHandle>,
    /// Simulated steps in a row in which every block but the held one was at rest,
    /// and every block.
    quiet: u32,
    quiet_all: u32,
    /// Bounding boxes of what stands still while steps are skipped (`None`: to be
    /// computed, after anything moved).
    still: Option<Still>,
    /// Steps skipped so far (see [`advance`](Self::advance)), and whether the last was.
    skipped: u64,
    last_skipped: bool,
    /// Whether [`advance`](Self::advance) may skip steps at all.
    pub skip_idle_steps: bool,
    pub blocks: Vec<TwinBlock>,
    plate: RigidBodyHandle,
    plate_rest: Pose,
    tool: RigidBodyHandle,
    /// The robot's parts: those on the tool first (cup, gripper body, camera
    /// housing), then the arm's links.
    pub robot: Vec<RobotPart>,
    /// The robot's bodies: the tool, then the arm's links.
    robot_bodies: Vec<RigidBodyHandle>,
    /// Every touch of a robot part on a block, and where the current activity's
    /// records begin.
    pub touches: Vec<Touch>,
    activity: usize,
    activity_start: usize,
    /// Blocks the cup let go of: the robot passes through them until it is clear.
    let_go: Vec<usize>,
    suction: Option<(usize, ImpulseJointHandle)>,
    pub dt: f64,
    /// Simulated time (s).
    pub time: f64,
    steps: u64,
}

impl TwinWorld {
    pub fn new(w: &Workcell, physics: &PhysicsParams) -> TwinWorld {
        // Per-point Coulomb friction: with rapier's simplified model (one cone per
        // manifold plus a twist constraint) a lying cylinder rolling on the tray floor
        // speeds up instead of stopping (measured: 30 to 80 mm/s in 4 s).
        let mut world = physics.empty_world(FrictionModel::Coulomb);
        let fixed_friction = physics.ground_friction as f32;
        // Table: a thick slab under z = table top.
        let table_z = (w.table_z_mm / MM_PER_M) as f32;
        let mut fixtures = Vec::new();
        let table = world.insert_body(RigidBodyBuilder::fixed().translation(Vector::new(
            0.4,
            0.0,
            table_z - 0.5,
        )));
        fixtures.push(
            world.insert_collider(
                ColliderBuilder::cuboid(2.0, 2.0, 0.5)
                    .friction(fixed_friction)
                    .friction_combine_rule(CoefficientCombineRule::Multiply)
                    .collision_groups(fixture_groups()),
                Some(table),
            ),
        );
        // Tray floor and walls, and the bracket: fixed cuboids from the collision model.
        let mut fixed: Vec<Solid> = blox_robot::collision::fixtures(w)
            .into_iter()
            .filter(|s| s.name.starts_with("the tray"))
            .collect();
        fixed.extend(bracket_solids(w));
        for s in &fixed {
            let ShapeKind::Cuboid { half } = s.shape else {
                continue;
            };
            let b = world.insert_body(RigidBodyBuilder::fixed().pose(to_rp(&s.pose)));
            fixtures.push(
                world.insert_collider(
                    ColliderBuilder::cuboid(half.x as f32, half.y as f32, half.z as f32)
                        .friction(fixed_friction)
                        .friction_combine_rule(CoefficientCombineRule::Multiply)
                        .collision_groups(fixture_groups()),
                    Some(b),
                ),
            );
        }
        // The tilt plate: kinematic, so it can be tipped along a prescribed motion.
        let p = &w.tilt_plate;
        let plate_rest = Pose::from_translation(DVec3::new(
            p.center_mm[0] / MM_PER_M,
            p.center_mm[1] / MM_PER_M,
            (p.top_z_mm - p.thickness_mm / 2.0) / MM_PER_M,
        ));
        let plate = world.insert_body(
            RigidBodyBuilder::kinematic_position_based()
                .pose(to_rp(&plate_rest))
                .can_sleep(false),
        );
        fixtures.push(
            world.insert_collider(
                ColliderBuilder::cuboid(
                    (p.size_mm[0] / 2e3) as f32,
                    (p.size_mm[1] / 2e3) as f32,
                    (p.thickness_mm / 2e3) as f32,
                )
                .friction(PLATE_FRICTION)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .collision_groups(fixture_groups()),
                Some(plate),
            ),
        );
        let tool = world.insert_body(RigidBodyBuilder::kinematic_position_based().can_sleep(false));
        let robot = add_robot(&mut world, tool, w);
        let robot_bodies = std::iter::once(tool)
            .chain(robot.iter().filter_map(|p| p.link))
            .collect();
        let mut t = TwinWorld {
            dt: physics.dt,
            world,
            fixtures,
            quiet: 0,
            quiet_all: 0,
            still: None,
            skipped: 0,
            last_skipped: false,
            skip_idle_steps: true,
            blocks: Vec::new(),
            plate,
            plate_rest,
            tool,
            robot,
            robot_bodies,
            touches: Vec::new(),
            activity: 0,
            activity_start: 0,
            let_go: Vec::new(),
            suction: None,
            time: 0.0,
            steps: 0,
        };
        t.place_robot(w, &w.home(), None);
        t
    }

    /// Adds a block of a type at `pose` (type frame in the world).
    #[allow(clippy::too_many_arguments)]
    pub fn add_block(
        &mut self,
        type_name: &str,
        shape: Shape,
        ext: DVec3,
        pose: &Pose,
        density: f64,
        friction: f64,
        color: [f64; 3],
    ) -> usize {
        // rapier has no rolling resistance: a lying cylinder nudged once would roll
        // across the tray forever. Angular damping stands in for it.
        let body = self.world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(to_rp(pose))
                .can_sleep(false)
                .angular_damping(ROLLING_DAMPING)
                .ccd_enabled(false),
        );
        let prism = shape == Shape::Cylinder && lying(&pose.rot);
        let collider = self.world.insert_collider(
            block_collider(shape, ext, prism, density as f32, friction as f32)
                .collision_groups(block_groups(false)),
            Some(body),
        );
        self.disturbed();
        self.blocks.push(TwinBlock {
            type_name: type_name.to_owned(),
            shape,
            ext,
            color,
            density: density as f32,
            friction: friction as f32,
            body,
            collider,
            prism,
            built: false,
            robot_passes: false,
        });
        self.blocks.len() - 1
    }

    /// Swaps cylinders between the native shape (upright) and the prism (lying).
    fn update_shapes(&mut self) {
        for k in 0..self.blocks.len() {
            let b = &self.blocks[k];
            if b.shape != Shape::Cylinder {
                continue;
            }
            let want = lying(&from_rp(self.world.bodies[b.body].position()).rot);
            if want == b.prism {
                continue;
            }
            let (body, old) = (b.body, b.collider);
            let c = block_collider(b.shape, b.ext, want, b.density, b.friction)
                .collision_groups(block_groups(b.robot_passes));
            self.world.remove_collider(old);
            let h = self.world.insert_collider(c, Some(body));
            let b = &mut self.blocks[k];
            b.collider = h;
            b.prism = want;
        }
    }

    pub fn pose(&self, i: usize) -> Pose {
        from_rp(self.world.bodies[self.blocks[i].body].position())
    }

    /// Moves a block (a person's hand, or a reset intervention) and stops it.
    pub fn teleport(&mut self, i: usize, pose: &Pose) {
        let b = &mut self.world.bodies[self.blocks[i].body];
        b.set_position(to_rp(pose), true);
        b.set_linvel(Vector::ZERO, true);
        b.set_angvel(Vector::ZERO, true);
        self.disturbed();
    }

    /// Linear (m/s) and angular (rad/s) speed of block `i`.
    pub fn speed(&self, i: usize) -> (f64, f64) {
        let body = &self.world.bodies[self.blocks[i].body];
        (body.linvel().length() as f64, body.angvel().length() as f64)
    }

    /// Largest linear speed (m/s) of any block.
    pub fn max_speed(&self) -> f64 {
        self.blocks
            .iter()
            .map(|b| self.block_speed(b))
            .fold(0.0, f64::max)
    }

    /// How fast a block moves (m/s): its linear speed, or 0.05 m times its spin.
    fn block_speed(&self, b: &TwinBlock) -> f64 {
        let body = &self.world.bodies[b.body];
        (body.linvel().length() as f64).max(body.angvel().length() as f64 * 0.05)
    }

    /// Something moved other than by a simulated step: no skipping until the world
    /// has been at rest again for [`QUIET_STEPS`].
    fn disturbed(&mut self) {
        self.quiet = 0;
        self.quiet_all = 0;
        self.still = None;
    }

    /// One simulated step.
    pub fn step(&mut self) {
        self.world.step();
        self.time += self.dt;
        self.rolling_resistance();
        self.steps += 1;
        self.last_skipped = false;
        if self.steps.is_multiple_of(8) {
            self.update_shapes();
        }
        self.restore_robot_contacts();
        self.record_touches();
        let held = self.held();
        let at_rest = |b: &TwinBlock| self.block_speed(b) < REST_SPEED_M_S;
        let others = (self.blocks.iter().enumerate()).all(|(i, b)| Some(i) == held || at_rest(b));
        let all = others && held.is_none_or(|h| at_rest(&self.blocks[h]));
        self.quiet = if others { self.quiet + 1 } else { 0 };
        self.quiet_all = if all { self.quiet_all + 1 } else { 0 };
        self.still = None;
    }

    /// One step of the robot's motion (after [`move_robot`](Self::move_robot)):
    /// simulated, or skipped when nothing can happen in it (see the module doc).
    pub fn advance(&mut self) {
        if !self.skip_idle_steps {
            self.step();
        } else if self.quiet_all >= QUIET_STEPS && self.robot_is_still() {
            // Everything at rest, the held block too, and the robot holds still:
            // the world stays as it is (the contacts with it).
            self.time += self.dt;
            self.steps += 1;
            self.skipped += 1;
        } else if self.quiet >= QUIET_STEPS && self.robot_is_clear() {
            self.skip_step();
        } else {
            self.step();
        }
    }

    /// Steps skipped so far by [`advance`](Self::advance), and all steps.
    pub fn step_counts(&self) -> (u64, u64) {
        (self.skipped, self.steps)
    }

    /// Whether the robot's parts and the held block, where this step puts them, keep
    /// [`SKIP_CLEARANCE_M`] from every other block (and the held block from the
    /// fixtures), by bounding boxes.
    fn robot_is_clear(&mut self) -> bool {
        let margin = SKIP_CLEARANCE_M as f32;
        let held = self.held();
        let held_at = self.held_frame();
        let (bodies, colliders) = (&self.world.bodies, &self.world.colliders);
        // A collider's box with its body at `at`.
        let aabb_at = |c: ColliderHandle, at: &rapier3d::math::Pose| {
            let col = &colliders[c];
            let local = col
                .position_wrt_parent()
                .copied()
                .unwrap_or(rapier3d::math::Pose::IDENTITY);
            col.shape().compute_aabb(&(*at * local))
        };
        let aabb_now = |c: ColliderHandle| {
            let body = colliders[c].parent().expect("attached");
            aabb_at(c, bodies[body].position())
        };
        // What stands still while steps are skipped: boxed once.
        let still = self.still.get_or_insert_with(|| Still {
            blocks: (self.blocks.iter().enumerate())
                .filter(|(i, _)| Some(*i) != held)
                .map(|(_, b)| aabb_now(b.collider))
                .collect(),
            fixtures: self.fixtures.iter().map(|&f| aabb_now(f)).collect(),
        });
        let hits = |b: &Aabb, of: &[Aabb]| of.iter().any(|o| o.intersects(b));
        for part in &self.robot {
            let body = part.link.unwrap_or(self.tool);
            let b = aabb_at(part.collider, bodies[body].next_position()).loosened(margin);
            if hits(&b, &still.blocks) {
                return false;
            }
        }
        if let Some((i, frame)) = held_at {
            let at = *bodies[self.tool].next_position() * frame;
            let b = aabb_at(self.blocks[i].collider, &at).loosened(margin);
            if hits(&b, &still.blocks) || hits(&b, &still.fixtures) {
                return false;
            }
        }
        true
    }

    /// Whether no part of the robot moves in this step.
    fn robot_is_still(&self) -> bool {
        self.robot_bodies.iter().all(|&h| {
            let b = &self.world.bodies[h];
            b.position() == b.next_position()
        })
    }

    /// The step [`advance`](Self::advance) skips: the robot's bodies go where they
    /// were driven, the held block with the tool (moving as it does), time passes.
    fn skip_step(&mut self) {
        let dt = self.dt as f32;
        let tool_next = *self.world.bodies[self.tool].next_position();
        if let Some((i, frame)) = self.held_frame() {
            let to = tool_next * frame;
            let body = &mut self.world.bodies[self.blocks[i].body];
            let from = *body.position();
            body.set_position(to, false);
            body.set_linvel((to.translation - from.translation) / dt, false);
            body.set_angvel(
                (to.rotation * from.rotation.inverse()).to_scaled_axis() / dt,
                false,
            );
        }
        for &h in &self.robot_bodies {
            let b = &mut self.world.bodies[h];
            let next = *b.next_position();
            b.set_position(next, false);
        }
        // Clear of every block by the margin: the cup is clear of those it let go of.
        for i in std::mem::take(&mut self.let_go) {
            if self.held() != Some(i) {
                self.set_robot_passes(i, false);
            }
        }
        self.time += self.dt;
        self.steps += 1;
        self.skipped += 1;
        self.last_skipped = true;
    }

    /// The robot begins a new activity (a step of the plan): touches from now on are
    /// recorded apart from the last one's.
    pub fn begin_activity(&mut self) {
        self.activity += 1;
        self.activity_start = self.touches.len();
    }

    /// Block `i` now belongs to the structure.
    pub fn mark_built(&mut self, i: usize) {
        self.blocks[i].built = true;
    }

    fn record_touches(&mut self) {
        for (part, block, force) in self.robot_contacts() {
            let k = match (self.activity_start..self.touches.len())
                .find(|&k| self.touches[k].part == part && self.touches[k].block == block)
            {
                Some(k) => k,
                None => {
                    self.touches.push(Touch {
                        part,
                        block,
                        activity: self.activity,
                        in_structure: self.blocks[block].built,
                        max_force_n: 0.0,
                        seconds: 0.0,
                        pushed_m: 0.0,
                        start: self.pose(block).pos,
                    });
                    self.touches.len() - 1
                }
            };
            let t = &mut self.touches[k];
            t.max_force_n = t.max_force_n.max(force);
            t.seconds += self.dt;
        }
        for k in self.activity_start..self.touches.len() {
            let moved = (self.pose(self.touches[k].block).pos - self.touches[k].start).length();
            let t = &mut self.touches[k];
            t.pushed_m = t.pushed_m.max(moved);
        }
    }

    /// The robot passes through block `i` (or stops passing through it).
    pub fn set_robot_passes(&mut self, i: usize, passes: bool) {
        let b = &mut self.blocks[i];
        if b.robot_passes != passes {
            b.robot_passes = passes;
            self.world.colliders[b.collider].set_collision_groups(block_groups(passes));
        }
    }

    /// The cup is about to seal on block `i`: the robot passes through it (until
    /// [`let_go_of`](Self::let_go_of), or the release after a grip).
    pub fn approach(&mut self, i: usize) {
        self.set_robot_passes(i, true);
    }

    /// The cup leaves block `i`: the robot meets it again once the cup is clear.
    pub fn let_go_of(&mut self, i: usize) {
        if !self.let_go.contains(&i) {
            self.let_go.push(i);
        }
    }

    /// A block the cup let go of meets the robot again once the cup is clear of it.
    fn restore_robot_contacts(&mut self) {
        let mut k = 0;
        while k < self.let_go.len() {
            let i = self.let_go[k];
            if self.held() == Some(i) {
                self.let_go.swap_remove(k);
            } else if self.cup_distance(i) > CUP_CLEAR_M {
                self.set_robot_passes(i, false);
                self.let_go.swap_remove(k);
            } else {
                k += 1;
            }
        }
    }

    /// Distance (m) from the suction cup to block `i`.
    pub fn cup_distance(&self, i: usize) -> f64 {
        let cup = &self.world.colliders[self.robot[PART_CUP].collider];
        let b = &self.world.colliders[self.blocks[i].collider];
        rapier3d::parry::query::distance(cup.position(), cup.shape(), b.position(), b.shape())
            .map(|d| d.distance as f64)
            .unwrap_or(f64::INFINITY)
    }

    /// Poses the robot at joints `q` (the planned configuration), with the TCP at
    /// `tcp` (the executed one: the planned TCP plus the trial's error; the arm's
    /// links follow the same offset). `None`: the planned TCP. Over the next step.
    pub fn move_robot(&mut self, w: &Workcell, q: &Joints, tcp: Option<&Pose>) {
        self.pose_robot(w, q, tcp, false);
    }

    /// [`move_robot`](Self::move_robot) at once (nothing held, nothing pushed).
    pub fn place_robot(&mut self, w: &Workcell, q: &Joints, tcp: Option<&Pose>) {
        self.pose_robot(w, q, tcp, true);
    }

    fn pose_robot(&mut self, w: &Workcell, q: &Joints, tcp: Option<&Pose>, at_once: bool) {
        let planned = w.tcp_of(q);
        let exec = tcp.copied().unwrap_or(planned);
        let offset = exec * planned.inverse();
        if at_once {
            self.place_tool(&exec);
        } else {
            self.move_tool(&exec);
        }
        let parts = robot_parts(w, &w.ur(), q);
        for (part, solid) in self.robot.iter().zip(&parts) {
            let Some(body) = part.link else { continue };
            let ShapeKind::Capsule { a, b, .. } = solid.shape else {
                continue;
            };
            let pose = offset * link_pose(a, b);
            drive(&mut self.world.bodies[body], &pose, at_once);
        }
    }

    /// Contacts of robot parts with blocks in the last step: (part, block, force N).
    pub fn robot_contacts(&self) -> Vec<(usize, usize, f64)> {
        let mut out = Vec::new();
        if self.last_skipped {
            // Clear of every block (the contact pairs are the last simulated step's).
            return out;
        }
        for (k, part) in self.robot.iter().enumerate() {
            for pair in self.world.contact_pairs_with(part.collider) {
                let impulse = pair.total_impulse_magnitude() as f64;
                if impulse <= 0.0 {
                    continue;
                }
                let other = if pair.collider1 == part.collider {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if let Some(i) = self.blocks.iter().position(|b| b.collider == other) {
                    out.push((k, i, impulse / self.dt));
                }
            }
        }
        out
    }

    /// rapier has no rolling resistance, and a lying cylinder at rest creeps (a few
    /// mm/s, from its line contact): brake every cylinder's spin about its own axis
    /// by a constant deceleration, as a rolling-resistance coefficient would (0.01:
    /// 0.01 g / r).
    fn rolling_resistance(&mut self) {
        let dt = self.dt as f32;
        for b in &self.blocks {
            if b.shape != Shape::Cylinder {
                continue;
            }
            let body = &mut self.world.bodies[b.body];
            let axis = body.position().rotation * Vector::Z;
            let w = body.angvel();
            let wa = w.dot(axis);
            let decel = ROLLING_RESISTANCE * 9.81 / (b.ext.x as f32 / 2.0) * dt;
            let new = wa.signum() * (wa.abs() - decel).max(0.0);
            if (new - wa).abs() > 0.0 {
                body.set_angvel(w + axis * (new - wa), false);
            }
        }
    }

    pub fn run(&mut self, steps: u32) {
        for _ in 0..steps {
            self.step();
        }
    }

    /// Runs until every block is at rest (or `max_steps`).
    pub fn settle(&mut self, max_steps: u32) {
        let mut quiet = 0;
        for _ in 0..max_steps {
            self.step();
            if self.max_speed() < REST_SPEED_M_S {
                quiet += 1;
                if quiet >= QUIET_STEPS {
                    return;
                }
            } else {
                quiet = 0;
            }
        }
    }

    /// Puts the plate at `angle` (rad) about its hinge (positive tips it toward the tray).
    pub fn set_plate_angle(&mut self, w: &Workcell, angle: f64) {
        self.disturbed();
        let p = &w.tilt_plate;
        let hinge = DVec3::from_array(p.hinge_point_mm) / MM_PER_M;
        let axis = DVec3::from_array(p.hinge_axis).normalize();
        let r = DMat3::from_axis_angle(axis, angle);
        let pose = Pose::new(
            r * self.plate_rest.rot,
            hinge + r * (self.plate_rest.pos - hinge),
        );
        let mut target = to_rp(&pose);
        let cur = self.world.bodies[self.plate].position().rotation;
        if cur.dot(target.rotation) < 0.0 {
            target.rotation = -target.rotation;
        }
        self.world.bodies[self.plate].set_next_kinematic_position(target);
    }

    pub fn tool_pose(&self) -> Pose {
        from_rp(self.world.bodies[self.tool].position())
    }

    /// Drives the tool (TCP frame, with the parts on it) to `pose` over the next
    /// step; the arm's links stay (see [`move_robot`](Self::move_robot)).
    pub fn move_tool(&mut self, pose: &Pose) {
        drive(&mut self.world.bodies[self.tool], pose, false);
    }

    /// Puts the tool at `pose` at once.
    pub fn place_tool(&mut self, pose: &Pose) {
        drive(&mut self.world.bodies[self.tool], pose, true);
    }

    /// Fixes block `i` to the tool where it is now (the vacuum seals).
    pub fn grip(&mut self, i: usize) {
        self.release();
        self.disturbed();
        let tool = self.tool_pose();
        let rel = tool.inverse() * self.pose(i);
        let joint = FixedJointBuilder::new()
            .local_frame1(to_rp(&rel))
            .local_frame2(rapier3d::math::Pose::IDENTITY)
            .build();
        let h = self
            .world
            .insert_impulse_joint(self.tool, self.blocks[i].body, joint);
        self.suction = Some((i, h));
        self.set_robot_passes(i, true);
    }

    /// The vacuum goes off.
    pub fn release(&mut self) {
        if let Some((i, h)) = self.suction.take() {
            self.disturbed();
            self.world.remove_impulse_joint(h);
            self.let_go_of(i);
        }
    }

    /// How far (m) the held block is from where the suction joint wants it.
    pub fn held_deviation(&self) -> f64 {
        let Some((i, frame)) = self.held_frame() else {
            return 0.0;
        };
        let want = self.tool_pose() * from_rp(&frame);
        (self.pose(i).pos - want.pos).length()
    }

    /// The held block and where the suction joint holds it in the tool's frame.
    fn held_frame(&self) -> Option<(usize, rapier3d::math::Pose)> {
        let (i, h) = self.suction?;
        Some((
            i,
            self.world
                .impulse_joints
                .get(h)
                .expect("joint")
                .data
                .local_frame1,
        ))
    }

    pub fn held(&self) -> Option<usize> {
        self.suction.map(|s| s.0)
    }

    /// Contact force (N) on block `i` from everything it touches, last step.
    pub fn contact_force(&self, i: usize) -> f64 {
        if self.last_skipped && self.held() == Some(i) {
            // Clear of everything (the contact pairs are the last simulated step's).
            return 0.0;
        }
        let c = self.blocks[i].collider;
        let impulse: f64 = self
            .world
            .contact_pairs_with(c)
            .map(|p| p.total_impulse_magnitude() as f64)
            .sum();
        impulse / self.dt
    }

    /// The first block hit by a ray from `origin` along unit `dir` within `max` (m):
    /// (block, distance, surface normal).
    pub fn ray_to_block(
        &self,
        origin: DVec3,
        dir: DVec3,
        max: f64,
        skip: Option<usize>,
    ) -> Option<(usize, f64, DVec3)> {
        let ray = rapier3d::parry::query::Ray::new(
            Vector::new(origin.x as f32, origin.y as f32, origin.z as f32),
            Vector::new(dir.x as f32, dir.y as f32, dir.z as f32),
        );
        let mut best: Option<(usize, f64, DVec3)> = None;
        for (i, b) in self.blocks.iter().enumerate() {
            if Some(i) == skip {
                continue;
            }
            let col = &self.world.colliders[b.collider];
            if let Some(hit) =
                col.shape()
                    .cast_ray_and_get_normal(col.position(), &ray, max as f32, true)
            {
                let d = hit.time_of_impact as f64;
                if best.is_none_or(|(_, bd, _)| d < bd) {
                    let n = hit.normal;
                    best = Some((i, d, DVec3::new(n.x as f64, n.y as f64, n.z as f64)));
                }
            }
        }
        best
    }
}

/// Moves a kinematic body to `pose`: at once, or over the next step (so what it
/// meets is pushed).
fn drive(body: &mut RigidBody, pose: &Pose, at_once: bool) {
    let mut target = to_rp(pose);
    if at_once {
        body.set_position(target, true);
        return;
    }
    // Keep the quaternion on the current one's side: the opposite sign is the
    // same rotation, but the kinematic velocity computed from it is a full turn.
    if body.position().rotation.dot(target.rotation) < 0.0 {
        target.rotation = -target.rotation;
    }
    body.set_next_kinematic_position(target);
}

/// The body pose of a capsule link from `a` to `b` (world): centred, z along it.
fn link_pose(a: DVec3, b: DVec3) -> Pose {
    let dir = (b - a).normalize_or(DVec3::Z);
    let rot = DMat3::from_quat(DQuat::from_rotation_arc(DVec3::Z, dir));
    Pose::new(orthonormalize(&rot), (a + b) / 2.0)
}

/// Index of the suction cup in [`TwinWorld::robot`] (as in the planner's checks).
pub const PART_CUP: usize = blox_robot::collision::PART_CUP;

/// The robot's parts as colliders: those rigid with the tool on the tool body (their
/// pose relative to the TCP is the same at any joints), the arm's capsules each on
/// a body of its own.
fn add_robot(world: &mut PhysicsWorld, tool: RigidBodyHandle, w: &Workcell) -> Vec<RobotPart> {
    let q = w.home();
    let tcp = w.tcp_of(&q);
    let groups = InteractionGroups::new(ROBOT, BLOCKS, InteractionTestMode::And);
    let mut out = Vec::new();
    for solid in robot_parts(w, &w.ur(), &q) {
        let (builder, link) = match solid.shape {
            ShapeKind::Capsule { a, b, radius } => {
                let body = world.insert_body(
                    RigidBodyBuilder::kinematic_position_based()
                        .pose(to_rp(&link_pose(a, b)))
                        .can_sleep(false),
                );
                let half = ((b - a).length() / 2.0) as f32;
                (ColliderBuilder::capsule_z(half, radius as f32), Some(body))
            }
            ShapeKind::Cylinder {
                radius,
                half_height,
            } => {
                // rapier's cylinder axis is y: turn it to the part's z.
                let rel = tcp.inverse() * solid.pose;
                let rel = Pose::new(rel.rot * rot_x(std::f64::consts::FRAC_PI_2), rel.pos);
                (
                    ColliderBuilder::cylinder(half_height as f32, radius as f32)
                        .position(to_rp(&rel)),
                    None,
                )
            }
            ShapeKind::Cuboid { half } => {
                let rel = tcp.inverse() * solid.pose;
                (
                    ColliderBuilder::cuboid(half.x as f32, half.y as f32, half.z as f32)
                        .position(to_rp(&rel)),
                    None,
                )
            }
            ShapeKind::HalfSpace => continue,
        };
        let c = builder
            .friction(ROBOT_FRICTION)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .collision_groups(groups);
        let collider = world.insert_collider(c, Some(link.unwrap_or(tool)));
        out.push(RobotPart {
            name: solid.name,
            collider,
            link,
        });
    }
    out
}

/// Friction of the robot's surfaces (aluminium and plastic against the blocks' PLA).
pub const ROBOT_FRICTION: f32 = 0.5;

/// A cylinder lies when its axis is within about 25 degrees of level.
fn lying(rot: &DMat3) -> bool {
    rot.z_axis.z.abs() < 0.9
}

/// Angular damping (1/s) of the blocks: spinning and tumbling lose energy as they
/// would to air and to the spinning friction rapier lacks.
pub const ROLLING_DAMPING: f32 = 2.0;
/// Rolling-resistance coefficient of a cylinder on the tray (see
/// `TwinWorld::rolling_resistance`).
pub const ROLLING_RESISTANCE: f32 = 0.01;

/// Friction of the tilt plate's surface: with the blocks' 0.5 the pair's is 0.3, so
/// they slide off at the plate's 35 degrees (tan 35 = 0.7).
pub const PLATE_FRICTION: f32 = 0.6;

#[cfg(test)]
mod tests {
    use super::*;

    fn cube_world() -> (TwinWorld, Workcell, usize) {
        let w = Workcell::default();
        let mut t = TwinWorld::new(&w, &PhysicsParams::default());
        let c = DVec3::new(0.40, 0.07, 0.0600125 + 0.0125);
        let i = t.add_block(
            "cube",
            Shape::Cuboid,
            DVec3::splat(0.025),
            &Pose::from_translation(c),
            1000.0,
            0.5,
            [0.8, 0.2, 0.2],
        );
        (t, w, i)
    }

    #[test]
    fn a_block_rests_on_the_plate_and_slides_off_when_it_tips() {
        let (mut t, w, i) = cube_world();
        t.settle(480);
        let p = t.pose(i).pos;
        assert!((p.z - 0.0725).abs() < 5e-4, "{p:?}");
        let tilt = w.tilt_plate.tilt_deg.to_radians();
        for k in 0..=240 {
            t.set_plate_angle(&w, tilt * k as f64 / 240.0);
            t.step();
        }
        t.run(480);
        let p = t.pose(i).pos;
        assert!(
            w.in_tray(p, 0.0),
            "the cube ended at {p:?}, outside the tray"
        );
    }

    #[test]
    fn the_tool_carries_a_gripped_block_and_lets_it_go() {
        let (mut t, _w, i) = cube_world();
        t.settle(240);
        let top = t.pose(i).pos + DVec3::Z * 0.0125;
        t.place_tool(&Pose::new(blox_robot::math::tool_down(0.0), top));
        t.grip(i);
        for k in 1..=240 {
            let p = top + DVec3::Z * (0.1 * k as f64 / 240.0);
            t.move_tool(&Pose::new(blox_robot::math::tool_down(0.0), p));
            t.step();
        }
        let lifted = t.pose(i).pos;
        assert!(
            (lifted.z - (top.z + 0.1 - 0.0125)).abs() < 2e-3,
            "{lifted:?}"
        );
        t.release();
        t.settle(480);
        let p = t.pose(i).pos;
        assert!(
            (p.z - 0.0725).abs() < 1e-3,
            "dropped back onto the plate: {p:?}"
        );
        // A ray from above finds its top face, facing up.
        let (b, d, n) = t
            .ray_to_block(p + DVec3::Z * 0.1, -DVec3::Z, 0.2, None)
            .unwrap();
        assert_eq!(b, i);
        assert!((d - (0.1 - 0.0125)).abs() < 1e-4 && n.z > 0.99);
    }
}

#[cfg(test)]
mod robot_tests {
    use super::*;
    use blox_robot::math::tool_down;

    /// A 100 mm post standing on the plate.
    fn post_world() -> (TwinWorld, usize, f64) {
        let w = Workcell::default();
        let mut t = TwinWorld::new(&w, &PhysicsParams::default());
        let plate = w.tilt_plate.top_z_mm / MM_PER_M;
        let i = t.add_block(
            "post",
            Shape::Cuboid,
            DVec3::new(0.025, 0.025, 0.1),
            &Pose::from_translation(DVec3::new(0.40, 0.08, plate + 0.05 + 1e-5)),
            1000.0,
            0.5,
            [0.5; 3],
        );
        t.settle(240);
        (t, i, plate)
    }

    #[test]
    fn the_gripper_body_pushes_a_block_it_sweeps_through() {
        let (mut t, i, plate) = post_world();
        let before = t.pose(i).pos;
        // The TCP 20 mm over the plate: the gripper body (60 to 150 mm above the TCP)
        // spans the post's top 20 mm; sweep it along x through the post.
        let at = |x: f64| Pose::new(tool_down(0.0), DVec3::new(x, 0.08, plate + 0.02));
        t.place_tool(&at(0.28));
        t.begin_activity();
        for k in 0..=240 {
            t.move_tool(&at(0.28 + 0.2 * k as f64 / 240.0));
            t.step();
        }
        let moved = (t.pose(i).pos - before).length();
        assert!(moved > 0.01, "the post moved only {:.1} mm", moved * 1e3);
        let touch = t.touches.iter().find(|c| c.block == i).expect("a touch");
        assert_eq!(t.robot[touch.part].name, "the gripper body");
        assert!(touch.max_force_n > 0.0 && touch.seconds > 0.0);
        assert!(touch.pushed_m > 0.01, "{touch:?}");
        assert!(!touch.in_structure);
    }

    /// Next to the post, a cube carried 100 mm up, over the post and down on its
    /// other side, let go 5 mm above the plate: where the cube and the post end,
    /// and the steps skipped.
    fn carry_over_the_post(skip: bool) -> (Pose, Pose, (u64, u64)) {
        let (mut t, post, plate) = post_world();
        t.skip_idle_steps = skip;
        let cube = t.add_block(
            "cube",
            Shape::Cuboid,
            DVec3::splat(0.025),
            &Pose::from_translation(DVec3::new(0.40, 0.0, plate + 0.0125 + 1e-5)),
            1000.0,
            0.5,
            [0.8, 0.2, 0.2],
        );
        t.settle(240);
        let top = t.pose(cube).pos + DVec3::Z * 0.0125;
        t.place_tool(&Pose::new(tool_down(0.0), top));
        t.grip(cube);
        t.run(24);
        let high = plate + 0.2;
        let mut path = |from: DVec3, to: DVec3, steps: usize| {
            for k in 1..=steps {
                let p = from.lerp(to, k as f64 / steps as f64);
                t.move_tool(&Pose::new(tool_down(0.0), p));
                t.advance();
            }
        };
        let (x, y) = (top.x, top.y);
        path(top, DVec3::new(x, y, high), 240);
        path(DVec3::new(x, y, high), DVec3::new(x, 0.16, high), 240);
        path(
            DVec3::new(x, 0.16, high),
            DVec3::new(x, 0.16, plate + 0.03),
            240,
        );
        t.release();
        t.settle(480);
        let counts = t.step_counts();
        (t.pose(cube), t.pose(post), counts)
    }

    #[test]
    fn skipping_idle_steps_carries_a_block_where_every_step_does() {
        let (cube, post, (skipped, steps)) = carry_over_the_post(true);
        let (cube_all, post_all, (none, _)) = carry_over_the_post(false);
        assert_eq!(none, 0);
        // Most of the carry is in free air over blocks at rest.
        assert!(
            skipped * 2 > steps,
            "only {skipped} of {steps} steps skipped"
        );
        let (d, a) = cube.error_to(&cube_all);
        assert!(
            d < 1e-3 && a < 0.02,
            "the cube ends {:.2} mm, {a:.3} rad apart",
            d * 1e3
        );
        assert!((cube.pos.y - 0.16).abs() < 3e-3, "{cube:?}");
        let (d, _) = post.error_to(&post_all);
        assert!(d < 1e-4, "the post moved {:.2} mm more", d * 1e3);
    }

    #[test]
    fn a_step_near_a_block_is_simulated_while_skipping() {
        // The sweep of the test above through the post, by `advance`: the world
        // has been at rest long enough to skip, and the post is met all the same.
        let (mut t, i, plate) = post_world();
        let before = t.pose(i).pos;
        let at = |x: f64| Pose::new(tool_down(0.0), DVec3::new(x, 0.08, plate + 0.02));
        t.place_tool(&at(0.28));
        for k in 0..=240 {
            t.move_tool(&at(0.28 + 0.2 * k as f64 / 240.0));
            t.advance();
        }
        let (skipped, _) = t.step_counts();
        assert!(skipped > 0, "the approach in free air was not skipped");
        let moved = (t.pose(i).pos - before).length();
        assert!(moved > 0.01, "the post moved only {:.1} mm", moved * 1e3);
        assert!(t.touches.iter().any(|c| c.block == i));
    }

    #[test]
    fn a_held_block_does_not_touch_the_cup_and_is_met_again_once_let_go() {
        let (mut t, i, _) = post_world();
        let top = t.pose(i).pos + DVec3::Z * 0.05;
        t.place_tool(&Pose::new(tool_down(0.0), top));
        t.grip(i);
        t.run(120);
        assert!(t.touches.is_empty(), "{:?}", t.touches);
        t.release();
        t.run(10);
        // The cup still sits on it: the robot passes through it until it is clear.
        assert!(t.touches.is_empty(), "{:?}", t.touches);
        for k in 1..=48 {
            t.move_tool(&Pose::new(
                tool_down(0.0),
                top + DVec3::Z * 0.0005 * k as f64,
            ));
            t.step();
        }
        assert!(!t.blocks[i].robot_passes);
        assert!(t.touches.is_empty(), "{:?}", t.touches);
    }
}

#[cfg(test)]
mod ray_tests {
    use super::*;

    #[test]
    fn rays_hit_a_lying_cylinder_where_its_surface_is() {
        let w = Workcell::default();
        let mut t = TwinWorld::new(&w, &PhysicsParams::default());
        // Axis along world x, lying on the tray floor.
        let rot = blox_robot::math::rot_y(std::f64::consts::FRAC_PI_2);
        let c = DVec3::new(0.4, -0.22, w.tray_floor_z() + 0.02);
        let i = t.add_block(
            "cyl",
            Shape::Cylinder,
            DVec3::splat(0.04),
            &Pose::new(rot, c),
            1000.0,
            0.5,
            [0.5; 3],
        );
        t.step();
        let c = t.pose(i).pos;
        for y in [-0.012, -0.006, 0.0, 0.004, 0.01] {
            let origin = DVec3::new(c.x + 0.005, c.y + y, c.z + 0.05);
            let (b, d, n) = t.ray_to_block(origin, -DVec3::Z, 0.1, None).unwrap();
            let want = 0.05 - (0.02f64 * 0.02 - y * y).sqrt();
            assert_eq!(b, i);
            // A lying cylinder is simulated as a 24-sided prism: within 0.5 mm.
            assert!(
                (d - want).abs() < 5e-4,
                "offset {y}: {d} vs {want}, normal {n:?}"
            );
        }
    }
}

#[cfg(test)]
mod rolling_tests {
    use super::*;

    #[test]
    fn a_lying_cylinder_stops_rolling() {
        let w = Workcell::default();
        let mut t = TwinWorld::new(&w, &PhysicsParams::default());
        let rot = blox_robot::math::rot_x(std::f64::consts::FRAC_PI_2);
        let c = DVec3::new(0.4, -0.22, w.tray_floor_z() + 0.02 + 1e-5);
        let i = t.add_block(
            "cyl",
            Shape::Cylinder,
            DVec3::splat(0.04),
            &Pose::new(rot, c),
            1000.0,
            0.5,
            [0.5; 3],
        );
        t.run(60);
        t.world.bodies[t.blocks[i].body].set_linvel(Vector::new(0.0, 0.05, 0.0), true);
        let mut trace = Vec::new();
        for k in 0..960 {
            t.step();
            if k % 120 == 0 {
                trace.push(t.speed(i));
            }
        }
        // Then it stays (a prism rests on a facet).
        let p = t.pose(i).pos;
        t.run(480);
        let d = (t.pose(i).pos - p).length();
        assert!(
            d < 0.003,
            "moved {:.1} mm more after stopping: {trace:?}",
            d * 1e3
        );
    }
}

#[cfg(test)]
mod creep_tests {
    use super::*;

    fn creep(gap: f64, parallel: bool) -> (f64, f64) {
        let w = Workcell::default();
        let mut t = TwinWorld::new(&w, &PhysicsParams::default());
        let rot = blox_robot::math::rot_y(std::f64::consts::FRAC_PI_2);
        let z = w.tray_floor_z() + 0.02 + 1e-5;
        let a = t.add_block(
            "c",
            Shape::Cylinder,
            DVec3::splat(0.04),
            &Pose::new(rot, DVec3::new(0.40, -0.22, z)),
            1000.0,
            0.5,
            [0.5; 3],
        );
        let r2 = if parallel {
            rot
        } else {
            blox_robot::math::rot_x(std::f64::consts::FRAC_PI_2)
        };
        let b = t.add_block(
            "c",
            Shape::Cylinder,
            DVec3::splat(0.04),
            &Pose::new(r2, DVec3::new(0.40, -0.22 + 0.04 + gap, z)),
            1000.0,
            0.5,
            [0.5; 3],
        );
        t.run(240);
        let (pa, pb) = (t.pose(a).pos, t.pose(b).pos);
        t.run(2400);
        ((t.pose(a).pos - pa).length(), (t.pose(b).pos - pb).length())
    }

    #[test]
    fn lying_cylinders_stay_put() {
        for (gap, par) in [(0.0, true), (0.002, true), (0.0, false), (0.05, true)] {
            let (da, db) = creep(gap, par);
            assert!(
                da < 0.002 && db < 0.002,
                "gap {gap} parallel {par}: moved {:.1} and {:.1} mm in 10 s",
                da * 1e3,
                db * 1e3
            );
        }
    }
}
