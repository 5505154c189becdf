//! A cheap static-stability test for a single layer of blocks (all at y = 0), used
//! to screen every design the search scores before any physics is run.
//!
//! Loads go from the top down (reverse drop order: a block's supports always come
//! before it). Each block carries its own weight plus what rests on it; the
//! resultant must fall inside the hull of its contact intervals with a margin that
//! grows with the load's height (a tipping margin, along x and along y), else it
//! tips. A block on several supports hands its load to the two contacts that
//! bracket the resultant (the lever rule), or all of it to the outermost contact when
//! the resultant lies beyond every contact centre. Every block then has vertical
//! forces in equilibrium inside its support: a valid equilibrium exists, so a rigid
//! structure stands. The test can refuse structures that do stand (it tries one load
//! path, not all); the simulation has the last word (see [`crate::fit`]).

/// One dropped block of the layer.
#[derive(Clone, Copy, Debug, Default)]
pub struct Placed {
    /// x-range (mm).
    pub l: f64,
    pub r: f64,
    /// Bottom and top (mm).
    pub z0: f64,
    pub top: f64,
    /// Extent along y (mm; every block is centred on y = 0).
    pub depth: f64,
    pub cylinder: bool,
    pub mass: f64,
    /// Its supports: `sup[sup_start .. sup_start + sup_len]` (indices of earlier
    /// blocks); none means the table.
    pub sup_start: u32,
    pub sup_len: u32,
}

/// What "stands" means: the load of every block falls `margin_mm` inside its
/// support, and the structure would not tip there under a horizontal push of `tip`
/// times one block's weight at that block's centre of mass, along x or y, for any
/// block of the load: the static-equilibrium margin of blox-equilibrium, estimated
/// contact by contact (the load path is the one the screen builds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Screen {
    pub margin_mm: f64,
    pub tip: f64,
    /// Front to back (y) the whole load must also take a push of `tip_whole_y`
    /// times its weight at its centre of mass: a tall single layer 25 mm deep that
    /// stands by the one-block margin still topples in the paper's simulator.
    pub tip_whole_y: f64,
}

/// Scratch buffers of [`stands`], per block: the weight and x moment of the load it
/// carries, and which blocks are part of that load (a bit each; designs have at
/// most 64 blocks, beyond that every block counts).
#[derive(Clone, Debug, Default)]
pub struct Loads {
    w: Vec<f64>,
    mx: Vec<f64>,
    /// z moment of the load (its centre of mass's height times its weight).
    mz: Vec<f64>,
    members: Vec<u64>,
}

impl Loads {
    /// Hands load `f` of block `i`'s acting at `x` to block `s`.
    fn hand(&mut self, i: usize, s: usize, f: f64, x: f64) {
        let zc = self.mz[i] / self.w[i];
        self.w[s] += f;
        self.mx[s] += f * x;
        self.mz[s] += f * zc;
        self.members[s] |= self.members[i];
    }
}

