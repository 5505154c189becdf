//! Block sets: the physical blocks available, in the official Blox-Net JSON format.
//!
//! The format is an object keyed by type name; each value has `shape`, `dimensions`
//! and `number_available`. We also accept optional per-type extras (`color` RGBA 0-1,
//! `density` kg/m^3, `friction`) that the official reader would simply ignore.

use crate::error::{InputError, Problem};
use crate::json::{Fields, NumberRange, number_of, type_name};
use crate::shape::{Dimensions, Shape};
use serde::Serialize;
use serde_json::{Map, Value};
use std::path::Path;

/// The block set of the paper (21 printed blocks), shipped with the project.
pub const PRINTED_BLOCKS_JSON: &str = include_str!("../../../data/printed_blocks.json");

/// One kind of physical block and how many of it exist.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockType {
    pub name: String,
    pub shape: Shape,
    /// Dimensions in the type's own frame (mm).
    pub dimensions: Dimensions,
    pub number_available: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub color: Option<[f64; 4]>,
    /// kg/m^3; the simulator's default (1000) when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// Lateral friction coefficient per body; the simulator's default (0.5) when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
}

/// The available blocks, in file order.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct BlockSet {
    pub types: Vec<BlockType>,
}

impl BlockSet {
    /// The paper's printed block set.
    pub fn printed() -> BlockSet {
        BlockSet::from_json_str(PRINTED_BLOCKS_JSON, "built-in printed_blocks.json")
            .expect("the shipped block set is valid")
    }

    pub fn from_file(path: &Path) -> Result<BlockSet, InputError> {
        crate::json::from_file(path, BlockSet::from_value)
    }

    pub fn from_json_str(text: &str, source: &str) -> Result<BlockSet, InputError> {
        crate::json::from_str(text, source, BlockSet::from_value)
    }

    /// Reads the official format; every problem is collected.
    pub fn from_value(value: &Value) -> Result<BlockSet, Vec<Problem>> {
        let Value::Object(map) = value else {
            return Err(vec![
                Problem::new(format!("a block set must be a JSON object keyed by type name, got {}", type_name(value)))
                    .allowed("{\"type-name\": {\"shape\": ..., \"dimensions\": ..., \"number_available\": ...}, ...}"),
            ]);
        };
        if map.is_empty() {
            return Err(vec![Problem::new("the block set has no block types")]);
        }
        let mut problems = Vec::new();
        let mut types = Vec::new();
        for (name, v) in map {
            if let Some(t) = read_type(name, v, &mut problems) {
                types.push(t);
            }
        }
        if problems.is_empty() {
            Ok(BlockSet { types })
        } else {
            Err(problems)
        }
    }

    /// The official JSON form (object keyed by type name), extras included when set.
    pub fn to_value(&self) -> Value {
        let mut map = Map::new();
        for t in &self.types {
            let mut v = serde_json::to_value(t).expect("block type serialises");
            if let Value::Object(o) = &mut v {
                o.remove("name");
            }
            map.insert(t.name.clone(), v);
        }
        Value::Object(map)
    }

    pub fn get(&self, name: &str) -> Option<&BlockType> {
        self.types.iter().find(|t| t.name == name)
    }

    pub fn total_blocks(&self) -> u32 {
        self.types.iter().map(|t| t.number_available).sum()
    }
}

fn read_type(name: &str, v: &Value, problems: &mut Vec<Problem>) -> Option<BlockType> {
    let ctx = Problem::new("").block_type(name);
    let Value::Object(obj) = v else {
        problems.push(ctx.message(format!("expected an object, got {}", type_name(v))));
        return None;
    };
    let f = Fields::new(obj, ctx);
    let shape_text = f.string("shape", true, problems);
    let shape = match shape_text.as_deref().map(|s| (s, Shape::parse(s))) {
        Some((_, Some(s))) => Some(s),
        Some((s, None)) => {
            problems.push(
                f.problem("shape", format!("unknown shape {s:?}"))
                    .allowed(Shape::ALLOWED),
            );
            None
        }
        None => None,
    };
    let dimensions = shape.and_then(|s| Dimensions::read(&f, s, problems));
    let count = match obj.get("number_available") {
        None => {
            problems.push(f.problem("number_available", "is missing"));
            None
        }
        Some(v) => match number_of(v) {
            Ok(n) if n >= 0.0 && n.fract() == 0.0 && n <= u32::MAX as f64 => Some(n as u32),
            Ok(n) => {
                problems.push(
                    f.problem("number_available", format!("{n} is not a count"))
                        .allowed("a whole number, 0 or more"),
                );
                None
            }
            Err(e) => {
                problems.push(f.problem("number_available", e.to_string()));
                None
            }
        },
    };
    let color = read_color(&f, "color", problems);
    let density = f.number_in(
        "density",
        false,
        NumberRange {
            lo: 0.0,
            lo_open: true,
            hi: 100_000.0,
            unit: " kg/m^3",
        },
        problems,
    );
    let friction = f.number_in(
        "friction",
        false,
        NumberRange {
            lo: 0.0,
            lo_open: false,
            hi: 10.0,
            unit: "",
        },
        problems,
    );
    Some(BlockType {
        name: name.to_owned(),
        shape: shape?,
        dimensions: dimensions?,
        number_available: count?,
        color,
        density,
        friction,
    })
}

/// An RGB or RGBA colour with components 0-1 (alpha defaults to 1).
pub(crate) fn read_color(f: &Fields, key: &str, problems: &mut Vec<Problem>) -> Option<[f64; 4]> {
    let v = f.obj.get(key)?;
    let allowed = "a list of 3 or 4 numbers from 0 to 1, e.g. [0.8, 0.2, 0.2, 1]";
    let Value::Array(items) = v else {
        problems.push(
            f.problem(key, format!("expected a list, got {}", type_name(v)))
                .allowed(allowed),
        );
        return None;
    };
    if items.len() != 3 && items.len() != 4 {
        problems.push(
            f.problem(key, format!("has {} components", items.len()))
                .allowed(allowed),
        );
        return None;
    }
    let mut c = [1.0; 4];
    for (i, item) in items.iter().enumerate() {
        match number_of(item) {
            Ok(x) if (0.0..=1.0).contains(&x) => c[i] = x,
            Ok(x) => {
                problems.push(
                    f.problem(key, format!("component {i} is {x}"))
                        .allowed(allowed),
                );
                return None;
            }
            Err(msg) => {
                problems.push(
                    f.problem(key, format!("component {i}: {msg}"))
                        .allowed(allowed),
                );
                return None;
            }
        }
    }
    Some(c)
}
