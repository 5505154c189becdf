//! The equilibrium program of one connected group of blocks, built for Clarabel.
//!
//! Unknowns: a contact force (t_x, t_y, n) at every vertex of every contact polygon,
//! acting on the upper block (and its opposite on the lower one): compression only
//! (n >= 0) and Coulomb friction, as an inscribed pyramid (linearised cone) or the
//! exact second-order cone. Equations: force and moment balance of every block about
//! its centre of mass, under gravity and an optional horizontal load.
//!
//! Scaling (for conditioning, and so that residuals read the same for a 5 g disc and
//! a 300 g plate): forces are in units of the group's mean block weight; a block's
//! force equations are divided by its own weight and its moment equations by its
//! weight times its size (half of its largest dimension), so every equation and
//! every slack is dimensionless: "a fraction of this block's weight".

use crate::contact::{Contact, Support};
use blox_core::{Block, Dimensions};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    SupportedConeT::{NonnegativeConeT, SecondOrderConeT, ZeroConeT},
};
use serde::{Deserialize, Serialize};

/// How Coulomb friction is imposed at a contact vertex.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum FrictionModel {
    /// A pyramid of `facets` planes inscribed in the cone |t| <= mu n (linear; the
    /// classic masonry formulation). Its edges point along the margin directions
    /// (+x first), so sliding along them is resisted by exactly mu n; between
    /// edges by at least mu n cos(pi / facets).
    Pyramid { facets: u32 },
    /// The exact cone |t| <= mu n, as a second-order cone.
    Cone,
}

/// What the solver said, in plain words (Clarabel's status).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SolveStatus {
    Solved,
    /// Solved to reduced accuracy: accepted.
    AlmostSolved,
    /// The program was reported infeasible. The verdict program has slack variables
    /// and is always feasible, so there this is a solver failure; for a margin it
    /// means that even zero load cannot be carried.
    Infeasible,
    MaxIterations,
    NumericalError,
    InsufficientProgress,
    /// Clarabel refused the data (should not happen: a bug or non-finite input).
    SetupError,
    Other,
}

impl SolveStatus {
    pub fn ok(self) -> bool {
        matches!(self, SolveStatus::Solved | SolveStatus::AlmostSolved)
    }
    fn of(s: SolverStatus) -> SolveStatus {
        match s {
            SolverStatus::Solved => SolveStatus::Solved,
            SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                SolveStatus::Infeasible
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => SolveStatus::MaxIterations,
            SolverStatus::NumericalError => SolveStatus::NumericalError,
            SolverStatus::InsufficientProgress => SolveStatus::InsufficientProgress,
            _ => SolveStatus::Other,
        }
    }
}

/// A block of the group: centre of mass (mm), weight (N), size (mm).
#[derive(Clone, Debug)]
pub(crate) struct Body {
    pub index: usize,
    pub com: [f64; 3],
    pub weight: f64,
    pub size: f64,
}

impl Body {
    pub fn of(index: usize, b: &Block, density: f64, gravity: f64) -> Body {
        let (hx, hy) = b.dimensions.half_footprint();
        let h = b.dimensions.height();
        let volume_m3 = match b.dimensions {
            Dimensions::Cuboid { x, y, z } => x * y * z,
            Dimensions::Cylinder { radius, height } => {
                std::f64::consts::PI * radius * radius * height
            }
        } * 1e-9;
        Body {
            index,
            com: [b.position.x, b.position.y, b.z()],
            weight: density * volume_m3 * gravity.abs(),
            size: hx.max(hy).max(h / 2.0),
        }
    }
}

/// One force point: a vertex of a contact polygon.
#[derive(Clone, Debug)]
struct Vertex {
    p: [f64; 3],
    upper: usize,
    /// Local index of the lower body; `None`: the ground.
    lower: Option<usize>,
    mu: f64,
    /// Spring stiffness for [`Model::elastic_certificate`]: the contact's area per
    /// vertex (relative units).
    k: f64,
}