/// Whether every block of `placed` (all of them: one prefix) stands under `screen`.
pub fn stands(placed: &[Placed], sup: &[u16], screen: Screen, loads: &mut Loads) -> bool {
    let n = placed.len();
    loads.w.clear();
    loads.mx.clear();
    loads.mz.clear();
    loads.members.clear();
    for (i, b) in placed.iter().enumerate() {
        loads.w.push(b.mass);
        loads.mx.push(b.mass * (b.l + b.r) / 2.0);
        loads.mz.push(b.mass * (b.z0 + b.top) / 2.0);
        loads
            .members
            .push(if n <= 64 { 1u64 << i } else { u64::MAX });
    }
    for i in (0..n).rev() {
        let b = placed[i];
        let wi = loads.w[i];
        let x = loads.mx[i] / wi;
        // A push of tip * W_b at height h over the contact tips the load W about the
        // support's edge once tip * W_b * h > W * arm.
        let mut lever = 0.0f64;
        let mut bits = loads.members[i];
        while bits != 0 {
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            if let Some(q) = placed.get(k) {
                lever = lever.max(q.mass * ((q.z0 + q.top) / 2.0 - b.z0));
            }
        }
        let lever = lever / wi;
        let arm = screen.margin_mm.max(screen.tip * lever);
        let sups = &sup[b.sup_start as usize..(b.sup_start + b.sup_len) as usize];
        // Contact hull along x, and its depth along y.
        let (mut lo, mut hi, mut depth) = (b.l, b.r, b.depth);
        if !sups.is_empty() {
            lo = f64::INFINITY;
            hi = f64::NEG_INFINITY;
            depth = 0.0f64;
            for &s in sups {
                let q = placed[s as usize];
                lo = lo.min(b.l.max(q.l));
                hi = hi.max(b.r.min(q.r));
                depth = depth.max(b.depth.min(q.depth));
            }
        }
        let arm_y = arm.max(screen.tip_whole_y * (loads.mz[i] / wi - b.z0));
        if x < lo + arm || x > hi - arm || depth / 2.0 < arm_y {
            return false;
        }
        match sups.len() {
            0 => continue,
            1 => {
                loads.hand(i, sups[0] as usize, wi, x);
                continue;
            }
            _ => {}
        }
        // (centre, support index) of the nearest contact on each side.
        let mut left: Option<(f64, usize)> = None;
        let mut right: Option<(f64, usize)> = None;
        for &s in sups {
            let q = placed[s as usize];
            let c = (b.l.max(q.l) + b.r.min(q.r)) / 2.0;
            if c <= x && left.is_none_or(|(lc, _)| c > lc) {
                left = Some((c, s as usize));
            }
            if c >= x && right.is_none_or(|(rc, _)| c < rc) {
                right = Some((c, s as usize));
            }
        }
        match (left, right) {
            (Some((cl, sl)), Some((cr, sr))) if cr - cl > 1e-9 => {
                let fl = wi * (cr - x) / (cr - cl);
                loads.hand(i, sl, fl, cl);
                loads.hand(i, sr, wi - fl, cr);
            }
            // On a centre (or beyond all of them, inside the outermost contact): that
            // contact takes the load where it acts.
            (Some((_, s)), _) | (None, Some((_, s))) => loads.hand(i, s, wi, x),
            (None, None) => unreachable!("a block with supports has contact centres"),
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(blocks: &[(f64, f64, f64, f64, &[u16])]) -> (Vec<Placed>, Vec<u16>) {
        let mut sup = Vec::new();
        let placed = blocks
            .iter()
            .map(|&(l, r, z0, top, s)| {
                let start = sup.len() as u32;
                sup.extend_from_slice(s);
                Placed {
                    l,
                    r,
                    z0,
                    top,
                    depth: 25.0,
                    cylinder: false,
                    mass: (r - l) * (top - z0),
                    sup_start: start,
                    sup_len: s.len() as u32,
                }
            })
            .collect();
        (placed, sup)
    }

    fn ok(blocks: &[(f64, f64, f64, f64, &[u16])]) -> bool {
        let (p, s) = layer(blocks);
        let screen = Screen {
            margin_mm: 2.0,
            tip: 0.0,
            tip_whole_y: 0.0,
        };
        stands(&p, &s, screen, &mut Loads::default())
    }

    #[test]
    fn a_centred_stack_stands_a_cantilever_falls() {
        assert!(ok(&[
            (-12.5, 12.5, 0.0, 50.0, &[]),
            (-50.0, 50.0, 50.0, 75.0, &[0])
        ]));
        assert!(!ok(&[
            (-12.5, 12.5, 0.0, 50.0, &[]),
            (-5.0, 95.0, 50.0, 75.0, &[0])
        ]));
    }

    #[test]
    fn a_bridge_stands_and_a_load_on_its_overhang_tips_it() {
        // Two posts, a beam across them.
        let posts = [
            (-50.0, -25.0, 0.0, 50.0, &[][..]),
            (25.0, 50.0, 0.0, 50.0, &[][..]),
        ];
        let mut b = posts.to_vec();
        b.push((-50.0, 50.0, 50.0, 75.0, &[0, 1]));
        assert!(ok(&b));
        // A beam on the right post only, hanging far out, with a heavy block at its end.
        let mut c = posts.to_vec();
        c.push((25.0, 125.0, 50.0, 75.0, &[1]));
        assert!(!ok(&c));
    }

    #[test]
    fn a_counterweight_holds_a_cantilever_only_while_it_is_there() {
        // Post, then a beam balanced on it, then loads that stay over the post.
        let base = [
            (-12.5, 12.5, 0.0, 50.0, &[][..]),
            (-50.0, 50.0, 50.0, 75.0, &[0][..]),
        ];
        let mut a = base.to_vec();
        a.push((25.0, 50.0, 75.0, 175.0, &[1])); // a tall heavy post on the beam's end
        assert!(!ok(&a));
        let mut b = base.to_vec();
        b.push((-50.0, -25.0, 75.0, 175.0, &[1]));
        b.push((25.0, 50.0, 75.0, 175.0, &[1]));
        assert!(ok(&b), "balanced loads");
    }

    fn tips(blocks: &[(f64, f64, f64, f64, &[u16])], tip: f64) -> bool {
        let (p, s) = layer(blocks);
        let screen = Screen {
            margin_mm: 0.5,
            tip,
            tip_whole_y: 0.0,
        };
        stands(&p, &s, screen, &mut Loads::default())
    }

    #[test]
    fn the_tipping_margin_follows_the_pushed_blocks_height() {
        // A 25 mm deep post 100 mm tall: a push of 0.25 of its weight at its centre
        // (50 mm up) tips it about its 12.5 mm half-depth.
        let post = [(-12.5, 12.5, 0.0, 100.0, &[][..])];
        assert!(tips(&post, 0.24));
        assert!(!tips(&post, 0.26));
        // Two such posts stacked: the top one pushed at 150 mm against both
        // weights: 2 * 12.5 / 150 = 0.167.
        let two = [
            (-12.5, 12.5, 0.0, 100.0, &[][..]),
            (-12.5, 12.5, 100.0, 200.0, &[0][..]),
        ];
        assert!(tips(&two, 0.16));
        assert!(!tips(&two, 0.17));
        // A cube 10 mm from its support's edge: 10 / 12.5 = 0.8 along x (but the
        // y half-depth allows only 12.5 / 12.5 = 1.0, so x decides).
        let edge = [
            (-50.0, 50.0, 0.0, 25.0, &[][..]),
            (27.5, 52.5, 25.0, 50.0, &[0][..]),
        ];
        assert!(tips(&edge, 0.75));
        assert!(!tips(&edge, 0.85));
    }

    #[test]
    fn a_tall_thin_layer_must_also_take_a_push_on_its_whole_load_front_to_back() {
        // Four 50 mm posts stacked (200 mm, 25 deep): each one-block push holds at
        // 0.2, the whole stack's (its centre 100 mm up) only up to 12.5 / 100.
        let stack: Vec<(f64, f64, f64, f64, &[u16])> = vec![
            (-12.5, 12.5, 0.0, 50.0, &[]),
            (-12.5, 12.5, 50.0, 100.0, &[0]),
            (-12.5, 12.5, 100.0, 150.0, &[1]),
            (-12.5, 12.5, 150.0, 200.0, &[2]),
        ];
        let (p, s) = layer(&stack);
        let at = |whole: f64| {
            let screen = Screen {
                margin_mm: 0.5,
                tip: 0.2,
                tip_whole_y: whole,
            };
            stands(&p, &s, screen, &mut Loads::default())
        };
        assert!(at(0.0) && at(0.12));
        assert!(!at(0.13));
    }
}
