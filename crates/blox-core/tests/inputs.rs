//! Reading block sets and designs: the official formats load as they are, and every
//! kind of bad input gives a problem that names the block (or type) and the field.

use blox_core::{Axis, BlockSet, Design, Dimensions, InputError, match_inventory};

fn design_err(text: &str) -> InputError {
    Design::from_json_str(text, "test.json").expect_err("should be refused")
}

fn one_block(fields: &str) -> String {
    format!(r#"[{{"name": "leg", {fields}}}]"#)
}

const CUBE: &str =
    r#""shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 25}, "color": [1, 0, 0, 1]"#;

#[test]
fn printed_block_set_loads_as_shipped() {
    let set = BlockSet::printed();
    assert_eq!(set.types.len(), 6);
    assert_eq!(set.total_blocks(), 21);
    let disc = set.get("large-80x80x10-cylinder").unwrap();
    assert_eq!(
        disc.dimensions,
        Dimensions::Cylinder {
            radius: 40.0,
            height: 10.0
        }
    );
    assert_eq!(disc.number_available, 2);
    // File order is kept (the VLM sees the list in this order).
    assert_eq!(set.types[0].name, "small-25x25x25-cuboid");
    // Writing it back gives the official format again.
    let again = BlockSet::from_value(&set.to_value()).unwrap();
    assert_eq!(again, set);
}

#[test]
fn block_set_extras_are_optional_and_validated() {
    let ok = r#"{"red-cube": {"shape": "cuboid", "dimensions": {"x": 30, "y": 30, "z": 30},
                 "number_available": 3, "color": [0.9, 0.1, 0.1], "density": 700, "friction": 0.6}}"#;
    let set = BlockSet::from_json_str(ok, "s.json").unwrap();
    assert_eq!(set.types[0].color, Some([0.9, 0.1, 0.1, 1.0]));
    assert_eq!(set.types[0].density, Some(700.0));
    let bad = r#"{"red-cube": {"shape": "cuboid", "dimensions": {"x": 30, "y": 30, "z": 30},
                 "number_available": 3, "density": -1}}"#;
    let e = BlockSet::from_json_str(bad, "s.json").unwrap_err();
    assert_eq!(e.problems[0].field.as_deref(), Some("density"));
}

#[test]
fn block_set_errors_name_type_and_field() {
    let text = r#"{
      "a": {"shape": "pyramid", "dimensions": {"x": 1, "y": 1, "z": 1}, "number_available": 1},
      "b": {"shape": "cuboid", "dimensions": {"x": 0, "y": 25, "z": 25}, "number_available": 1},
      "c": {"shape": "cuboid", "dimensions": {"x": 10, "z": 25}, "number_available": 1},
      "d": {"shape": "cylinder", "dimensions": {"radius": 10, "height": 5}, "number_available": -2},
      "e": {"shape": "cylinder", "dimensions": {"radius": 10, "height": 5}}
    }"#;
    let e = BlockSet::from_json_str(text, "set.json").unwrap_err();
    let find = |t: &str| {
        e.problems
            .iter()
            .find(|p| p.block_type.as_deref() == Some(t))
            .unwrap()
    };
    assert_eq!(find("a").field.as_deref(), Some("shape"));
    assert!(find("a").allowed.as_deref().unwrap().contains("cylinder"));
    assert_eq!(find("b").field.as_deref(), Some("dimensions.x"));
    assert_eq!(find("c").field.as_deref(), Some("dimensions.y"));
    assert!(find("c").message.contains("missing"));
    assert_eq!(find("d").field.as_deref(), Some("number_available"));
    assert_eq!(find("e").field.as_deref(), Some("number_available"));
    let text = e.to_string();
    assert!(text.starts_with("set.json: 5 problems"), "{text}");
    assert!(
        text.contains("block type \"b\", field \"dimensions.x\""),
        "{text}"
    );
}

#[test]
fn official_list_format_reads_with_continuous_yaw() {
    let d = Design::from_json_str(
        r#"[{"name": "body", "shape": "cuboid", "dimensions": {"x": 100, "y": 25, "z": 25},
             "color": [0.5, 0.5, 0.5, 1], "position": {"x": 10.5, "y": -3}, "yaw": 33.7,
             "role": "the giraffe's body"}]"#,
        "d.json",
    )
    .unwrap();
    let b = &d.blocks[0];
    assert_eq!(b.yaw, 33.7, "yaw must not be snapped");
    assert_eq!(b.position.x, 10.5);
    assert_eq!(
        b.extra["role"], "the giraffe's body",
        "unknown fields are kept"
    );
    // We write form (b) with the same per-block fields; the official reader reads it.
    let v = d.to_value();
    assert_eq!(v["blocks"][0]["yaw"], 33.7);
    assert_eq!(v["blocks"][0]["dimensions"]["x"], 100.0);
    assert_eq!(v["blocks"][0]["role"], "the giraffe's body");
    let back = Design::from_value(&v).unwrap();
    assert_eq!(back, d);
}