/// A whole contact polygon for the fast verdict: its normal pressure as a
/// resultant N at a centre of pressure that must lie inside the polygon.
#[derive(Clone, Debug)]
struct Patch {
    upper: usize,
    lower: Option<usize>,
    /// Centroid of the polygon's vertices (mm) and its radius about it (mm).
    c0: [f64; 2],
    radius: f64,
    /// Half-planes u . (cop - c0) <= h (h in units of `radius`) whose intersection
    /// is the polygon (a segment or a point when the polygon is degenerate).
    sides: Vec<([f64; 2], f64)>,
}

impl Patch {
    fn new(poly: &[[f64; 2]], upper: usize, lower: Option<usize>) -> Patch {
        let n = poly.len().max(1) as f64;
        let c0 = [
            poly.iter().map(|v| v[0]).sum::<f64>() / n,
            poly.iter().map(|v| v[1]).sum::<f64>() / n,
        ];
        let radius = poly
            .iter()
            .map(|v| (v[0] - c0[0]).hypot(v[1] - c0[1]))
            .fold(1e-3, f64::max);
        let mut sides = Vec::new();
        if poly.len() >= 3 {
            // Counter-clockwise: the outward normal of edge a-b is (dy, -dx).
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let l = dx.hypot(dy);
                if l < 1e-9 {
                    continue;
                }
                let u = [dy / l, -dx / l];
                let h = (u[0] * (a[0] - c0[0]) + u[1] * (a[1] - c0[1])) / radius;
                sides.push((u, h.max(0.0)));
            }
        } else {
            // A segment (or a point): no offset across it, its half-length along it.
            let (u, half) = if poly.len() == 2 {
                let (dx, dy) = (poly[1][0] - poly[0][0], poly[1][1] - poly[0][1]);
                let l = dx.hypot(dy).max(1e-12);
                ([dx / l, dy / l], l / 2.0 / radius)
            } else {
                ([1.0, 0.0], 0.0)
            };
            let w = [-u[1], u[0]];
            sides.extend([
                (u, half),
                ([-u[0], -u[1]], half),
                (w, 0.0),
                ([-w[0], -w[1]], 0.0),
            ]);
        }
        Patch {
            upper,
            lower,
            c0,
            radius,
            sides,
        }
    }
}

/// The group's equilibrium data, ready to be posed as different programs.
pub(crate) struct Model {
    pub bodies: Vec<Body>,
    vertices: Vec<Vertex>,
    patches: Vec<Patch>,
    /// Force unit: the group's mean block weight (N).
    f0: f64,
    /// Sparse entries (row, column, value) of the equilibrium rows in the force
    /// columns (3 per vertex).
    eq: Vec<(usize, usize, f64)>,
    /// The same for normal forces alone (one column per vertex) in the vertical force
    /// and the two tilting moment rows of each body (3 rows per body).
    eq_normal: Vec<(usize, usize, f64)>,
    /// Right-hand side of the equilibrium rows under gravity alone.
    gravity_rhs: Vec<f64>,
    friction: FrictionModel,
}

/// Friction at the vertices, or none (tangential forces free: a test of tipping alone).
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Friction {
    Coulomb,
    Unlimited,
}

/// A horizontal load on one body: `factor` times its weight along the unit `dir`.
#[derive(Clone, Copy)]
pub(crate) struct Load {
    pub body: usize,
    pub dir: [f64; 2],
}

/// The outcome of one program.
pub(crate) struct Solved {
    pub status: SolveStatus,
    pub x: Vec<f64>,
}

pub(crate) fn rows_of(body: usize) -> std::ops::Range<usize> {
    6 * body..6 * body + 6
}

