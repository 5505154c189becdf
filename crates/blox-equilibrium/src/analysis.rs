//! The static-equilibrium check of every construction prefix, and per-block margins.
//!
//! A prefix (the first n blocks) is split into groups of blocks connected through
//! block-on-block contacts; the ground joins nothing, so a group is what can move
//! together. A group's verdict and margins depend on its blocks alone, so each
//! distinct group is solved once for all prefixes it appears in (a 10-block design
//! has at most 19 distinct groups), and the groups are solved in parallel.
//!
//! Verdict: the L1 slack program of [`crate::model`]; the group is in equilibrium
//! when the largest slack of any of its blocks is at most
//! [`EquilibriumOptions::tolerance`] (a fraction of that block's weight, or of its
//! weight times its size for moments).
//!
//! Margin of a block: the largest horizontal load factor lambda (load = lambda times
//! the block's own weight, at its centre of mass, in the worst of
//! [`EquilibriumOptions::directions`] directions) that its group can carry; the
//! direction where lambda is least is its weak direction. Equivalent to the ground
//! tilting by atan(lambda) under that block alone. Whether the limit is tipping or
//! sliding is told by solving the weak direction again with unlimited friction.

use crate::contact::{Contact, Support, contacts};
use crate::model::{
    Body, Friction, FrictionModel, Load, MarginSolver, Model, SolveStatus, Solved, rows_of,
};
use blox_core::Block;
use blox_sim::PhysicsParams;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Which margins to compute (each costs `directions + 1` small programs per block).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarginScope {
    /// Verdicts only: the fast path.
    None,
    /// Margins of the blocks of the whole design (the last prefix).
    Final,
    /// Margins in every prefix; each block also gets its construction margin, the
    /// least over the prefixes that contain it.
    AllPrefixes,
}

/// Options of the analysis. Every field has a default, so `{}` is a valid JSON form.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EquilibriumOptions {
    pub friction: FrictionModel,
    /// Vertices of the polygon that stands in for a disc (inscribed; a multiple of 8
    /// puts a vertex on every margin direction). 24: the support reaches 99.1% of
    /// the radius between vertices.
    pub arc_vertices: u32,
    /// A block's bottom within this (mm) of another's top (or of z = 0) is a contact.
    pub contact_tolerance_mm: f64,
    /// Largest slack (fraction of a block's weight, or weight x size) still counted
    /// as equilibrium. The solver reaches about 1e-8; a centre of mass 0.01 mm past
    /// the edge of a 25 mm block gives about 1e-3.
    pub tolerance: f64,
    pub margins: MarginScope,
    /// Horizontal directions of the margin search, evenly spaced from +x.
    pub directions: u32,
    /// Margins are searched up to this load factor (1 = a 45 degree tilt); a block
    /// that carries it in every direction "holds".
    pub max_load_factor: f64,
    /// Iteration limit of the interior-point solver (Clarabel's default, 200).
    pub max_iter: u32,
    /// Accept a group without the optimiser when the elastic certificate (springs
    /// at the contact vertices, one linear solve) gives compressive forces that
    /// balance it: the same verdict, far faster. Off: every group is solved.
    pub elastic_shortcut: bool,
    /// Also ask, of every prefix in equilibrium, whether it stays in equilibrium
    /// with the ground tilted by atan(t) in each of the `directions` (every block
    /// of a group pushed by t times its weight at once): `tilt_holds` per prefix.
    /// The hybrid verdict's test of "clearly stable" (crate::hybrid); off: `None`.
    pub tilt_check: Option<f64>,
}

impl Default for EquilibriumOptions {
    fn default() -> Self {
        EquilibriumOptions {
            friction: FrictionModel::Pyramid { facets: 8 },
            arc_vertices: 24,
            contact_tolerance_mm: 0.05,
            tolerance: 1e-5,
            margins: MarginScope::None,
            directions: 8,
            max_load_factor: 1.0,
            max_iter: 200,
            elastic_shortcut: true,
            tilt_check: None,
        }
    }
}

impl EquilibriumOptions {
    /// The defaults with margins computed in `scope`.
    pub fn with_margins(scope: MarginScope) -> EquilibriumOptions {
        EquilibriumOptions {
            margins: scope,
            ..Default::default()
        }
    }

    pub fn validate(&self) -> Result<(), EquilibriumError> {
        let mut p = Vec::new();
        if let FrictionModel::Pyramid { facets } = self.friction
            && !(3..=64).contains(&facets)
        {
            p.push(format!(
                "friction pyramid facets must be 3..=64, got {facets}"
            ));
        }
        if !(8..=256).contains(&self.arc_vertices) {
            p.push(format!(
                "arc_vertices must be 8..=256, got {}",
                self.arc_vertices
            ));
        }
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.contact_tolerance_mm) || self.contact_tolerance_mm > 5.0 {
            p.push(format!(
                "contact_tolerance_mm must be in (0, 5], got {}",
                self.contact_tolerance_mm
            ));
        }
        if !pos(self.tolerance) || self.tolerance > 0.1 {
            p.push(format!(
                "tolerance must be in (0, 0.1], got {}",
                self.tolerance
            ));
        }
        if !(1..=64).contains(&self.directions) {
            p.push(format!(
                "directions must be 1..=64, got {}",
                self.directions
            ));
        }
        if !pos(self.max_load_factor) || self.max_load_factor > 100.0 {
            p.push(format!(
                "max_load_factor must be in (0, 100], got {}",
                self.max_load_factor
            ));
        }
        if let Some(t) = self.tilt_check
            && !(pos(t) && t <= 1.0)
        {
            p.push(format!("tilt_check must be in (0, 1], got {t}"));
        }
        if self.max_iter == 0 || self.max_iter > 10_000 {
            p.push(format!("max_iter must be 1..=10000, got {}", self.max_iter));
        }
        if p.is_empty() {
            Ok(())
        } else {
            Err(EquilibriumError { problems: p })
        }
    }
}

/// Input the analysis cannot use (non-finite numbers, bad options); every problem listed.
#[derive(Clone, Debug, PartialEq, Serialize, thiserror::Error)]
#[error("{}", .problems.join("; "))]
pub struct EquilibriumError {
    pub problems: Vec<String>,
}

/// The verdict on one prefix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every group can be in equilibrium.
    Stable,
    /// Some group cannot: no compressive, frictional contact forces balance it.
    Unstable,
    /// No group is unstable, but the solver failed on some group: no verdict.
    SolverFailed,
}