#[test]
fn object_form_keeps_name_and_metadata() {
    let text = format!(r#"{{"name": "giraffe", "seed": 7, "blocks": [{}]}}"#, one_block(&format!(r#"{CUBE}, "position": {{"x": 0, "y": 0, "z": 12.5}}, "yaw": 0, "type": "small-25x25x25-cuboid""#)).trim_matches(|c| c == '[' || c == ']'));
    let d = Design::from_json_str(&text, "d.json").unwrap();
    assert_eq!(d.name.as_deref(), Some("giraffe"));
    assert_eq!(d.metadata["seed"], 7);
    assert_eq!(d.blocks[0].position.z, Some(12.5));
    assert_eq!(
        d.blocks[0].block_type.as_deref(),
        Some("small-25x25x25-cuboid")
    );
    assert_eq!(Design::from_value(&d.to_value()).unwrap(), d);
}

#[test]
fn malformed_json_gives_line_and_column() {
    let e = design_err("[\n  {\"name\": \"a\",\n   \"shape\": cuboid}\n]");
    let msg = e.to_string();
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("column"), "{msg}");
    assert!(msg.starts_with("test.json: malformed JSON"), "{msg}");
}

#[test]
fn wrong_types_name_block_and_field() {
    let e = design_err(&one_block(&format!(
        r#"{CUBE}, "position": {{"x": "12", "y": 0}}, "yaw": 0"#
    )));
    let p = &e.problems[0];
    assert_eq!(p.block.as_ref().unwrap().name.as_deref(), Some("leg"));
    assert_eq!(p.field.as_deref(), Some("position.x"));
    assert!(p.message.contains("string"), "{}", p.message);
    let e = design_err(&one_block(&format!(
        r#"{CUBE}, "position": [0, 0], "yaw": 0"#
    )));
    assert_eq!(e.problems[0].field.as_deref(), Some("position"));
    let e = design_err(&one_block(&format!(
        r#"{CUBE}, "position": {{"x": 0, "y": 0}}, "yaw": "north""#
    )));
    assert_eq!(e.problems[0].field.as_deref(), Some("yaw"));
}

#[test]
fn non_finite_numbers_are_refused() {
    // JSON has no NaN; serde_json turns a huge literal into an error, not into inf.
    let e = design_err(&one_block(&format!(
        r#"{CUBE}, "position": {{"x": NaN, "y": 0}}, "yaw": 0"#
    )));
    assert!(e.to_string().contains("malformed JSON"), "{e}");
    let e = design_err(&one_block(&format!(
        r#"{CUBE}, "position": {{"x": 1e999, "y": 0}}, "yaw": 0"#
    )));
    assert!(e.to_string().contains("line 1"), "{e}");
}

#[test]
fn a_block_ten_metres_away_is_refused() {
    let e = design_err(&one_block(&format!(
        r#"{CUBE}, "position": {{"x": 10000, "y": 0}}, "yaw": 0"#
    )));
    let p = &e.problems[0];
    assert_eq!(p.field.as_deref(), Some("position.x"));
    assert!(p.allowed.as_deref().unwrap().contains("1000"), "{p}");
}

/// A yaw of 1e300 degrees was taken silently and a position of 1e308 echoed as 309
/// digits: both are refused with the range, and the number is shown short.
#[test]
fn huge_numbers_are_refused_with_the_range_and_shown_short() {
    let e = design_err(&one_block(&format!(
        r#"{CUBE}, "position": {{"x": 1e308, "y": 0}}, "yaw": 1e300"#
    )));
    let fields: Vec<_> = e
        .problems
        .iter()
        .filter_map(|p| p.field.as_deref())
        .collect();
    assert_eq!(fields, ["position.x", "yaw"], "{e}");
    let text = e.to_string();
    assert!(text.contains("1.000e308 is out of range"), "{text}");
    assert!(text.contains("1.000e300 is out of range"), "{text}");
    assert!(
        text.contains("from -1000000 up to 1000000 degrees"),
        "{text}"
    );
    assert!(text.len() < 600, "the message stays short: {text}");
    // Large yaws within the range are still read as they are (several turns).
    let ok = Design::from_json_str(
        &one_block(&format!(
            r#"{CUBE}, "position": {{"x": 0, "y": 0}}, "yaw": 7200.5"#
        )),
        "t.json",
    )
    .unwrap();
    assert_eq!(ok.blocks[0].yaw, 7200.5);
}

