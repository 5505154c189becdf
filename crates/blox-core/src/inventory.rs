//! Inventory matching: which physical block type each design block is, and which of
//! the type's axes points up. Also the counts check (a design may not use more blocks
//! of a type than exist).

use crate::blockset::{BlockSet, BlockType};
use crate::design::Design;
use crate::error::Problem;
use crate::shape::{Dimensions, Shape, fmt_mm};
use serde::Serialize;

/// Two lengths are "the same size" within this tolerance (mm).
pub const MATCH_TOLERANCE_MM: f64 = 0.5;

/// An axis of a block type's own frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn as_str(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
        }
    }
}

/// How one design block is made from the inventory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Assignment {
    pub type_name: String,
    /// The type's axis that points up (world z) in the design.
    pub up_axis: Axis,
    /// The type's axes lying along the block's own x, y and z in the design.
    pub axes: [Axis; 3],
}

/// Ways a design block can be made from one type: `None` if the sizes differ.
fn fit(block: &Dimensions, ty: &BlockType) -> Option<[Axis; 3]> {
    let close = |a: f64, b: f64| (a - b).abs() <= MATCH_TOLERANCE_MM;
    match (*block, ty.dimensions) {
        (
            Dimensions::Cylinder { radius, height },
            Dimensions::Cylinder {
                radius: r,
                height: h,
            },
        ) => (close(radius, r) && close(height, h)).then_some([Axis::X, Axis::Y, Axis::Z]),
        (
            Dimensions::Cuboid { x, y, z },
            Dimensions::Cuboid {
                x: tx,
                y: ty_,
                z: tz,
            },
        ) => {
            let t = [(Axis::X, tx), (Axis::Y, ty_), (Axis::Z, tz)];
            // Prefer keeping the type's own z up when several permutations fit (a cube).
            crate::shape::AXIS_PERMUTATIONS.iter().find_map(|p| {
                (close(x, t[p[0]].1) && close(y, t[p[1]].1) && close(z, t[p[2]].1))
                    .then_some([t[p[0]].0, t[p[1]].0, t[p[2]].0])
            })
        }
        _ => None,
    }
}

/// How far a block's size is from a type's (mm, summed over sorted extents).
fn size_distance(block: &Dimensions, ty: &BlockType) -> Option<f64> {
    match (*block, ty.dimensions) {
        (
            Dimensions::Cylinder { radius, height },
            Dimensions::Cylinder {
                radius: r,
                height: h,
            },
        ) => Some((radius - r).abs() + (height - h).abs()),
        (Dimensions::Cuboid { x, y, z }, Dimensions::Cuboid { x: a, y: b, z: c }) => {
            let mut s = [x, y, z];
            let mut t = [a, b, c];
            s.sort_by(f64::total_cmp);
            t.sort_by(f64::total_cmp);
            Some(s.iter().zip(&t).map(|(p, q)| (p - q).abs()).sum())
        }
        _ => None,
    }
}

/// How a type is written for a person or a model choosing a block.
pub fn describe_type(ty: &BlockType) -> String {
    match ty.dimensions {
        Dimensions::Cuboid { .. } => format!("{} ({}, axes in any order)", ty.name, ty.dimensions),
        Dimensions::Cylinder { .. } => format!("{} ({}, upright only)", ty.name, ty.dimensions),
    }
}

/// Matches every block of `design` to a type of `set`, respecting the counts.
///
/// All problems are returned at once: blocks whose size matches no type (with the
/// nearest types), and types used more often than they exist (with the blocks).
pub fn match_inventory(design: &Design, set: &BlockSet) -> Result<Vec<Assignment>, Vec<Problem>> {
    let mut left: Vec<u32> = set.types.iter().map(|t| t.number_available).collect();
    let mut problems = Vec::new();
    let mut out: Vec<Option<Assignment>> = Vec::with_capacity(design.blocks.len());
    // Blocks that fit some type but found it used up, keyed by their first-choice type.
    let mut short: Vec<(usize, Vec<usize>)> = Vec::new();

    for (i, b) in design.blocks.iter().enumerate() {
        let mut fits: Vec<(usize, [Axis; 3])> = set
            .types
            .iter()
            .enumerate()
            .filter_map(|(k, t)| fit(&b.dimensions, t).map(|a| (k, a)))
            .collect();
        // A type named by the block itself (our own output) is tried first.
        if let Some(named) = &b.block_type {
            fits.sort_by_key(|(k, _)| set.types[*k].name != *named);
        }
        if fits.is_empty() {
            problems.push(unknown_size(i, b, set));
            out.push(None);
            continue;
        }
        match fits.iter().find(|(k, _)| left[*k] > 0) {
            Some(&(k, axes)) => {
                left[k] -= 1;
                out.push(Some(Assignment {
                    type_name: set.types[k].name.clone(),
                    up_axis: axes[2],
                    axes,
                }));
            }
            None => {
                let k = fits[0].0;
                match short.iter_mut().find(|(t, _)| *t == k) {
                    Some((_, v)) => v.push(i),
                    None => short.push((k, vec![i])),
                }
                out.push(None);
            }
        }
    }
    for (k, over) in short {
        let ty = &set.types[k];
        let users: Vec<String> = design
            .blocks
            .iter()
            .enumerate()
            .filter(|(_, b)| fit(&b.dimensions, ty).is_some())
            .map(|(i, b)| format!("{:?} (index {i})", b.name))
            .collect();
        let asked = users.len();
        problems.push(
            Problem::new(format!(
                "the design uses {asked} blocks of this type ({}) but only {} exist; too many by {}: {}",
                ty.dimensions,
                ty.number_available,
                over.len(),
                users.join(", ")
            ))
            .block_type(&ty.name)
            .allowed(format!("at most {} of {}", ty.number_available, ty.name)),
        );
    }
    if problems.is_empty() {
        Ok(out.into_iter().map(|a| a.expect("assigned")).collect())
    } else {
        Err(problems)
    }
}

fn unknown_size(i: usize, b: &crate::design::Block, set: &BlockSet) -> Problem {
    let mut near: Vec<(f64, &BlockType)> = set
        .types
        .iter()
        .filter_map(|t| size_distance(&b.dimensions, t).map(|d| (d, t)))
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    let p = Problem::new(format!(
        "{} matches no available block type (tolerance {} mm)",
        b.dimensions,
        fmt_mm(MATCH_TOLERANCE_MM)
    ))
    .block(i, Some(&b.name))
    .field("dimensions");
    if near.is_empty() {
        let shape = b.dimensions.shape();
        let others = if shape == Shape::Cuboid {
            "cylinders"
        } else {
            "cuboids"
        };
        return p.allowed(format!("the block set has no {shape}s, only {others}"));
    }
    let list: Vec<String> = near.iter().take(3).map(|(_, t)| describe_type(t)).collect();
    p.allowed(format!(
        "the size of an available type; nearest: {}",
        list.join("; ")
    ))
}

/// Matches and writes each block's `type` field; returns the assignments.
pub fn assign_types(design: &mut Design, set: &BlockSet) -> Result<Vec<Assignment>, Vec<Problem>> {
    let a = match_inventory(design, set)?;
    for (b, asg) in design.blocks.iter_mut().zip(&a) {
        b.block_type = Some(asg.type_name.clone());
    }
    Ok(a)
}