/// What limits a block's margin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitMode {
    /// Pushing it in the weak direction tips it (or what it rests on) over.
    Tipping,
    /// Pushing it in the weak direction makes a contact slide (friction runs out
    /// before anything tips).
    Sliding,
    /// Carries the largest searched load factor in every direction.
    Holds,
    /// This block cannot be balanced even without a push (its equations needed
    /// slack): margin 0.
    Unbalanced,
    /// This block balances, but its group is not in equilibrium (another block of
    /// it is unbalanced): no margin.
    GroupUnbalanced,
    /// The solver failed: no margin.
    Unknown,
}

/// A horizontal direction: one of the `directions` evenly spaced from +x.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Direction {
    /// "+x", "+x+y", "+y", ... for the 8 main directions; else "37 deg from +x".
    pub name: String,
    /// Unit vector in the ground plane.
    pub xy: [f64; 2],
}

impl Direction {
    /// The direction nearest to the vector (x, y), named by its nearest main direction
    /// when within 22.5 degrees.
    pub fn of_vector(x: f64, y: f64) -> Direction {
        let a = y.atan2(x);
        let l = x.hypot(y).max(f64::MIN_POSITIVE);
        Direction {
            name: name_of_angle(a),
            xy: [x / l, y / l],
        }
    }
    fn of_index(k: u32, of: u32) -> Direction {
        let a = std::f64::consts::TAU * k as f64 / of as f64;
        Direction {
            name: name_of_angle(a),
            xy: [a.cos(), a.sin()],
        }
    }
}

fn name_of_angle(a: f64) -> String {
    const NAMES: [&str; 8] = ["+x", "+x+y", "+y", "-x+y", "-x", "-x-y", "-y", "+x-y"];
    let deg = a.to_degrees().rem_euclid(360.0);
    let k = (deg / 45.0).round();
    if (deg - 45.0 * k).abs() < 1e-6 {
        NAMES[(k as usize) % 8].to_owned()
    } else {
        format!("{deg:.0} deg from +x")
    }
}

/// The margin of one block in one prefix.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockMargin {
    pub index: usize,
    pub name: String,
    /// Load factor lambda (dimensionless, 0..=max_load_factor); `None` when the
    /// solver failed.
    pub margin: Option<f64>,
    /// The same as a tilt angle of the ground under this block alone: atan(lambda), deg.
    pub tilt_deg: Option<f64>,
    /// Where lambda is least (none for a block whose group is unbalanced without
    /// a known direction, or when the solver failed).
    pub weak_direction: Option<Direction>,
    pub mode: LimitMode,
    /// lambda in each searched direction, from +x counter-clockwise (empty when the
    /// group is unbalanced).
    pub by_direction: Vec<Option<f64>>,
    /// The worst solver status of this block's programs.
    pub solver_status: SolveStatus,
}

/// A block whose equations needed slack: it cannot be balanced.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Unbalanced {
    pub index: usize,
    pub name: String,
    /// Largest slack of its equations (fraction of its weight / weight x size).
    pub residual: f64,
    /// The way it tips (from the unbalanced moment), or the way its centre of mass
    /// lies off its supports; `None` when it rests on nothing.
    pub direction: Option<Direction>,
}

/// The verdict on one prefix.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PrefixEquilibrium {
    pub n: usize,
    pub verdict: Verdict,
    /// `Some(true)`: in equilibrium; `None`: the solver failed.
    pub feasible: Option<bool>,
    /// Largest slack of any block (`None` when the solver failed).
    pub residual: Option<f64>,
    /// The worst solver status over the prefix's groups (verdict programs).
    pub solver_status: SolveStatus,
    /// Groups of connected blocks in this prefix.
    pub groups: usize,
    pub unbalanced: Vec<Unbalanced>,
    /// Per block of the prefix, when margins were computed for it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margins: Option<Vec<BlockMargin>>,
    /// Least margin of the prefix and the block that has it.
    pub min_margin: Option<f64>,
    pub weakest_block: Option<usize>,
    /// With [`EquilibriumOptions::tilt_check`] and a prefix in equilibrium: does it
    /// stay so with the ground tilted by atan(t) in every direction?
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tilt_holds: Option<bool>,
}

/// One contact of the whole design, short form.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ContactSummary {
    pub upper: usize,
    pub lower: Support,
    pub z_mm: f64,
    pub area_mm2: f64,
    pub vertices: usize,
    pub mu: f64,
}

/// Per block: its margin in the whole design and its construction margin.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockSummary {
    pub index: usize,
    pub name: String,
    /// In the whole design (last prefix), when margins were computed.
    pub final_margin: Option<BlockMargin>,
    /// The least known margin over every prefix that contains the block (with
    /// [`MarginScope::AllPrefixes`]; 0 if the block itself is unbalanced in some
    /// prefix; prefixes where it has no margin, e.g. its group is unbalanced by
    /// another block, are skipped), and the prefix where it occurs.
    pub construction_margin: Option<BlockMargin>,
    pub construction_prefix: Option<usize>,
}

impl BlockSummary {
    /// The construction margin if computed, else the final one.
    pub fn weakest(&self) -> Option<&BlockMargin> {
        self.construction_margin
            .as_ref()
            .or(self.final_margin.as_ref())
    }
}

/// The static-equilibrium analysis of every prefix of a dropped design.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EquilibriumReport {
    /// `Some(true)`: every prefix in equilibrium; `Some(false)`: some prefix is
    /// not; `None`: none is unstable but the solver failed on some.
    pub stable: Option<bool>,
    /// Index of the block whose addition first made the structure unstable.
    pub first_unstable: Option<usize>,
    /// Prefixes without a verdict (solver failure).
    pub solver_failures: usize,
    pub prefixes: Vec<PrefixEquilibrium>,
    pub blocks: Vec<BlockSummary>,
    pub contacts: Vec<ContactSummary>,
    /// Programs solved (lone blocks on the ground need none).
    pub programs: usize,
    pub options: EquilibriumOptions,
}

impl EquilibriumReport {
    /// The verdicts as booleans (a failed solve counts as `None`).
    pub fn prefix_stable(&self) -> Vec<Option<bool>> {
        self.prefixes.iter().map(|p| p.feasible).collect()
    }
}

/// The result of one group's verdict program.
#[derive(Clone, Debug)]
struct GroupVerdict {
    status: SolveStatus,
    residual: Option<f64>,
    unbalanced: Vec<Unbalanced>,
}

/// Everything one analysis needs about the design.
struct Setup<'a> {
    blocks: &'a [Block],
    contacts: Vec<Contact>,
    bodies: Vec<Body>,
    opts: &'a EquilibriumOptions,
}