impl Model {
    /// `bodies` and the contacts whose blocks are all among them (design indices).
    pub fn new(bodies: Vec<Body>, contacts: &[&Contact], friction: FrictionModel) -> Model {
        let local = |i: usize| bodies.iter().position(|b| b.index == i);
        let mut vertices = Vec::new();
        let mut patches = Vec::new();
        for c in contacts {
            let Some(u) = local(c.upper) else { continue };
            let l = match c.lower {
                Support::Ground => None,
                Support::Block(j) => match local(j) {
                    Some(l) => Some(l),
                    None => continue,
                },
            };
            patches.push(Patch::new(&c.polygon, u, l));
            let k = c.area_mm2.max(1e-6) / c.polygon.len().max(1) as f64 / 625.0;
            for v in &c.polygon {
                vertices.push(Vertex {
                    p: [v[0], v[1], c.z_mm],
                    upper: u,
                    lower: l,
                    mu: c.mu,
                    k,
                });
            }
        }
        let f0 = bodies.iter().map(|b| b.weight).sum::<f64>() / bodies.len().max(1) as f64;
        let mut eq = Vec::with_capacity(vertices.len() * 18);
        let mut eq_normal = Vec::with_capacity(vertices.len() * 6);
        for (k, v) in vertices.iter().enumerate() {
            let mut add = |b: usize, sign: f64| {
                let body = &bodies[b];
                let (fs, ms) = (
                    sign * f0 / body.weight,
                    sign * f0 / (body.weight * body.size),
                );
                let r = [
                    v.p[0] - body.com[0],
                    v.p[1] - body.com[1],
                    v.p[2] - body.com[2],
                ];
                let row = 6 * b;
                let (tx, ty, n) = (3 * k, 3 * k + 1, 3 * k + 2);
                eq.push((row, tx, fs));
                eq.push((row + 1, ty, fs));
                eq.push((row + 2, n, fs));
                // r x (tx, ty, n) = (ry n - rz ty, rz tx - rx n, rx ty - ry tx).
                eq.push((row + 3, n, ms * r[1]));
                eq.push((row + 3, ty, -ms * r[2]));
                eq.push((row + 4, tx, ms * r[2]));
                eq.push((row + 4, n, -ms * r[0]));
                eq.push((row + 5, ty, ms * r[0]));
                eq.push((row + 5, tx, -ms * r[1]));
                eq_normal.push((3 * b, k, fs));
                eq_normal.push((3 * b + 1, k, ms * r[1]));
                eq_normal.push((3 * b + 2, k, -ms * r[0]));
            };
            add(v.upper, 1.0);
            if let Some(l) = v.lower {
                add(l, -1.0);
            }
        }
        // Contact forces balance the weight: force z rows read "sum n / W = 1".
        let mut gravity_rhs = vec![0.0; 6 * bodies.len()];
        for b in 0..bodies.len() {
            gravity_rhs[6 * b + 2] = 1.0;
        }
        Model {
            bodies,
            vertices,
            patches,
            f0,
            eq,
            eq_normal,
            gravity_rhs,
            friction,
        }
    }

    pub fn n_force(&self) -> usize {
        3 * self.vertices.len()
    }

    /// Appends the friction (and compression) rows of every vertex to `a`, `b` and
    /// `cones`, starting at row `row`; returns the next free row.
    fn friction_rows(
        &self,
        friction: Friction,
        row: usize,
        a: &mut Vec<(usize, usize, f64)>,
        b: &mut Vec<f64>,
        cones: &mut Vec<SupportedConeT<f64>>,
    ) -> usize {
        let mut r = row;
        match (friction, self.friction) {
            (Friction::Unlimited, _) => {
                for k in 0..self.vertices.len() {
                    a.push((r, 3 * k + 2, -1.0));
                    b.push(0.0);
                    r += 1;
                }
                cones.push(NonnegativeConeT(self.vertices.len()));
            }
            (Friction::Coulomb, FrictionModel::Pyramid { facets }) => {
                let m = facets.max(3) as usize;
                // Edges along the angles 2 pi j / m: facet normals halfway between.
                let half = std::f64::consts::PI / m as f64;
                for (k, v) in self.vertices.iter().enumerate() {
                    a.push((r, 3 * k + 2, -1.0));
                    b.push(0.0);
                    r += 1;
                    for j in 0..m {
                        let t = 2.0 * half * j as f64 + half;
                        a.push((r, 3 * k, t.cos()));
                        a.push((r, 3 * k + 1, t.sin()));
                        a.push((r, 3 * k + 2, -v.mu * half.cos()));
                        b.push(0.0);
                        r += 1;
                    }
                }
                cones.push(NonnegativeConeT(r - row));
            }
            (Friction::Coulomb, FrictionModel::Cone) => {
                for (k, v) in self.vertices.iter().enumerate() {
                    // s = (mu n, tx, ty) in the second-order cone.
                    a.push((r, 3 * k + 2, -v.mu));
                    a.push((r + 1, 3 * k, -1.0));
                    a.push((r + 2, 3 * k + 1, -1.0));
                    b.extend([0.0, 0.0, 0.0]);
                    r += 3;
                    cones.push(SecondOrderConeT(3));
                }
            }
        }
        r
    }

