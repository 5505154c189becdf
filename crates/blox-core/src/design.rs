//! Designs: ordered lists of blocks, each dropped at (x, y, yaw) in list order.
//!
//! Two forms are read: (a) the official VLM list `[{name, shape, dimensions, color,
//! position: {x, y}, yaw}, ...]` and (b) an object `{"name": ..., "blocks": [...],
//! ...metadata}`. We always write (b), with the same per-block fields plus `z` in
//! `position` (centre height, mm, once dropped) and `type` (the matched block type).

use crate::blockset::read_color;
use crate::error::{InputError, Problem};
use crate::json::{Fields, NumberRange, type_name};
use crate::shape::{Dimensions, Shape};
use serde::Serialize;
use serde_json::{Map, Value};
use std::path::Path;

/// How far from the origin (mm, in x and in y) a block may be placed: a UR5e reaches
/// about 850 mm, so anything beyond a metre is a unit or sign mistake.
pub const MAX_POSITION_MM: f64 = 1000.0;

const POSITION_RANGE: NumberRange = NumberRange {
    lo: -MAX_POSITION_MM,
    lo_open: false,
    hi: MAX_POSITION_MM,
    unit: " mm",
};

/// Largest yaw accepted (degrees, either sign): any angle can be written within one
/// turn, so a million degrees is a mistake, and beyond it `f64` loses the fraction.
pub const MAX_YAW_DEG: f64 = 1.0e6;

const YAW_RANGE: NumberRange = NumberRange {
    lo: -MAX_YAW_DEG,
    lo_open: false,
    hi: MAX_YAW_DEG,
    unit: " degrees",
};

/// Default colour for blocks that give none (a neutral grey).
pub const DEFAULT_COLOR: [f64; 4] = [0.7, 0.7, 0.7, 1.0];

/// Where a block goes (mm). `z` is the centre height after dropping; inputs may omit it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Position {
    pub x: f64,
    pub y: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z: Option<f64>,
}

/// One block of a design.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Block {
    pub name: String,
    pub shape: Shape,
    /// Extents along the block's own axes as placed (z vertical), mm.
    pub dimensions: Dimensions,
    /// RGBA, 0-1.
    pub color: [f64; 4],
    pub position: Position,
    /// Rotation about the vertical axis, degrees (continuous; never snapped).
    pub yaw: f64,
    /// The block type this block is made from, once matched to an inventory.
    #[serde(rename = "type", skip_serializing_if = "Option::is_none")]
    pub block_type: Option<String>,
    /// Fields we do not interpret (e.g. a VLM's `role`), kept so nothing is lost.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

impl Block {
    /// Centre height (mm) if dropped, else resting on the ground.
    pub fn z(&self) -> f64 {
        self.position.z.unwrap_or(self.dimensions.height() / 2.0)
    }
    pub fn yaw_rad(&self) -> f64 {
        self.yaw.to_radians()
    }
}

/// An ordered list of blocks plus optional name and metadata.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Design {
    pub name: Option<String>,
    pub blocks: Vec<Block>,
    /// Other top-level fields of form (b), kept as they are.
    pub metadata: Map<String, Value>,
}

/// Fields of a block that we interpret; everything else goes to `Block::extra`.
const BLOCK_FIELDS: &[&str] = &[
    "name",
    "shape",
    "dimensions",
    "color",
    "position",
    "yaw",
    "type",
];

impl Design {
    pub fn from_file(path: &Path) -> Result<Design, InputError> {
        crate::json::from_file(path, Design::from_value)
    }

    pub fn from_json_str(text: &str, source: &str) -> Result<Design, InputError> {
        crate::json::from_str(text, source, Design::from_value)
    }

    /// Reads form (a) or (b); every problem is collected.
    pub fn from_value(value: &Value) -> Result<Design, Vec<Problem>> {
        let allowed = "a list of blocks, or an object {\"name\": ..., \"blocks\": [...]}";
        let (name, list, metadata) = match value {
            Value::Array(list) => (None, list, Map::new()),
            Value::Object(obj) => {
                let list = match obj.get("blocks") {
                    Some(Value::Array(l)) => l,
                    Some(v) => {
                        return Err(vec![
                            Problem::new(format!("expected a list, got {}", type_name(v)))
                                .field("blocks")
                                .allowed(allowed),
                        ]);
                    }
                    None => {
                        return Err(vec![
                            Problem::new("the object has no \"blocks\" list").allowed(allowed),
                        ]);
                    }
                };
                let name = match obj.get("name") {
                    None | Some(Value::Null) => None,
                    Some(Value::String(s)) => Some(s.clone()),
                    Some(v) => {
                        return Err(vec![
                            Problem::new(format!("expected a string, got {}", type_name(v)))
                                .field("name"),
                        ]);
                    }
                };
                let mut meta = obj.clone();
                meta.remove("blocks");
                meta.remove("name");
                (name, list, meta)
            }
            other => {
                return Err(vec![
                    Problem::new(format!(
                        "a design must be a list or an object, got {}",
                        type_name(other)
                    ))
                    .allowed(allowed),
                ]);
            }
        };
        if list.is_empty() {
            return Err(vec![
                Problem::new("the design has no blocks").allowed("at least one block"),
            ]);
        }
        let mut problems = Vec::new();
        let mut blocks = Vec::with_capacity(list.len());
        for (i, v) in list.iter().enumerate() {
            if let Some(b) = read_block(i, v, &mut problems) {
                blocks.push(b);
            }
        }
        if problems.is_empty() {
            Ok(Design {
                name,
                blocks,
                metadata,
            })
        } else {
            Err(problems)
        }
    }