impl Setup<'_> {
    /// The contacts of the group's blocks on each other and on the ground
    /// (`group` sorted).
    fn contacts_within(&self, group: &[usize]) -> Vec<&Contact> {
        let inside = |i: usize| group.binary_search(&i).is_ok();
        self.contacts
            .iter()
            .filter(|c| {
                inside(c.upper)
                    && match c.lower {
                        Support::Ground => true,
                        Support::Block(j) => inside(j),
                    }
            })
            .collect()
    }

    fn model(&self, group: &[usize]) -> Model {
        let bodies: Vec<Body> = group.iter().map(|&i| self.bodies[i].clone()).collect();
        let cs = self.contacts_within(group);
        Model::new(bodies, &cs, self.opts.friction)
    }

    /// Does the group (in equilibrium under gravity) stay in equilibrium with the
    /// ground tilted by atan(t) along each of the option's directions?
    ///
    /// A sufficient test, exact for contact forces parallel to the tilted gravity:
    /// a uniform push of t W_b d on every block makes the load of each block lean
    /// by t, and vertex forces leaning the same way balance it exactly when, in the
    /// sheared frame x' = x + t z d, they balance the untilted problem (the
    /// moments of parallel forces only see the offsets across them). So the tilted
    /// problem is the gravity verdict's certificates (elastic springs, then the
    /// frictionless program) on the geometry sheared by t: centres of mass move by
    /// t z_com d, contact polygons by t z_contact d. Such forces lean by t from
    /// the normal: friction holds them where t <= mu cos(pi / facets) (the
    /// pyramid's inscribed cone).
    fn tilt_holds(&self, group: &[usize], t: f64, programs: bool) -> bool {
        let cs = self.contacts_within(group);
        let cone = match self.opts.friction {
            FrictionModel::Pyramid { facets } => (std::f64::consts::PI / facets as f64).cos(),
            FrictionModel::Cone => 1.0,
        };
        if cs.iter().any(|c| t > c.mu * cone) {
            return false;
        }
        let tree = support_tree(group, &cs);
        (0..self.opts.directions).all(|k| {
            let d = Direction::of_index(k, self.opts.directions).xy;
            let shift = |z: f64| [t * z * d[0], t * z * d[1]];
            if let Some(tree) = &tree {
                return self.tree_holds(group, tree, shift);
            }
            self.sheared_program_holds(group, &cs, t, d, programs)
        })
    }

    /// The sheared test of [`Setup::tilt_holds`] by the certificates: the elastic
    /// springs, then the frictionless program.
    /// `programs`: the frictionless program when the springs cannot accept (else
    /// only the springs: a cheaper, more conservative test).
    fn sheared_program_holds(
        &self,
        group: &[usize],
        cs: &[&Contact],
        t: f64,
        d: [f64; 2],
        programs: bool,
    ) -> bool {
        let shift = |z: f64| [t * z * d[0], t * z * d[1]];
        let bodies: Vec<Body> = group
            .iter()
            .map(|&i| {
                let mut b = self.bodies[i].clone();
                let [dx, dy] = shift(b.com[2]);
                b.com[0] += dx;
                b.com[1] += dy;
                b
            })
            .collect();
        let sheared: Vec<Contact> = cs
            .iter()
            .map(|c| {
                let [dx, dy] = shift(c.z_mm);
                let mut c = (*c).clone();
                for v in &mut c.polygon {
                    v[0] += dx;
                    v[1] += dy;
                }
                c
            })
            .collect();
        let refs: Vec<&Contact> = sheared.iter().collect();
        let model = Model::new(bodies, &refs, self.opts.friction);
        let tol = self.opts.tolerance;
        model.elastic_certificate().is_some_and(|r| r <= tol)
            || programs
                && model
                    .balance_fast(self.opts.max_iter)
                    .is_some_and(|r| r <= tol)
    }

    /// The verdict of a statically determinate group (every block on one contact),
    /// exact and without a program: each contact must hold the centre of mass of
    /// what rests on it. Friction cannot help under gravity alone: the tangential
    /// force of every contact of such a stack is zero. An unbalanced contact's
    /// residual is how far that centre of mass lies past the polygon's nearest edge
    /// line, in sizes of the block resting there (for one block on one contact, the
    /// moment slack of the full program); its upper block is the one reported.
    ///
    /// A group that is not such a stack can still have determinate tops: a block on
    /// one contact with everything resting on it (transitively) on one contact each.
    /// What rests on such a block reaches the rest of the group through its one
    /// contact alone, so that contact must hold the top's centre of mass whatever
    /// the rest does; a top out of balance makes the group unstable, with the same
    /// residual, without the full program.
    ///
    /// Used with [`EquilibriumOptions::tilt_check`] (the hybrid verdict); `None`: not
    /// a determinate stack, and no determinate top out of balance.
    fn tree_verdict(&self, group: &[usize]) -> Option<GroupVerdict> {
        let cs: Vec<&Contact> = self
            .contacts
            .iter()
            .filter(|c| group.binary_search(&c.upper).is_ok())
            .collect();
        let m = group.len();
        let position = |i: usize| group.binary_search(&i).ok();
        // Each member's supporting contacts; who rests on whom.
        let mut supports: Vec<Vec<&Contact>> = vec![Vec::new(); m];
        let mut above: Vec<Vec<usize>> = vec![Vec::new(); m];
        for c in &cs {
            let u = position(c.upper)?;
            supports[u].push(c);
            if let Support::Block(j) = c.lower {
                let l = position(j)?;
                // Blocks rest on earlier ones (the drop order): the top-down pass
                // below relies on it.
                if l >= u {
                    return None;
                }
                above[l].push(u);
            }
        }
        // Determinate: on one contact, and so is everything resting on it.
        let mut determinate = vec![false; m];
        for k in (0..m).rev() {
            determinate[k] = supports[k].len() == 1 && above[k].iter().all(|&u| determinate[u]);
        }
        let tree = determinate.iter().all(|&d| d);
        let mut load: Vec<(f64, [f64; 2])> = group
            .iter()
            .map(|&i| {
                let b = &self.bodies[i];
                (b.weight, [b.weight * b.com[0], b.weight * b.com[1]])
            })
            .collect();
        let mut unbalanced = Vec::new();
        let mut residual = 0.0f64;
        for k in (0..m).rev().filter(|&k| determinate[k]) {
            let c = supports[k][0];
            let (w, mo) = load[k];
            let p = [mo[0] / w, mo[1] / w];
            match outside_distance(&c.polygon, p) {
                Some(out) if out > 0.0 => {
                    let i = group[k];
                    let r = out / self.bodies[i].size;
                    residual = residual.max(r);
                    if r > self.opts.tolerance {
                        let (cx, cy) = centroid(&c.polygon);
                        unbalanced.push(Unbalanced {
                            index: i,
                            name: self.blocks[i].name.clone(),
                            residual: r,
                            direction: Some(Direction::of_vector(p[0] - cx, p[1] - cy)),
                        });
                    }
                }
                Some(_) => {}
                // A degenerate contact: a stack's verdict is unknown; a top's load
                // still goes through it.
                None if tree => return None,
                None => {}
            }
            if let Support::Block(j) = c.lower {
                let l = position(j)?;
                load[l].0 += w;
                load[l].1[0] += mo[0];
                load[l].1[1] += mo[1];
            }
        }
        if !tree && unbalanced.is_empty() {
            return None;
        }
        Some(GroupVerdict {
            status: SolveStatus::Solved,
            residual: Some(residual),
            unbalanced,
        })
    }

    /// The sheared test of [`Setup::tilt_holds`] for a statically determinate group
    /// (every block on exactly one contact): each contact carries what rests on it,
    /// so it holds exactly when the centre of mass of that load (sheared) lies
    /// inside its polygon (sheared alike). No program, and the same answer.
    fn tree_holds(
        &self,
        group: &[usize],
        tree: &[&Contact],
        shift: impl Fn(f64) -> [f64; 2],
    ) -> bool {
        // Later blocks rest on earlier ones: add each load to its support, top down.
        let mut load: Vec<(f64, [f64; 2])> = group
            .iter()
            .map(|&i| {
                let b = &self.bodies[i];
                let [dx, dy] = shift(b.com[2]);
                (
                    b.weight,
                    [b.weight * (b.com[0] + dx), b.weight * (b.com[1] + dy)],
                )
            })
            .collect();
        for (k, c) in tree.iter().enumerate().rev() {
            let (w, m) = load[k];
            // A weightless or non-finite load: nothing to certify.
            if w.is_nan() || w <= 0.0 {
                return false;
            }
            let [dx, dy] = shift(c.z_mm);
            let p = [m[0] / w - dx, m[1] / w - dy];
            if !inside_convex(&c.polygon, p) {
                return false;
            }
            if let Support::Block(j) = c.lower {
                let l = group.binary_search(&j).expect("supports are in the group");
                load[l].0 += w;
                load[l].1[0] += m[0];
                load[l].1[1] += m[1];
            }
        }
        true
    }

    /// A lone block standing on the ground on its whole footprint is balanced: its
    /// centre of mass is the centre of its footprint. No program needed.
    fn trivially_balanced(&self, group: &[usize]) -> bool {
        group.len() == 1
            && self
                .contacts
                .iter()
                .any(|c| c.upper == group[0] && c.lower == Support::Ground)
    }

    fn verdict(&self, group: &[usize]) -> (GroupVerdict, usize) {
        if self.trivially_balanced(group) {
            let v = GroupVerdict {
                status: SolveStatus::Solved,
                residual: Some(0.0),
                unbalanced: Vec::new(),
            };
            return (v, 0);
        }
        if self.opts.tilt_check.is_some()
            && let Some(v) = self.tree_verdict(group)
        {
            return (v, 0);
        }
        let model = self.model(group);
        // Certificates first (frictionless: when they balance, so does the full
        // program): the elastic spring solution, then the smallest program. Only a
        // group they cannot accept goes to the full program, which measures the
        // residual and names the unbalanced blocks.
        if self.opts.elastic_shortcut
            && let Some(residual) = model.elastic_certificate()
            && residual <= self.opts.tolerance
        {
            let v = GroupVerdict {
                status: SolveStatus::Solved,
                residual: Some(residual),
                unbalanced: Vec::new(),
            };
            return (v, 0);
        }
        if let Some(residual) = model.balance_fast(self.opts.max_iter)
            && residual <= self.opts.tolerance
        {
            let v = GroupVerdict {
                status: SolveStatus::Solved,
                residual: Some(residual),
                unbalanced: Vec::new(),
            };
            return (v, 1);
        }
        let sol = model.solve_verdict(self.opts.max_iter);
        if !sol.status.ok() {
            let v = GroupVerdict {
                status: if sol.status == SolveStatus::Infeasible {
                    // The slack program is always feasible: the solver got it wrong.
                    SolveStatus::NumericalError
                } else {
                    sol.status
                },
                residual: None,
                unbalanced: Vec::new(),
            };
            return (v, 2);
        }
        let nf = model.n_force();
        let ne = 6 * group.len();
        let slack = |r: usize| sol.x[nf + r] - sol.x[nf + ne + r];
        let mut residual = 0.0f64;
        let mut unbalanced = Vec::new();
        for (b, &i) in group.iter().enumerate() {
            let s: Vec<f64> = rows_of(b).map(slack).collect();
            let rf = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
            let rm = (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]).sqrt();
            let r = rf.max(rm);
            residual = residual.max(r);
            if r > self.opts.tolerance {
                unbalanced.push(Unbalanced {
                    index: i,
                    name: self.blocks[i].name.clone(),
                    residual: r,
                    direction: self.unbalance_direction(i, [s[3], s[4]]),
                });
            }
        }
        let v = GroupVerdict {
            status: sol.status,
            residual: Some(residual),
            unbalanced,
        };
        (v, 2)
    }

    /// The way an unbalanced block goes. The contact forces' moment about its centre
    /// of mass is minus the moment slack, and a moment M tips the block towards
    /// M x z. Without a clear moment, the offset of its centre of mass from the
    /// centroid of what it rests on.
    fn unbalance_direction(&self, i: usize, moment_slack_xy: [f64; 2]) -> Option<Direction> {
        let m = [-moment_slack_xy[0], -moment_slack_xy[1]];
        if m[0].hypot(m[1]) > self.opts.tolerance {
            return Some(Direction::of_vector(m[1], -m[0]));
        }
        let (mut ax, mut ay, mut a) = (0.0, 0.0, 0.0);
        for c in self.contacts.iter().filter(|c| c.upper == i) {
            let (cx, cy) = centroid(&c.polygon);
            ax += cx * c.area_mm2;
            ay += cy * c.area_mm2;
            a += c.area_mm2;
        }
        if a <= 0.0 {
            return None;
        }
        let b = &self.blocks[i];
        let (dx, dy) = (b.position.x - ax / a, b.position.y - ay / a);
        (dx.hypot(dy) > 1e-6).then(|| Direction::of_vector(dx, dy))
    }

    /// Margins of the blocks `which` of a group that is in equilibrium (design
    /// indices, members of `group`), and the number of programs solved.
    fn margins_for(&self, group: &[usize], which: &[usize]) -> (Vec<BlockMargin>, usize) {
        let model = self.model(group);
        let o = self.opts;
        let dirs: Vec<Direction> = (0..o.directions)
            .map(|k| Direction::of_index(k, o.directions))
            .collect();
        // Two solvers per rayon job (Coulomb friction, unlimited friction), each set
        // up once and re-solved for every body and direction.
        let per: Vec<(BlockMargin, usize)> = which
            .par_iter()
            .map_init(
                || {
                    let mk = |f| MarginSolver::new(&model, f, o.max_load_factor, o.max_iter);
                    (mk(Friction::Coulomb), mk(Friction::Unlimited))
                },
                |(coulomb, unlimited), &i| {
                    let b = group.binary_search(&i).expect("a member of the group");
                    let mut worst = SolveStatus::Solved;
                    let mut lambda = |d: &Direction, f: Friction| {
                        let solver = match f {
                            Friction::Coulomb => &mut *coulomb,
                            Friction::Unlimited => &mut *unlimited,
                        };
                        let (v, status) = load_factor(solver, &model, o.max_load_factor, b, d);
                        if status != SolveStatus::Infeasible {
                            worst = worst_of(worst, status);
                        }
                        v
                    };
                    let by: Vec<Option<f64>> =
                        dirs.iter().map(|d| lambda(d, Friction::Coulomb)).collect();
                    let mut calls = dirs.len();
                    let failed = by.iter().any(|v| v.is_none());
                    // The least lambda; ties go to the first direction (from +x).
                    let best = by
                        .iter()
                        .enumerate()
                        .filter_map(|(k, v)| v.map(|v| (k, v)))
                        .fold(None, |acc: Option<(usize, f64)>, (k, v)| match acc {
                            Some((_, a)) if a <= v + 1e-9 => acc,
                            _ => Some((k, v)),
                        });
                    let (margin, weak, mode) = match best {
                        Some((k, v)) if !failed => {
                            let mode = if v >= o.max_load_factor * (1.0 - 1e-6) {
                                LimitMode::Holds
                            } else {
                                // Tipping or sliding: with unlimited friction, does the
                                // weak direction carry clearly more?
                                calls += 1;
                                match lambda(&dirs[k], Friction::Unlimited) {
                                    Some(t) if t > v + (1e-3 * v).max(1e-4) => LimitMode::Sliding,
                                    Some(_) => LimitMode::Tipping,
                                    None => LimitMode::Unknown,
                                }
                            };
                            (Some(v), Some(dirs[k].clone()), mode)
                        }
                        _ => (None, None, LimitMode::Unknown),
                    };
                    let m = BlockMargin {
                        index: i,
                        name: self.blocks[i].name.clone(),
                        margin,
                        tilt_deg: margin.map(|v| v.atan().to_degrees()),
                        weak_direction: weak,
                        mode,
                        by_direction: by,
                        solver_status: worst,
                    };
                    (m, calls)
                },
            )
            .collect();
        let calls = per.iter().map(|p| p.1).sum();
        (per.into_iter().map(|p| p.0).collect(), calls)
    }

    /// Whether block `index` (a member of `group`, in equilibrium) has a margin of
    /// at least `at_least`: the answer of [`Setup::margins_for`]'s margin, without
    /// the limit mode (no unlimited-friction program) and stopped at the first
    /// direction that carries clearly less. The direction the block leans towards
    /// over its supports goes first (usually its weakest), the others in order.
    fn margin_reaches(&self, group: &[usize], index: usize, at_least: f64) -> bool {
        let model = self.model(group);
        let o = self.opts;
        let b = group.binary_search(&index).expect("a member of the group");
        let mut coulomb =
            MarginSolver::new(&model, Friction::Coulomb, o.max_load_factor, o.max_iter);
        let first = self.lean_direction(index);
        let order = first
            .into_iter()
            .chain((0..o.directions).filter(|&k| Some(k) != first));
        let mut by = vec![0.0; o.directions as usize];
        for k in order {
            let d = Direction::of_index(k, o.directions);
            let Some(v) = load_factor(&mut coulomb, &model, o.max_load_factor, b, &d).0 else {
                // A failed direction leaves the margin unknown.
                return false;
            };
            // `margins_for` takes the least lambda with ties (1e-9) to the first
            // direction: never more than 1e-9 above the least, so this settles it.
            if v < at_least - 1e-9 {
                return false;
            }
            by[k as usize] = v;
        }
        // Every direction solved: the least exactly as `margins_for` folds it.
        let least = by
            .iter()
            .skip(1)
            .fold(by[0], |a, &v| if a <= v + 1e-9 { a } else { v });
        least >= at_least
    }

    /// The margin direction nearest to the way block `i`'s centre of mass lies off
    /// the centre of its supports (contact polygons weighted by area); `None` when
    /// it is centred.
    fn lean_direction(&self, i: usize) -> Option<u32> {
        let (mut a, mut x, mut y) = (0.0, 0.0, 0.0);
        for c in self.contacts.iter().filter(|c| c.upper == i) {
            let (cx, cy) = centroid(&c.polygon);
            a += c.area_mm2;
            x += c.area_mm2 * cx;
            y += c.area_mm2 * cy;
        }
        let com = self.bodies[i].com;
        let (dx, dy) = (com[0] - x / a, com[1] - y / a);
        if !(a > 0.0 && dx.hypot(dy) > 1e-6) {
            return None;
        }
        let n = self.opts.directions;
        let step = std::f64::consts::TAU / n as f64;
        Some((dy.atan2(dx) / step).round().rem_euclid(n as f64) as u32 % n)
    }

    /// Margins of a group that is not in equilibrium: zero for its unbalanced
    /// blocks, none for the others.
    fn unbalanced_margins(&self, group: &[usize], v: &GroupVerdict) -> Vec<BlockMargin> {
        group
            .iter()
            .map(|&i| {
                let u = v.unbalanced.iter().find(|u| u.index == i);
                BlockMargin {
                    index: i,
                    name: self.blocks[i].name.clone(),
                    margin: u.map(|_| 0.0),
                    tilt_deg: u.map(|_| 0.0),
                    weak_direction: u.and_then(|u| u.direction.clone()),
                    mode: if u.is_some() {
                        LimitMode::Unbalanced
                    } else {
                        LimitMode::GroupUnbalanced
                    },
                    by_direction: Vec::new(),
                    solver_status: v.status,
                }
            })
            .collect()
    }

    /// Margins of a group whose verdict failed: unknown.
    fn unknown_margins(&self, group: &[usize], status: SolveStatus) -> Vec<BlockMargin> {
        group
            .iter()
            .map(|&i| BlockMargin {
                index: i,
                name: self.blocks[i].name.clone(),
                margin: None,
                tilt_deg: None,
                weak_direction: None,
                mode: LimitMode::Unknown,
                by_direction: Vec::new(),
                solver_status: status,
            })
            .collect()
    }
}