    /// A certificate of equilibrium without an optimiser: the blocks on linear
    /// springs at the contact vertices (stiffness: the contact's area per vertex),
    /// each block free to sink and tilt (3 unknowns), solved as one small dense
    /// linear system (Cholesky). Its spring forces balance every block exactly; if
    /// none is a pull, they are a feasible point of the equilibrium program, and
    /// the prefix is in equilibrium. Returns the largest residual of the
    /// equilibrium equations with those forces when they are all compressive, and
    /// `None` when some spring pulls (a block near tipping), the system is
    /// singular (a block on an edge or on nothing), or the check fails: then the
    /// optimiser decides. Only ever used to accept, never to reject.
    pub fn elastic_certificate(&self) -> Option<f64> {
        let nb = self.bodies.len();
        let nd = 3 * nb;
        // Generalised displacement of body b: sink w, tilts scaled by its size, so
        // that the vertical motion of a point r from its centre of mass is
        // g . u with g = (1, r_y / size, -r_x / size).
        let g = |b: usize, p: [f64; 3]| {
            let body = &self.bodies[b];
            [
                1.0,
                (p[1] - body.com[1]) / body.size,
                -(p[0] - body.com[0]) / body.size,
            ]
        };
        let mut k = vec![0.0; nd * nd];
        let stiff: Vec<f64> = self.vertices.iter().map(|v| v.k).collect();
        for (v, &kv) in self.vertices.iter().zip(&stiff) {
            let gu = g(v.upper, v.p);
            for i in 0..3 {
                for j in 0..3 {
                    k[(3 * v.upper + i) * nd + 3 * v.upper + j] += kv * gu[i] * gu[j];
                }
            }
            if let Some(l) = v.lower {
                let gl = g(l, v.p);
                for i in 0..3 {
                    for j in 0..3 {
                        k[(3 * l + i) * nd + 3 * l + j] += kv * gl[i] * gl[j];
                        k[(3 * v.upper + i) * nd + 3 * l + j] -= kv * gu[i] * gl[j];
                        k[(3 * l + i) * nd + 3 * v.upper + j] -= kv * gl[i] * gu[j];
                    }
                }
            }
        }
        // Weights pull every body down.
        let mut rhs = vec![0.0; nd];
        for (b, body) in self.bodies.iter().enumerate() {
            rhs[3 * b] = -body.weight / self.f0;
        }
        let u = cholesky_solve(&mut k, nd, &mut rhs)?;
        // Compression of each spring: the lower point above the upper one.
        let mut f: Vec<f64> = self
            .vertices
            .iter()
            .zip(&stiff)
            .map(|(v, &kv)| {
                let gu = g(v.upper, v.p);
                let zu: f64 = (0..3).map(|i| gu[i] * u[3 * v.upper + i]).sum();
                let zl: f64 = v.lower.map_or(0.0, |l| {
                    let gl = g(l, v.p);
                    (0..3).map(|i| gl[i] * u[3 * l + i]).sum()
                });
                kv * (zl - zu)
            })
            .collect();
        let scale = f.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if !scale.is_finite() || f.iter().any(|&v| v < -1e-9 * scale) {
            return None;
        }
        for v in &mut f {
            *v = v.max(0.0);
        }
        // Check the forces against the equilibrium equations themselves.
        let mut r = vec![0.0; 3 * nb];
        for b in 0..nb {
            r[3 * b] = -1.0;
        }
        for &(row, col, v) in &self.eq_normal {
            r[row] += v * f[col];
        }
        let res = (0..nb)
            .map(|b| r[3 * b].abs().max(r[3 * b + 1].hypot(r[3 * b + 2])))
            .fold(0.0, f64::max);
        res.is_finite().then_some(res)
    }