    /// Form (b): `{"name", "blocks": [...], ...metadata}`.
    pub fn to_value(&self) -> Value {
        let mut map = Map::new();
        if let Some(n) = &self.name {
            map.insert("name".into(), Value::String(n.clone()));
        }
        map.insert(
            "blocks".into(),
            serde_json::to_value(&self.blocks).expect("blocks serialise"),
        );
        for (k, v) in &self.metadata {
            map.insert(k.clone(), v.clone());
        }
        Value::Object(map)
    }

    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(&self.to_value()).expect("design serialises")
    }

    /// Names used by more than one block, with the indices that use them. Allowed, but a
    /// name then no longer identifies a block: refer to blocks by index.
    pub fn duplicate_names(&self) -> Vec<(String, Vec<usize>)> {
        let mut seen: Vec<(String, Vec<usize>)> = Vec::new();
        for (i, b) in self.blocks.iter().enumerate() {
            match seen.iter_mut().find(|(n, _)| *n == b.name) {
                Some((_, idx)) => idx.push(i),
                None => seen.push((b.name.clone(), vec![i])),
            }
        }
        seen.retain(|(_, idx)| idx.len() > 1);
        seen
    }

    /// Non-fatal remarks about the design (duplicate names), one line each.
    pub fn warnings(&self) -> Vec<String> {
        self.duplicate_names()
            .into_iter()
            .map(|(n, idx)| {
                let idx: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
                format!("the name {n:?} is used by the blocks at indices {}; they are reported by index", idx.join(", "))
            })
            .collect()
    }

    /// Index of the first block with this name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.blocks.iter().position(|b| b.name == name)
    }
}

fn read_block(index: usize, v: &Value, problems: &mut Vec<Problem>) -> Option<Block> {
    let Value::Object(obj) = v else {
        problems.push(
            Problem::new(format!("expected an object, got {}", type_name(v))).block(index, None),
        );
        return None;
    };
    let name = match obj.get("name") {
        Some(Value::String(s)) => Some(s.as_str()),
        _ => None,
    };
    let f = Fields::new(obj, Problem::new("").block(index, name));
    let before = problems.len();
    let name = match obj.get("name") {
        None | Some(Value::Null) => format!("block{index}"),
        Some(_) => f.string("name", true, problems).unwrap_or_default(),
    };
    let shape = match f.string("shape", true, problems) {
        Some(s) => match Shape::parse(&s) {
            Some(sh) => Some(sh),
            None => {
                problems.push(
                    f.problem("shape", format!("unknown shape {s:?}"))
                        .allowed(Shape::ALLOWED),
                );
                None
            }
        },
        None => None,
    };
    let dimensions = shape.and_then(|s| Dimensions::read(&f, s, problems));
    let color = read_color(&f, "color", problems).unwrap_or(DEFAULT_COLOR);
    let position = f.nested("position", problems).and_then(|p| {
        let x = p.number_in("x", true, POSITION_RANGE, problems);
        let y = p.number_in("y", true, POSITION_RANGE, problems);
        let z = p.number_in("z", false, POSITION_RANGE, problems);
        Some(Position { x: x?, y: y?, z })
    });
    let yaw = if f.has("yaw") {
        f.number_in("yaw", true, YAW_RANGE, problems)
    } else {
        Some(0.0)
    };
    let block_type = match obj.get("type") {
        None | Some(Value::Null) => None,
        Some(_) => f.string("type", true, problems),
    };
    let extra: Map<String, Value> = obj
        .iter()
        .filter(|(k, _)| !BLOCK_FIELDS.contains(&k.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    if problems.len() > before {
        return None;
    }
    Some(Block {
        name,
        shape: shape?,
        dimensions: dimensions?,
        color,
        position: position?,
        yaw: yaw?,
        block_type,
        extra,
    })
}

/// Problems that make blocks impossible to simulate: non-finite positions, yaws or
/// dimensions, or non-positive sizes, one line per block. Designs read by this crate
/// always pass; blocks built in code may not.
pub fn number_problems(blocks: &[Block]) -> Vec<String> {
    let mut p = Vec::new();
    for (i, b) in blocks.iter().enumerate() {
        let (hx, hy) = b.dimensions.half_footprint();
        let height = b.dimensions.height();
        let nums = [
            b.position.x,
            b.position.y,
            b.position.z.unwrap_or(0.0),
            b.yaw,
            hx,
            hy,
            height,
        ];
        if nums.iter().any(|v| !v.is_finite()) {
            p.push(format!(
                "block {i} ({:?}): position, yaw and dimensions must be finite numbers",
                b.name
            ));
        } else if hx <= 0.0 || hy <= 0.0 || height <= 0.0 {
            p.push(format!(
                "block {i} ({:?}): dimensions must be positive",
                b.name
            ));
        }
    }
    p
}