/// lambda of a margin program along `d` for body `b` (local index), clamped to
/// `cap`, and the solver's status: "infeasible" is an answer here (not even zero
/// load is carried: lambda 0); `None` when the solver failed.
fn load_factor(
    solver: &mut Result<MarginSolver, Solved>,
    model: &Model,
    cap: f64,
    b: usize,
    d: &Direction,
) -> (Option<f64>, SolveStatus) {
    let load = Load { body: b, dir: d.xy };
    let s = match solver.as_mut() {
        Ok(solver) => solver.solve(load),
        Err(failed) => Solved {
            status: failed.status,
            x: Vec::new(),
        },
    };
    let v = match s.status {
        st if st.ok() => Some(s.x[model.n_force()].clamp(0.0, cap)),
        SolveStatus::Infeasible => Some(0.0),
        _ => None,
    };
    (v, s.status)
}

/// Orders statuses from good to bad and returns the worse.
fn worst_of(a: SolveStatus, b: SolveStatus) -> SolveStatus {
    let rank = |s: SolveStatus| match s {
        SolveStatus::Solved => 0,
        SolveStatus::AlmostSolved => 1,
        SolveStatus::Infeasible => 2,
        SolveStatus::MaxIterations => 3,
        SolveStatus::InsufficientProgress => 4,
        SolveStatus::NumericalError => 5,
        SolveStatus::Other => 6,
        SolveStatus::SetupError => 7,
    };
    if rank(b) > rank(a) { b } else { a }
}