    /// Fast verdict, a feasibility program without slack: every contact's normal
    /// pressure as a resultant N >= 0 with its centre of pressure inside the contact
    /// polygon (exactly the loads that non-negative vertex forces can make), friction
    /// left out: under gravity alone every contact plane is horizontal, so zero friction
    /// satisfies the horizontal and torsion equations, and a balance found here is
    /// one of the full program (a sufficient test). Three unknowns a contact
    /// instead of one a vertex. Returns the largest equation residual when solved,
    /// `None` otherwise (infeasible, or the solver failed: ask the full program).
    pub fn balance_fast(&self, max_iter: u32) -> Option<f64> {
        let np = self.patches.len();
        let nb = self.bodies.len();
        let ne = 3 * nb;
        let n = 3 * np;
        // Columns per patch: N, and its first moment about c0 in units of radius.
        let mut eq: Vec<(usize, usize, f64)> = Vec::with_capacity(12 * np);
        for (k, pt) in self.patches.iter().enumerate() {
            let mut add = |b: usize, sign: f64| {
                let body = &self.bodies[b];
                let fs = sign * self.f0 / body.weight;
                let ms = sign * self.f0 / (body.weight * body.size);
                let (rx, ry) = (pt.c0[0] - body.com[0], pt.c0[1] - body.com[1]);
                let (cn, cx, cy) = (3 * k, 3 * k + 1, 3 * k + 2);
                eq.push((3 * b, cn, fs));
                // Moment of N at (c0 + m / N) about the centre of mass.
                eq.push((3 * b + 1, cn, ms * ry));
                eq.push((3 * b + 1, cy, ms * pt.radius));
                eq.push((3 * b + 2, cn, -ms * rx));
                eq.push((3 * b + 2, cx, -ms * pt.radius));
            };
            add(pt.upper, 1.0);
            if let Some(l) = pt.lower {
                add(l, -1.0);
            }
        }
        let mut b = vec![0.0; ne];
        for body in 0..nb {
            b[3 * body] = 1.0;
        }
        let mut a = eq.clone();
        let mut row = ne;
        for (k, pt) in self.patches.iter().enumerate() {
            a.push((row, 3 * k, -1.0));
            row += 1;
            for &(u, h) in &pt.sides {
                a.push((row, 3 * k + 1, u[0]));
                a.push((row, 3 * k + 2, u[1]));
                a.push((row, 3 * k, -h));
                row += 1;
            }
        }
        b.resize(row, 0.0);
        let cones = [ZeroConeT(ne), NonnegativeConeT(row - ne)];
        let q = vec![0.0; n];
        let p = diagonal(n, n, 1e-6);
        let mut solver = setup(&p, &q, row, n, a, &b, &cones, max_iter, true, false, EXACT).ok()?;
        let sol = run(&mut solver);
        if !sol.status.ok() {
            return None;
        }
        let mut r = b[..ne].iter().map(|v| -v).collect::<Vec<f64>>();
        for &(row, col, v) in &eq {
            r[row] += v * sol.x[col];
        }
        Some(
            (0..nb)
                .map(|body| {
                    r[3 * body]
                        .abs()
                        .max(r[3 * body + 1].hypot(r[3 * body + 2]))
                })
                .fold(0.0, f64::max),
        )
    }

    /// Verdict program: minimise the L1 norm of slacks s = s+ - s- on the
    /// equilibrium equations (an exact penalty: zero whenever equilibrium is
    /// possible), plus a tiny quadratic term on the forces that makes them unique.
    /// Columns: forces, then s+ (6 per body), then s-.
    pub fn solve_verdict(&self, max_iter: u32) -> Solved {
        let nf = self.n_force();
        let ne = 6 * self.bodies.len();
        let n = nf + 2 * ne;
        let mut a = self.eq.clone();
        let mut b = self.gravity_rhs.clone();
        let mut cones = vec![ZeroConeT(ne)];
        for r in 0..ne {
            a.push((r, nf + r, 1.0));
            a.push((r, nf + ne + r, -1.0));
        }
        let mut row = ne;
        for c in 0..2 * ne {
            a.push((row, nf + c, -1.0));
            b.push(0.0);
            row += 1;
        }
        cones.push(NonnegativeConeT(2 * ne));
        let row = self.friction_rows(Friction::Coulomb, row, &mut a, &mut b, &mut cones);
        let mut q = vec![0.0; n];
        for v in q.iter_mut().skip(nf) {
            *v = 1.0;
        }
        let p = diagonal(n, nf, 1e-6);
        match setup(&p, &q, row, n, a, &b, &cones, max_iter, true, true, EXACT) {
            Ok(mut solver) => run(&mut solver),
            Err(failed) => failed,
        }
    }
}