#[test]
fn empty_design_and_bad_sizes() {
    assert!(design_err("[]").to_string().contains("no blocks"));
    assert!(
        design_err(r#"{"name": "x", "blocks": []}"#)
            .to_string()
            .contains("no blocks")
    );
    let e = design_err(&one_block(
        r#""shape": "cuboid", "dimensions": {"x": 0, "y": -25, "z": 25}, "position": {"x": 0, "y": 0}"#,
    ));
    let fields: Vec<_> = e
        .problems
        .iter()
        .map(|p| p.field.clone().unwrap())
        .collect();
    assert_eq!(fields, ["dimensions.x", "dimensions.y"]);
    let e = design_err(&one_block(
        r#""shape": "cylinder", "dimensions": {"x": 25, "y": 25, "z": 25}, "position": {"x": 0, "y": 0}"#,
    ));
    assert!(
        e.problems[0].allowed.as_deref().unwrap().contains("radius"),
        "{e}"
    );
}

#[test]
fn duplicate_names_are_allowed_but_reported_by_index() {
    let b = format!(r#"{{"name": "leg", {CUBE}, "position": {{"x": 0, "y": 0}}, "yaw": 0}}"#);
    let c = format!(r#"{{"name": "top", {CUBE}, "position": {{"x": 0, "y": 0}}, "yaw": 0}}"#);
    let d = Design::from_json_str(&format!("[{b}, {c}, {b}]"), "d.json").unwrap();
    assert_eq!(d.duplicate_names(), vec![("leg".to_owned(), vec![0, 2])]);
    assert!(d.warnings()[0].contains("indices 0, 2"));
}

fn design_of(blocks: &[(&str, &str)]) -> Design {
    let items: Vec<String> = blocks
        .iter()
        .map(|(n, dims)| {
            format!(r#"{{"name": "{n}", {dims}, "position": {{"x": 0, "y": 0}}, "yaw": 0}}"#)
        })
        .collect();
    Design::from_json_str(&format!("[{}]", items.join(",")), "d.json").unwrap()
}

#[test]
fn inventory_matching_finds_type_and_up_axis() {
    let set = BlockSet::printed();
    let d = design_of(&[
        (
            "beam_up",
            r#""shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 100}"#,
        ),
        (
            "beam_flat",
            r#""shape": "cuboid", "dimensions": {"x": 25, "y": 100.3, "z": 25}"#,
        ),
        (
            "plate_on_edge",
            r#""shape": "cuboid", "dimensions": {"x": 90, "y": 20, "z": 70}"#,
        ),
        (
            "drum",
            r#""shape": "cylinder", "dimensions": {"radius": 20, "height": 40}"#,
        ),
    ]);
    let a = match_inventory(&d, &set).unwrap();
    assert_eq!(a[0].type_name, "large-100x25x25-cuboid");
    assert_eq!(a[0].up_axis, Axis::X);
    assert_eq!(a[1].type_name, "large-100x25x25-cuboid");
    assert_eq!(
        a[1].axes[1],
        Axis::X,
        "the 100 mm side lies along the block's y"
    );
    assert_eq!(a[2].type_name, "large-90x70x20-cuboid");
    assert_eq!(a[2].up_axis, Axis::Y);
    assert_eq!(a[3].type_name, "medium-40x40x40-cylinder");
    assert_eq!(a[3].up_axis, Axis::Z);
}

#[test]
fn over_use_says_type_asked_and_available() {
    let set = BlockSet::printed();
    let disc = r#""shape": "cylinder", "dimensions": {"radius": 40, "height": 10}"#;
    let d = design_of(&[("w1", disc), ("w2", disc), ("w3", disc)]);
    let e = match_inventory(&d, &set).unwrap_err();
    assert_eq!(e.len(), 1);
    let p = &e[0];
    assert_eq!(p.block_type.as_deref(), Some("large-80x80x10-cylinder"));
    assert!(p.message.contains("uses 3 blocks"), "{p}");
    assert!(p.message.contains("only 2 exist"), "{p}");
    assert!(p.message.contains("\"w3\" (index 2)"), "{p}");
}

#[test]
fn unknown_size_names_block_and_nearest_types() {
    let set = BlockSet::printed();
    let d = design_of(&[(
        "neck",
        r#""shape": "cuboid", "dimensions": {"x": 30, "y": 25, "z": 50}"#,
    )]);
    let e = match_inventory(&d, &set).unwrap_err();
    let p = &e[0];
    assert_eq!(p.block.as_ref().unwrap().name.as_deref(), Some("neck"));
    assert_eq!(p.field.as_deref(), Some("dimensions"));
    let allowed = p.allowed.as_deref().unwrap();
    assert!(
        allowed.contains("nearest: small-25x25x50-cuboid"),
        "{allowed}"
    );
    // The same text works as feedback for a model.
    let fb = InputError::new("VLM answer", e).to_feedback();
    assert!(
        fb.starts_with(
            "- block \"neck\" (index 0), field \"dimensions\": cuboid 30x25x50 mm matches no"
        ),
        "{fb}"
    );
}

#[test]
fn cylinders_only_match_upright() {
    let set = BlockSet::printed();
    // A cylinder can only be written upright; a cuboid of its bounding box is not a cylinder.
    let d = design_of(&[(
        "drum",
        r#""shape": "cuboid", "dimensions": {"x": 40, "y": 40, "z": 40}"#,
    )]);
    let e = match_inventory(&d, &set).unwrap_err();
    assert!(e[0].message.contains("matches no available block type"));
}