fn centroid(p: &[[f64; 2]]) -> (f64, f64) {
    let n = p.len().max(1) as f64;
    (
        p.iter().map(|v| v[0]).sum::<f64>() / n,
        p.iter().map(|v| v[1]).sum::<f64>() / n,
    )
}

fn validate_blocks(blocks: &[Block]) -> Result<(), EquilibriumError> {
    let p = blox_core::design::number_problems(blocks);
    if p.is_empty() {
        Ok(())
    } else {
        Err(EquilibriumError { problems: p })
    }
}

fn validate_physics(physics: &PhysicsParams, blocks: &[Block]) -> Result<(), EquilibriumError> {
    let mut p = Vec::new();
    if !(physics.gravity.is_finite() && physics.gravity != 0.0) {
        p.push(format!(
            "gravity must be finite and non-zero, got {}",
            physics.gravity
        ));
    }
    if !(physics.ground_friction.is_finite() && physics.ground_friction >= 0.0) {
        p.push(format!(
            "ground friction must be a finite number >= 0, got {}",
            physics.ground_friction
        ));
    }
    for (i, b) in blocks.iter().enumerate() {
        let m = physics.material_of(b);
        if !(m.density.is_finite()
            && m.density > 0.0
            && m.friction.is_finite()
            && m.friction >= 0.0)
        {
            p.push(format!(
                "block {i} ({:?}): density must be > 0 and friction >= 0 (finite), got {} and {}",
                b.name, m.density, m.friction
            ));
        }
    }
    if p.is_empty() {
        Ok(())
    } else {
        Err(EquilibriumError { problems: p })
    }
}