/// The margin program of one group, set up once and re-solved for every loaded
/// body and direction: maximise lambda (at most `cap`) such that the group stays in
/// equilibrium with lambda times the loaded body's weight pushing it horizontally
/// along `dir` at its centre of mass. Columns: forces, lambda. The lambda column
/// has an entry in the two horizontal force rows of every body (zero except for the
/// loaded one), so a new load only rewrites those values: the solver keeps its
/// scaling, ordering and symbolic factorisation.
pub(crate) struct MarginSolver {
    solver: DefaultSolver<f64>,
    /// Index in A's non-zeros of the lambda column's first entry.
    lambda_nz: usize,
    bodies: usize,
    lambda_col: usize,
}

impl MarginSolver {
    pub fn new(
        model: &Model,
        friction: Friction,
        cap: f64,
        max_iter: u32,
    ) -> Result<MarginSolver, Solved> {
        let nf = model.n_force();
        let nb = model.bodies.len();
        let ne = 6 * nb;
        let n = nf + 1;
        let mut a = model.eq.clone();
        let mut b = model.gravity_rhs.clone();
        // A f + lambda d = gravity (the load moves to the left-hand side). Rows in
        // increasing order, so the column's non-zeros are body 0 x, body 0 y, ...
        for body in 0..nb {
            let v = if body == 0 { 1.0 } else { 0.0 };
            a.push((6 * body, nf, v));
            a.push((6 * body + 1, nf, 0.0));
        }
        let mut cones = vec![ZeroConeT(ne)];
        a.push((ne, nf, -1.0));
        a.push((ne + 1, nf, 1.0));
        b.extend([0.0, cap]);
        cones.push(NonnegativeConeT(2));
        let row = model.friction_rows(friction, ne + 2, &mut a, &mut b, &mut cones);
        let mut q = vec![0.0; n];
        q[nf] = -1.0;
        let p = diagonal(n, 0, 0.0);
        let solver = setup(
            &p,
            &q,
            row,
            n,
            a,
            &b,
            &cones,
            max_iter,
            false,
            true,
            MARGIN_TOLERANCE,
        )?;
        let lambda_nz = solver.data.A.colptr[nf];
        Ok(MarginSolver {
            solver,
            lambda_nz,
            bodies: nb,
            lambda_col: nf,
        })
    }

    /// lambda for a load on body `body` (local index) along the unit `dir`: the
    /// solution's last entry.
    pub fn solve(&mut self, load: Load) -> Solved {
        let idx: Vec<usize> = (0..2 * self.bodies).map(|k| self.lambda_nz + k).collect();
        let mut val = vec![0.0; 2 * self.bodies];
        val[2 * load.body] = load.dir[0];
        val[2 * load.body + 1] = load.dir[1];
        if self.solver.update_A(&(idx, val)).is_err() {
            return Solved {
                status: SolveStatus::SetupError,
                x: vec![0.0; self.lambda_col + 1],
            };
        }
        run(&mut self.solver)
    }
}