/// Groups of `0..n` connected through block-on-block contacts, each sorted.
/// Each block's one supporting contact, in the group's order, when every block of
/// the group rests on exactly one (ground or block): a statically determinate stack.
fn support_tree<'c>(group: &[usize], cs: &[&'c Contact]) -> Option<Vec<&'c Contact>> {
    group
        .iter()
        .map(|&i| {
            let mut under = cs.iter().filter(|c| c.upper == i);
            match (under.next(), under.next()) {
                (Some(c), None) => Some(*c),
                _ => None,
            }
        })
        .collect()
}

/// How far `p` lies outside the convex counter-clockwise polygon, past its nearest
/// edge line (mm; 0 inside); `None` for a degenerate polygon (a segment or a point).
fn outside_distance(poly: &[[f64; 2]], p: [f64; 2]) -> Option<f64> {
    if poly.len() < 3 || crate::contact::polygon_area(poly) < 1e-6 {
        return None;
    }
    let mut out = 0.0f64;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let l = (b[0] - a[0]).hypot(b[1] - a[1]);
        if l < 1e-9 {
            continue;
        }
        // Outward normal of a counter-clockwise edge: (dy, -dx) / l.
        let d = ((b[1] - a[1]) * (p[0] - a[0]) - (b[0] - a[0]) * (p[1] - a[1])) / l;
        out = out.max(d);
    }
    Some(out)
}

/// Whether `p` lies inside the convex counter-clockwise polygon (a degenerate one,
/// a segment or a point, holds nothing for sure: false).
fn inside_convex(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    if poly.len() < 3 || crate::contact::polygon_area(poly) < 1e-6 {
        return false;
    }
    (0..poly.len()).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
    })
}

fn groups(n: usize, contacts: &[Contact]) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for c in contacts {
        if let Support::Block(j) = c.lower
            && c.upper < n
            && j < n
        {
            let (a, b) = (find(&mut parent, c.upper), find(&mut parent, j));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut by_root: Vec<Vec<usize>> = vec![Vec::new(); n];
    for i in 0..n {
        let r = find(&mut parent, i);
        by_root[r].push(i);
    }
    by_root.into_iter().filter(|g| !g.is_empty()).collect()
}

fn setup<'a>(
    blocks: &'a [Block],
    physics: &PhysicsParams,
    opts: &'a EquilibriumOptions,
) -> Result<Setup<'a>, EquilibriumError> {
    opts.validate()?;
    validate_blocks(blocks)?;
    validate_physics(physics, blocks)?;
    let contacts = contacts(
        blocks,
        physics,
        opts.arc_vertices as usize,
        opts.contact_tolerance_mm,
    );
    let bodies = blocks
        .iter()
        .enumerate()
        .map(|(i, b)| Body::of(i, b, physics.material_of(b).density, physics.gravity))
        .collect();
    Ok(Setup {
        blocks,
        contacts,
        bodies,
        opts,
    })
}

/// Checks every prefix of a dropped design (blocks in drop order, `position.z` set
/// by [`blox_sim::drop_blocks`]) for static equilibrium, with margins as
/// `opts.margins` asks.
pub fn check_equilibrium(
    blocks: &[Block],
    physics: &PhysicsParams,
    opts: &EquilibriumOptions,
) -> Result<EquilibriumReport, EquilibriumError> {
    let sizes: Vec<usize> = (1..=blocks.len()).collect();
    analyse(blocks, physics, opts, &sizes)
}

/// [`check_equilibrium`] of the whole set of blocks only (one prefix, all of them):
/// e.g. one sampled configuration of Phase II. `prefixes` has that one entry,
/// `first_unstable` is the last block when it is unstable, and no construction
/// margins are computed.
pub fn check_whole(
    blocks: &[Block],
    physics: &PhysicsParams,
    opts: &EquilibriumOptions,
) -> Result<EquilibriumReport, EquilibriumError> {
    let opts = EquilibriumOptions {
        margins: match opts.margins {
            MarginScope::AllPrefixes => MarginScope::Final,
            m => m,
        },
        ..opts.clone()
    };
    analyse(blocks, physics, &opts, &[blocks.len()])
}

/// The analysis of the prefixes of the given sizes (increasing).
fn analyse(
    blocks: &[Block],
    physics: &PhysicsParams,
    opts: &EquilibriumOptions,
    sizes: &[usize],
) -> Result<EquilibriumReport, EquilibriumError> {
    let s = setup(blocks, physics, opts)?;
    let n = blocks.len();
    // Distinct groups over the prefixes, and which groups make up each prefix.
    let mut ids: HashMap<Vec<usize>, usize> = HashMap::new();
    let mut distinct: Vec<Vec<usize>> = Vec::new();
    let mut prefix_groups: Vec<Vec<usize>> = Vec::with_capacity(sizes.len());
    for &k in sizes {
        let gs = groups(k, &s.contacts);
        let mut here = Vec::with_capacity(gs.len());
        for g in gs {
            let id = *ids.entry(g.clone()).or_insert_with(|| {
                distinct.push(g);
                distinct.len() - 1
            });
            here.push(id);
        }
        prefix_groups.push(here);
    }
    let verdicts: Vec<(GroupVerdict, usize)> = distinct.par_iter().map(|g| s.verdict(g)).collect();
    let mut programs: usize = verdicts.iter().map(|v| v.1).sum();
    let tilts: Vec<Option<bool>> = distinct
        .par_iter()
        .zip(&verdicts)
        .map(|(g, (v, _))| match (opts.tilt_check, v.residual) {
            (Some(t), Some(r)) if r <= opts.tolerance => Some(s.tilt_holds(g, t, true)),
            _ => None,
        })
        .collect();
    // Which groups need margins.
    let wanted: Vec<bool> = match opts.margins {
        MarginScope::None => vec![false; distinct.len()],
        MarginScope::AllPrefixes => vec![true; distinct.len()],
        MarginScope::Final => {
            let mut w = vec![false; distinct.len()];
            if let Some(last) = prefix_groups.last() {
                for &g in last {
                    w[g] = true;
                }
            }
            w
        }
    };
    let margins: Vec<Option<Vec<BlockMargin>>> = distinct
        .par_iter()
        .enumerate()
        .map(|(g, members)| {
            if !wanted[g] {
                return (None, 0);
            }
            let v = &verdicts[g].0;
            match v.residual {
                None => (Some(s.unknown_margins(members, v.status)), 0),
                Some(r) if r > opts.tolerance => (Some(s.unbalanced_margins(members, v)), 0),
                Some(_) => {
                    let (m, calls) = s.margins_for(members, members);
                    (Some(m), calls)
                }
            }
        })
        .collect::<Vec<_>>()
        .into_iter()
        .map(|(m, calls)| {
            programs += calls;
            m
        })
        .collect();

    let mut prefixes = Vec::with_capacity(n);
    for (&size, here) in sizes.iter().zip(&prefix_groups) {
        let mut status = SolveStatus::Solved;
        let (mut residual, mut failed, mut unstable) = (0.0f64, false, false);
        let mut unbalanced = Vec::new();
        for &g in here {
            let v = &verdicts[g].0;
            status = worst_of(status, v.status);
            match v.residual {
                None => failed = true,
                Some(r) => {
                    residual = residual.max(r);
                    if r > opts.tolerance {
                        unstable = true;
                        unbalanced.extend(v.unbalanced.iter().cloned());
                    }
                }
            }
        }
        unbalanced.sort_by_key(|u| u.index);
        let verdict = if unstable {
            Verdict::Unstable
        } else if failed {
            Verdict::SolverFailed
        } else {
            Verdict::Stable
        };
        let prefix_margins: Option<Vec<BlockMargin>> = if here.iter().all(|&g| margins[g].is_some())
        {
            let mut all: Vec<BlockMargin> = here
                .iter()
                .flat_map(|&g| margins[g].clone().unwrap_or_default())
                .collect();
            all.sort_by_key(|m| m.index);
            Some(all)
        } else {
            None
        };
        let weakest = prefix_margins.as_ref().and_then(|ms| {
            ms.iter()
                .filter_map(|m| m.margin.map(|v| (m.index, v)))
                .fold(None, |acc: Option<(usize, f64)>, (i, v)| match acc {
                    Some((_, a)) if a <= v => acc,
                    _ => Some((i, v)),
                })
        });
        prefixes.push(PrefixEquilibrium {
            n: size,
            verdict,
            feasible: match verdict {
                Verdict::Stable => Some(true),
                Verdict::Unstable => Some(false),
                Verdict::SolverFailed => None,
            },
            residual: (!failed || unstable).then_some(residual),
            solver_status: status,
            groups: here.len(),
            unbalanced,
            margins: prefix_margins,
            min_margin: weakest.map(|w| w.1),
            weakest_block: weakest.map(|w| w.0),
            tilt_holds: if verdict == Verdict::Stable {
                here.iter()
                    .map(|&g| tilts[g])
                    .try_fold(true, |all, h| h.map(|h| all && h))
            } else {
                None
            },
        });
    }
    let first_unstable = prefixes
        .iter()
        .find(|p| p.verdict == Verdict::Unstable)
        .map(|p| p.n - 1);
    let solver_failures = prefixes
        .iter()
        .filter(|p| p.verdict == Verdict::SolverFailed)
        .count();
    let stable = if first_unstable.is_some() {
        Some(false)
    } else if solver_failures > 0 {
        None
    } else {
        Some(true)
    };
    let blocks_summary = (0..n)
        .map(|i| {
            let final_margin = prefixes
                .last()
                .and_then(|p| p.margins.as_ref())
                .and_then(|ms| ms.iter().find(|m| m.index == i).cloned());
            let (mut cons, mut at): (Option<BlockMargin>, Option<usize>) = (None, None);
            if opts.margins == MarginScope::AllPrefixes {
                for p in prefixes.iter().filter(|p| p.n > i) {
                    let Some(m) = p
                        .margins
                        .as_ref()
                        .and_then(|ms| ms.iter().find(|m| m.index == i))
                    else {
                        continue;
                    };
                    let better = match (&cons, m.margin) {
                        (None, _) => true,
                        (Some(c), Some(v)) => c.margin.is_none_or(|cv| v < cv),
                        (Some(_), None) => false,
                    };
                    if better {
                        cons = Some(m.clone());
                        at = Some(p.n);
                    }
                }
            }
            BlockSummary {
                index: i,
                name: blocks[i].name.clone(),
                final_margin,
                construction_margin: cons,
                construction_prefix: at,
            }
        })
        .collect();
    let contacts = s
        .contacts
        .iter()
        .map(|c| ContactSummary {
            upper: c.upper,
            lower: c.lower,
            z_mm: c.z_mm,
            area_mm2: c.area_mm2,
            vertices: c.polygon.len(),
            mu: c.mu,
        })
        .collect();
    Ok(EquilibriumReport {
        stable,
        first_unstable,
        solver_failures,
        prefixes,
        blocks: blocks_summary,
        contacts,
        programs,
        options: opts.clone(),
    })
}