/// Solves K x = rhs for a symmetric positive definite K (row-major, n x n; both
/// overwritten) by Cholesky; `None` when K is not clearly positive definite.
fn cholesky_solve(k: &mut [f64], n: usize, rhs: &mut [f64]) -> Option<Vec<f64>> {
    let dmax = (0..n).map(|i| k[i * n + i]).fold(0.0f64, f64::max);
    if !(dmax > 0.0 && dmax.is_finite()) {
        return None;
    }
    for j in 0..n {
        let mut d = k[j * n + j];
        for p in 0..j {
            d -= k[j * n + p] * k[j * n + p];
        }
        // A pivot this small: a free or edge-supported block (singular).
        if d <= 1e-10 * dmax {
            return None;
        }
        let d = d.sqrt();
        k[j * n + j] = d;
        for i in j + 1..n {
            let mut v = k[i * n + j];
            for p in 0..j {
                v -= k[i * n + p] * k[j * n + p];
            }
            k[i * n + j] = v / d;
        }
    }
    for i in 0..n {
        let mut v = rhs[i];
        for p in 0..i {
            v -= k[i * n + p] * rhs[p];
        }
        rhs[i] = v / k[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = rhs[i];
        for p in i + 1..n {
            v -= k[p * n + i] * rhs[p];
        }
        rhs[i] = v / k[i * n + i];
    }
    Some(rhs.to_vec())
}

/// An n x n diagonal matrix with `value` on the first `k` entries (upper triangle, as
/// Clarabel wants it).
fn diagonal(n: usize, k: usize, value: f64) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(n + 1);
    let (mut rowval, mut nzval) = (Vec::with_capacity(k), Vec::with_capacity(k));
    for c in 0..n {
        colptr.push(rowval.len());
        if c < k {
            rowval.push(c);
            nzval.push(value);
        }
    }
    colptr.push(rowval.len());
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// Clarabel's own gap and feasibility tolerance: for the verdict programs.
const EXACT: f64 = 1e-8;
/// The margin programs' tolerance: a load factor to 1e-6 is far finer than any use
/// of it (thresholds of 0.2, reports to 2-3 digits), and 1-2 fewer interior-point
/// iterations make Phase II about 8% faster; the redesigns of the fixtures and their
/// margins (to 4 digits) are the same as with 1e-8.
const MARGIN_TOLERANCE: f64 = 1e-6;

/// A Clarabel solver for min 1/2 x'Px + q'x s.t. Ax + s = b, s in cones; or the
/// failed outcome when the data cannot be used. `drop_zeros`: leave out zero
/// entries (not for programs whose values are updated later). `refine`: Clarabel's
/// iterative refinement of each linear solve; off only for programs whose answer is
/// checked against the equations afterwards (a quarter faster). `tolerance`: the
/// duality gap (absolute and relative) and feasibility tolerance.
#[allow(clippy::too_many_arguments)]
fn setup(
    p: &CscMatrix<f64>,
    q: &[f64],
    m: usize,
    n: usize,
    entries: Vec<(usize, usize, f64)>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    max_iter: u32,
    drop_zeros: bool,
    refine: bool,
    tolerance: f64,
) -> Result<DefaultSolver<f64>, Solved> {
    let failed = || Solved {
        status: SolveStatus::SetupError,
        x: vec![0.0; n],
    };
    let (mut ri, mut ci, mut vi) = (
        Vec::with_capacity(entries.len()),
        Vec::with_capacity(entries.len()),
        Vec::with_capacity(entries.len()),
    );
    for (r, c, v) in entries {
        if v != 0.0 || !drop_zeros {
            ri.push(r);
            ci.push(c);
            vi.push(v);
        }
    }
    if b.iter().chain(q).chain(&vi).any(|v| !v.is_finite()) {
        return Err(failed());
    }
    let a = CscMatrix::new_from_triplets(m, n, ri, ci, vi);
    let settings = DefaultSettings {
        verbose: false,
        max_iter,
        tol_gap_abs: tolerance,
        tol_gap_rel: tolerance,
        tol_feas: tolerance,
        // Updating data needs the problem as given (no presolve reductions).
        presolve_enable: false,
        iterative_refinement_enable: refine,
        ..DefaultSettings::default()
    };
    DefaultSolver::new(p, q, &a, b, cones, settings).map_err(|_| failed())
}

fn run(solver: &mut DefaultSolver<f64>) -> Solved {
    solver.solve();
    Solved {
        status: SolveStatus::of(solver.solution.status),
        x: solver.solution.x.clone(),
    }
}