/// The hybrid verdict on all of `blocks` (dropped) without an optimiser, where it
/// is clear: `Some(true)` when every group is in equilibrium (a lone block on the
/// ground, a determinate stack, or accepted by the elastic springs) and stays so
/// with the ground tilted by atan(`tilt`) in every direction; `Some(false)` when a
/// determinate stack is out of balance by a residual of at least `residual`;
/// `None` otherwise (ask [`check_whole`] or a simulation). The cheap test of
/// Phase II's hybrid probes, where a program per sample costs more than the
/// sample's early-exit simulation.
pub fn optimiser_free_verdict(
    blocks: &[Block],
    physics: &PhysicsParams,
    tilt: f64,
    residual: f64,
) -> Option<bool> {
    let opts = EquilibriumOptions::default();
    let s = setup(blocks, physics, &opts).ok()?;
    let mut all_stable = true;
    for g in groups(blocks.len(), &s.contacts) {
        let balanced = if s.trivially_balanced(&g) {
            true
        } else if let Some(v) = s.tree_verdict(&g) {
            let r = v.residual.unwrap_or(0.0);
            if r >= residual {
                return Some(false);
            }
            r <= opts.tolerance
        } else {
            s.model(&g)
                .elastic_certificate()
                .is_some_and(|r| r <= opts.tolerance)
        };
        all_stable &= balanced && s.tilt_holds(&g, tilt, false);
    }
    all_stable.then_some(true)
}

/// The contact model of `blocks` and the group (connected blocks) of block `index`.
fn block_group<'a>(
    blocks: &'a [Block],
    index: usize,
    physics: &PhysicsParams,
    opts: &'a EquilibriumOptions,
) -> Result<(Setup<'a>, Vec<usize>), EquilibriumError> {
    if index >= blocks.len() {
        return Err(EquilibriumError {
            problems: vec![format!(
                "block index {index} is past the end ({} blocks)",
                blocks.len()
            )],
        });
    }
    let s = setup(blocks, physics, opts)?;
    let group = groups(blocks.len(), &s.contacts)
        .into_iter()
        .find(|g| g.contains(&index))
        .expect("every block is in a group");
    Ok((s, group))
}

/// The margin of block `index` where it stands in `blocks` (all of them present,
/// dropped): e.g. a sampled position of Phase II, with `blocks` = its prefix.
/// Only the blocks connected to it are part of the program.
pub fn block_margin(
    blocks: &[Block],
    index: usize,
    physics: &PhysicsParams,
    opts: &EquilibriumOptions,
) -> Result<BlockMargin, EquilibriumError> {
    let (s, group) = block_group(blocks, index, physics, opts)?;
    let (v, _) = s.verdict(&group);
    let ms = match v.residual {
        None => s.unknown_margins(&group, v.status),
        Some(r) if r > opts.tolerance => s.unbalanced_margins(&group, &v),
        Some(_) => {
            // Only this block's margin is wanted: a one-member view of the group.
            return Ok(margin_of_one(&s, &group, index));
        }
    };
    Ok(ms
        .into_iter()
        .find(|m| m.index == index)
        .expect("the block is in its group"))
}

/// Whether [`block_margin`]'s `margin` is at least `at_least` (> 0): the same
/// answer (false when the margin is unknown or the block is not in equilibrium),
/// with the search stopped at the first direction that settles it. Phase II's
/// "margin >= 0.2" test of every good sample.
pub fn block_margin_reaches(
    blocks: &[Block],
    index: usize,
    physics: &PhysicsParams,
    opts: &EquilibriumOptions,
    at_least: f64,
) -> Result<bool, EquilibriumError> {
    let (s, group) = block_group(blocks, index, physics, opts)?;
    let (v, _) = s.verdict(&group);
    Ok(match v.residual {
        // Unknown, or not in equilibrium: margin none, or zero.
        None => false,
        Some(r) if r > opts.tolerance => {
            at_least <= 0.0 && v.unbalanced.iter().any(|u| u.index == index)
        }
        Some(_) => s.margin_reaches(&group, index, at_least),
    })
}

fn margin_of_one(s: &Setup<'_>, group: &[usize], index: usize) -> BlockMargin {
    // Reuse the group routine on the whole group but keep one block: simple, and the
    // group of a sampled block is small.
    let (ms, _) = s.margins_for(group, &[index]);
    ms.into_iter().next().expect("one margin")
}

#[cfg(test)]
mod tests {
    use super::*;
    use blox_core::Design;

    /// The determinate-stack shortcut of the tilt test answers as the sheared
    /// programs do, on every group of every fixture prefix, at tilts across the band.
    #[test]
    fn tree_tilt_test_equals_the_sheared_program() {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures");
        let physics = PhysicsParams::default();
        let opts = EquilibriumOptions::default();
        let mut compared = 0;
        for set in ["stability", "handmade"] {
            for e in std::fs::read_dir(root.join(set)).unwrap() {
                let path = e.unwrap().path();
                if path.file_name().unwrap() == "labels.json" {
                    continue;
                }
                let mut d = Design::from_file(&path).unwrap();
                blox_sim::drop_design(&mut d);
                let s = setup(&d.blocks, &physics, &opts).unwrap();
                for g in groups(d.blocks.len(), &s.contacts) {
                    let cs: Vec<&Contact> =
                        s.contacts.iter().filter(|c| g.contains(&c.upper)).collect();
                    let Some(tree) = support_tree(&g, &cs) else {
                        continue;
                    };
                    for t in [0.0, 0.02, 0.1, 0.2] {
                        for k in 0..8 {
                            let dir = Direction::of_index(k, 8).xy;
                            let shift = |z: f64| [t * z * dir[0], t * z * dir[1]];
                            assert_eq!(
                                s.tree_holds(&g, &tree, shift),
                                s.sheared_program_holds(&g, &cs, t, dir, true),
                                "{} group {g:?} tilt {t} direction {k}",
                                path.display()
                            );
                            compared += 1;
                        }
                    }
                }
            }
        }
        assert!(compared > 1000, "{compared}");
    }
}
