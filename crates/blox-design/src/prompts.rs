//! The prompts of Phase I, written for this project.
//!
//! Intent of each (see docs/phase1.md):
//! - system: the world the model designs in (table plane, mm/deg, drop in list
//!   order, x/y/yaw only).
//! - describe: a short qualitative picture of a block model of the target (what
//!   makes it recognisable, proportions), before any numbers (prompt elaboration).
//! - plan: which available blocks play which part, with colours; counts respected,
//!   cuboids re-oriented by permuting dimensions, cylinders upright.
//! - order: a bottom-up build order and what each block rests on.
//! - positions: the design as one JSON list (the official list format).
//! - repair: the exact problems of the last answer, and a request for the whole list.
//! - feedback: a fresh conversation with the current design (with the z each block
//!   reached), which block moved, by how much (x, y, z mm) and how far it turned,
//!   two side views with that block red, and a view after the simulation.
//! - fragile feedback: the same frame for a design that stands but is not robust:
//!   the weakest block, its margin (a number and what it means) and which way it
//!   tips, and/or the step at which the structure falls when its blocks land a
//!   little off; two side views with the weak block red; a revision that keeps the
//!   look.
//! - rate (two turns): first describe two views (iso and front) and guess what it is,
//!   not knowing the target; then rate the resemblance to the target on a 1-5 rubric.
//! - revise (look and revise, beyond the paper): back in the design conversation,
//!   the two views of the current design, what a viewer who did not know the target
//!   saw and guessed, the rating and its reason, and a request for a revision that
//!   reads more clearly as the target and keeps every block standing.
//! - compare: which of two images looks more like the target.
//! - reference picture (`design --image`): the describe prompt carries the picture
//!   and says "make it look like this"; plan, order and positions (same
//!   conversation) and the feedback rounds (fresh ones, the picture attached again)
//!   say to keep to it; the rating's second turn shows it and asks how well the
//!   render matches it, and a comparison shows it as image 3. The blind first
//!   rating turn does not see it: it would give the answer away.
//!
//! Every user prompt starts with a heading line `# Step: <stage>` ([`Stage::heading`])
//! that says which step this is (also what the scripted test server keys on). No
//! prompt contains a time, a path or anything else that changes between runs.

use serde::Serialize;

/// The kinds of request Phase I makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    Describe,
    Plan,
    Order,
    Positions,
    Repair,
    Feedback,
    Revise,
    RateDescribe,
    RateScore,
    Compare,
}

impl Stage {
    /// Every stage, in the order a candidate meets them.
    pub const ALL: [Stage; 10] = [
        Stage::Describe,
        Stage::Plan,
        Stage::Order,
        Stage::Positions,
        Stage::Repair,
        Stage::Feedback,
        Stage::Revise,
        Stage::RateDescribe,
        Stage::RateScore,
        Stage::Compare,
    ];
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Describe => "describe",
            Stage::Plan => "plan",
            Stage::Order => "order",
            Stage::Positions => "positions",
            Stage::Repair => "repair",
            Stage::Feedback => "feedback",
            Stage::Revise => "revise",
            Stage::RateDescribe => "rate-describe",
            Stage::RateScore => "rate-score",
            Stage::Compare => "compare",
        }
    }
    /// First line of the stage's user prompt.
    pub fn heading(self) -> String {
        format!("# Step: {}", self.name())
    }
    /// The stage a user prompt is for, read from its heading.
    pub fn of_prompt(text: &str) -> Option<Stage> {
        let first = text.lines().next()?.trim();
        let name = first.strip_prefix("# Step: ")?;
        Stage::ALL.into_iter().find(|s| s.name() == name.trim())
    }
}

/// JSON with one entry per line: a list's items, or an object's members, each
/// written compactly (a design or block set stays readable and costs few tokens).
pub fn json_lines(v: &serde_json::Value) -> String {
    let one = |x: &serde_json::Value| serde_json::to_string(x).expect("JSON serialises");
    match v {
        serde_json::Value::Array(items) => {
            let lines: Vec<String> = items.iter().map(|i| format!("  {}", one(i))).collect();
            format!("[\n{}\n]", lines.join(",\n"))
        }
        serde_json::Value::Object(m) => {
            let lines: Vec<String> = m
                .iter()
                .map(|(k, x)| {
                    format!(
                        "  {}: {}",
                        one(&serde_json::Value::String(k.clone())),
                        one(x)
                    )
                })
                .collect();
            format!("{{\n{}\n}}", lines.join(",\n"))
        }
        other => one(other),
    }
}

/// The system message of the design conversations: the world, and the answers to
/// what a model has to guess otherwise (which side is the front, what yaw 0 means,
/// whether faces may touch, whether friction holds, what the colours are for).
pub fn system_design() -> String {
    "You are a designer of small block structures that a robot arm builds on a table. \
All lengths are millimetres and all angles degrees. The table top is the plane z = 0 with x and y \
lying on it; keep the structure centred near x = 0, y = 0. The robot lowers the blocks one at a \
time in the order of your list, straight down, so each block comes to rest either on the table or \
on the highest earlier block under its footprint: you choose each block's x, y and yaw, and its \
height follows from the order. A structure is good when it clearly looks like the requested object \
and every block stays where it was put at every step of the build.\n\
Conventions: the viewer stands on the -y side, so the front view looks along +y with +x to the \
right and z up; the side of the object people should see (for an animal or a vehicle usually its \
profile, its length along x) faces -y. The side view looks along -x with +y to the right; the iso \
view looks down from the +x, -y side. A block's \
position is the centre of its footprint. At yaw 0 a block's written x dimension lies along world x \
and its y dimension along world y; yaw 90 swaps them. A block may rest face to face on the blocks \
under it, and blocks must never overlap. Blocks standing side by side should not touch: the robot \
places every block up to about 1 mm off and turned up to about 1 degree, so leave 2 to 5 mm \
between neighbours (a block that lands on its neighbour's edge tips), and keep every block's \
centre well inside what supports it. The simulation has gravity and friction \
(coefficient about 0.5 between blocks), so a block stays where it rests as long as its centre of \
mass is over what supports it; a design is safe when at every step a sideways push of 0.2 of a \
block's weight would neither tip nor slide it (its margin). Every picture shows the blocks in the colours you give them, and \
colour is a strong cue for a viewer: give each part the colour the real object has."
        .to_owned()
}

/// Step 1: a qualitative description of a block model of `target`. With `of`
/// (candidate k of n, n > 1) the model is told it is one of several independent
/// designers, so that the candidates differ.
pub fn describe(target: &str, of: Option<(usize, usize)>) -> String {
    let several = match of {
        Some((k, n)) if n > 1 => format!(
            "\nYou are designer {} of {n}, working independently on the same object; the best \
design will be chosen, so pick a clear and recognisable take of your own (a pose, a view, which \
features to stress) rather than the most obvious one.",
            k + 1
        ),
        _ => String::new(),
    };
    format!(
        "{}\nWe will build a block model of: \"{target}\".{several}\n\
Describe in one short paragraph (at most 120 words) what a simple model of it made of a few \
blocks should look like: the handful of parts that make it recognisable, their rough proportions, \
and how they sit relative to each other. Keep it small: about 5 to 15 blocks of a few centimetres. \
The blocks are plain cuboids and upright cylinders of a few fixed sizes (listed in the next step), \
each lowered from above onto the table or onto blocks under it: nothing can hang down or float, \
so every part needs support beneath it. Do not list blocks or numbers yet.",
        Stage::Describe.heading()
    )
}

/// Step 2: which blocks form which part. `blockset_json` is the block set in the
/// official format.
pub fn plan(blockset_json: &str) -> String {
    format!(
        "{}\nThese are the blocks you may use. For each kind: its shape, its dimensions in mm and \
how many exist (number_available):\n```json\n{blockset_json}\n```\n\
Plan the model. List the blocks you will use; for each give a short name for the part it forms \
(for example \"left front leg\"), its shape and dimensions, an RGBA colour with components from 0 \
to 1, and one line on why it is there. Rules: never use more blocks of a kind than exist; a \
cuboid's three dimensions may be written in any order to stand it on another face (x and y lie \
on the table, z is its height as placed); cylinders always stand upright; use only the sizes \
listed. Heights add up from the blocks you stack, so a block resting on two supports needs both \
to reach the same height.",
        Stage::Plan.heading()
    )
}

/// Step 3: build order and supports.
pub fn order() -> String {
    format!(
        "{}\nPut the planned blocks in build order, from the bottom up. For each block, in \
order, say what it rests on: the table, or which earlier blocks. A block can only rest on blocks \
that come before it. A block that sticks out over an edge must keep its centre over the blocks \
under it, or it will tip.",
        Stage::Order.heading()
    )
}

/// The format of a design answer, shared by positions, repair and feedback.
pub fn design_format() -> &'static str {
    "Answer with the whole design as one JSON list inside a ```json fenced block, in build order. \
Each item is an object with: \"name\" (string), \"shape\" (\"cuboid\" or \"cylinder\"), \
\"dimensions\" ({\"x\", \"y\", \"z\"} for a cuboid, {\"radius\", \"height\"} for a cylinder, mm), \
\"color\" ([r, g, b, a], each 0 to 1), \"position\" ({\"x\", \"y\"}: the block's centre in mm) and \
\"yaw\" (degrees about the vertical). Do not give z: it comes from the drop. Each block's \
dimensions must be those of an available kind (a cuboid's three numbers in any order). \
For example, one item could be:\n\
{\"name\": \"left wall\", \"shape\": \"cuboid\", \"dimensions\": {\"x\": 25, \"y\": 100, \"z\": 25}, \
\"color\": [0.2, 0.5, 0.8, 1], \"position\": {\"x\": -40, \"y\": 0}, \"yaw\": 0}"
}

/// Step 4: the design as a JSON list.
pub fn positions() -> String {
    format!(
        "{}\nNow give the exact design. Place the blocks so that each one rests where your \
order says: a block meant to sit on others must overlap them from above. {}",
        Stage::Positions.heading(),
        design_format()
    )
}

/// A repair request: `problems` are the lines of `InputError::to_feedback`.
pub fn repair(problems: &str) -> String {
    format!(
        "{}\nYour last answer could not be used as a design:\n{problems}\n\
Fix these problems and answer again with the whole corrected design, keeping what was fine. {}",
        Stage::Repair.heading(),
        design_format()
    )
}

/// What every correction prompt shows first, and what the static analysis adds.
#[derive(Clone, Debug)]
pub struct FeedbackContext {
    pub target: String,
    pub blockset_json: String,
    /// The current design with z, pretty JSON.
    pub design_json: String,
    /// Sentences from the static-equilibrium analysis (blox-equilibrium): blocks that
    /// cannot be balanced and which way they tip, weak blocks with their margin.
    pub static_notes: Vec<String>,
}

/// What the feedback prompt says about the failed check.
#[derive(Clone, Debug)]
pub struct FeedbackFacts {
    pub context: FeedbackContext,
    /// Index and name of the block whose addition made the structure unstable.
    pub added_index: usize,
    pub added_name: String,
    /// Index and name of the block that moved most.
    pub moved_index: usize,
    pub moved_name: String,
    pub displacement_mm: [f64; 3],
    pub rotation_deg: f64,
    pub final_tilt_deg: f64,
    pub final_yaw_deg: f64,
    /// Other blocks that moved past the limits: (name, distance mm, rotation deg).
    pub others: Vec<(String, f64, f64)>,
    pub max_displacement_mm: f64,
    pub max_rotation_deg: f64,
}

/// The weakest block of a design that stands: its static margin (load factor: the
/// sideways push, as a fraction of its weight, that upsets it) and which way.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WeakBlock {
    pub index: usize,
    pub name: String,
    pub margin: f64,
    /// "+x", "-x+y", ...; `None` when the analysis gives no direction.
    pub towards: Option<String>,
    /// Whether the push tips it over (else it slides).
    pub tips: bool,
    /// When the margin is least while the structure is being built, not in the
    /// finished design: the last block placed at that step (index, name).
    pub while_building: Option<(usize, String)>,
}

/// The first step at which jittered copies of a design fell.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JitterFall {
    /// Prefix size (the first `n` blocks) and the block added at that step.
    pub n: usize,
    pub block_index: usize,
    pub block_name: String,
    /// Copies in which that prefix fell, of `copies`.
    pub fell: u32,
    pub copies: u32,
}

/// What the fragile-design prompt says: a design that stands but is not robust.
#[derive(Clone, Debug)]
pub struct FragileFacts {
    pub context: FeedbackContext,
    /// The weakest block, when its margin is below `min_margin`.
    pub weak: Option<WeakBlock>,
    /// The first step that fell in the jittered copies, if any did.
    pub jitter: Option<JitterFall>,
    /// The block shown in red.
    pub highlight_name: String,
    /// The robustness test: least margin, shift (mm) and largest turn (deg).
    pub min_margin: f64,
    pub jitter_mm: f64,
    pub jitter_deg: f64,
}

fn direction_words(d: [f64; 3]) -> String {
    let mut parts = Vec::new();
    let axis = |v: f64, pos: &str, neg: &str| -> Option<String> {
        (v.abs() >= 1.0).then(|| format!("{:.0} mm {}", v.abs(), if v > 0.0 { pos } else { neg }))
    };
    parts.extend(axis(d[0], "toward +x", "toward -x"));
    parts.extend(axis(d[1], "toward +y", "toward -y"));
    parts.extend(axis(d[2], "up", "down"));
    if parts.is_empty() {
        "less than 1 mm in every direction".to_owned()
    } else {
        parts.join(", ")
    }
}

/// The frame every correction prompt shares: the target, the block set and the
/// design; `finding` (what the check found); the static notes; what the images
/// show; the request `ask`, and the answer format.
fn correction(c: &FeedbackContext, finding: &str, images: &str, ask: &str) -> String {
    let mut s = format!(
        "{}\nWe are building a block model of \"{}\" from these blocks:\n```json\n{}\n```\n\
This is the current design, in build order, with the height z (mm) each block's centre reached \
when it was dropped:\n```json\n{}\n```\n{finding}",
        Stage::Feedback.heading(),
        c.target,
        c.blockset_json,
        c.design_json,
    );
    if !c.static_notes.is_empty() {
        s.push_str("\nA static analysis of the contact forces adds:");
        for n in &c.static_notes {
            s.push_str(&format!("\n- {n}"));
        }
    }
    s.push_str(&format!("\n{images}\n{ask} {}", design_format()));
    s
}

/// A block as the prompts name it: by name, and by its place in the list counted
/// from 1 (a model asked whether "block 1" counted from 0 or 1).
fn block_ref(index: usize, name: &str) -> String {
    format!("block \"{name}\" (number {} in the list)", index + 1)
}

/// What the two side views show, with block `red` in red.
fn side_views(red: &str, before: &str) -> String {
    format!(
        "Image 1 is a side view looking along -x (y to the right, z up) and image 2 a side view \
looking along +y (x to the right, z up), both of the design{before}, with block \"{red}\" in red \
and the others white."
    )
}

/// A correction request after a failed stability check (fresh conversation).
pub fn feedback(f: &FeedbackFacts) -> String {
    let [dx, dy, dz] = f.displacement_mm;
    let mut finding = format!(
        "In the physics simulation it does not stand. When {} was added, {} \
moved by (x {dx:.1}, y {dy:.1}, z {dz:.1}) mm, that is {}, and turned by {:.1} degrees (it ended \
tilted {:.1} degrees from upright, at yaw {:.0} degrees). A block counts as unstable when it moves \
more than {:.0} mm or turns more than {:.1} degrees.",
        block_ref(f.added_index, &f.added_name),
        block_ref(f.moved_index, &f.moved_name),
        direction_words(f.displacement_mm),
        f.rotation_deg,
        f.final_tilt_deg,
        f.final_yaw_deg,
        f.max_displacement_mm,
        f.max_rotation_deg,
    );
    if !f.others.is_empty() {
        let list: Vec<String> = f
            .others
            .iter()
            .map(|(n, d, r)| format!("\"{n}\" ({d:.0} mm, {r:.0} degrees)"))
            .collect();
        finding.push_str(&format!(
            " Other blocks that moved too: {}.",
            list.join(", ")
        ));
    }
    let images = format!(
        "{} Image 3 shows the structure as it ended after the simulation, block \"{}\" again in red.",
        side_views(&f.moved_name, " before the simulation"),
        f.moved_name
    );
    let ask = format!(
        "Change the design so that every block stays put at every step of the build, while it \
still looks like {}.",
        with_article(&f.context.target)
    );
    correction(&f.context, &finding, &images, &ask)
}

/// A revision request for a design that stands but is fragile (fresh conversation).
pub fn fragile_feedback(f: &FragileFacts) -> String {
    let mut finding =
        "In the physics simulation it stands, but only just: a robot places every block \
a little off, and this design is not safe against that."
            .to_owned();
    if let Some(w) = &f.weak {
        let building = match &w.while_building {
            Some((i, _)) if *i == w.index => {
                " while the structure is being built (right after it is placed)".to_owned()
            }
            Some((i, name)) => format!(
                " while the structure is being built (once {} is placed)",
                block_ref(*i, name)
            ),
            None => String::new(),
        };
        let towards = w
            .towards
            .as_ref()
            .map_or(String::new(), |d| format!(" towards {d}"));
        let verb = if w.tips {
            "tips it over"
        } else {
            "makes it slide"
        };
        finding.push_str(&format!(
            " Block {} is the weakest{building}: its margin is only {m:.2}, that is, a sideways \
push of {m:.2} of its weight{towards} (or tilting the table by {:.1} degrees that way) {verb}. A \
robust design keeps every block's margin at {:.2} or more.",
            block_ref(w.index, &w.name).trim_start_matches("block "),
            w.margin.atan().to_degrees(),
            f.min_margin,
            m = w.margin,
        ));
    }
    if let Some(j) = &f.jitter {
        finding.push_str(&format!(
            " When every block lands {} mm off and turned by up to {} degrees, the first {} blocks \
do not stand: in {} of {} tries, something falls once {} is placed.",
            f.jitter_mm,
            f.jitter_deg,
            j.n,
            j.fell,
            j.copies,
            block_ref(j.block_index, &j.block_name)
        ));
    }
    let ask = format!(
        "Revise the design so that it keeps its look (the same parts, in the same places, as far as \
possible) but stands with room to spare: for example move the weak block's centre further in \
over what supports it, widen or lower its support, or weigh down its other end. It must still \
look like {}.",
        with_article(&f.context.target)
    );
    correction(
        &f.context,
        &finding,
        &side_views(&f.highlight_name, ""),
        &ask,
    )
}

/// What a look-and-revise request says: how a viewer who was not told the target
/// read the current design.
#[derive(Clone, Debug)]
pub struct LookFacts {
    pub target: String,
    /// The current design with z (see [`FeedbackContext::design_json`]).
    pub design_json: String,
    pub description: Option<String>,
    pub guesses: Vec<String>,
    /// Where the target is among the guesses (1 = first), if it is.
    pub target_rank: Option<usize>,
    pub score: Option<u8>,
    pub reason: Option<String>,
}

/// Look and revise: back in the design conversation, the two views of the current
/// design, what a viewer saw and guessed without knowing the target, the rating,
/// and a request for a revision that reads more clearly and keeps standing.
pub fn look_revise(f: &LookFacts) -> String {
    let a = with_article(&f.target);
    let mut s = format!(
        "{}\nThis is your current design, in build order, with the height z (mm) each block's \
centre reached when it was dropped:\n```json\n{}\n```\nIt stands. We showed it to a viewer who \
was not told what it is meant to be. {TWO_VIEWS}",
        Stage::Revise.heading(),
        f.design_json
    );
    if let Some(d) = &f.description {
        s.push_str(&format!("\nThey described it as: \"{d}\""));
    }
    if !f.guesses.is_empty() {
        let list: Vec<String> = f.guesses.iter().map(|g| format!("\"{g}\"")).collect();
        s.push_str(&format!(
            "\nTheir guesses, the most likely first: {}.",
            list.join(", ")
        ));
    }
    s.push_str(&match f.target_rank {
        Some(1) => format!(" {} was their first guess.", capitalised(&a)),
        Some(r) => format!(" {} was only their guess number {r}.", capitalised(&a)),
        None => format!(" {} was not among them.", capitalised(&a)),
    });
    if let Some(score) = f.score {
        s.push_str(&format!(
            "\nTold that it is meant to be {a}, they rated the resemblance {score} of 5"
        ));
        match &f.reason {
            Some(r) => s.push_str(&format!(": \"{r}\"")),
            None => s.push('.'),
        }
    }
    s.push_str(&format!(
        "\nRevise the design so that a viewer recognises {a} at first sight: change what made \
them think of something else, make the features that identify {a} clearer (their size, \
proportions, placement and colour), and keep the parts that already read well; you may add, \
remove or move blocks. The revision is checked as before: every block must rest on the table or \
on earlier blocks under it, with its centre well inside its support, and stand at every step of \
the build even when each block lands 1 mm off. {}",
        design_format()
    ));
    s
}

/// The line that goes with the reference picture (`design --image`) in a design
/// stage: `Attached` where the picture comes with the prompt (describe), `Above`
/// where it is earlier in the conversation (plan, order, positions), `Last` where
/// it is the last of the prompt's images (feedback rounds).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReferenceAt {
    Attached,
    Above,
    Last,
}

/// A design prompt with the reference picture's line appended (see [`ReferenceAt`]).
pub fn with_reference(prompt: String, at: ReferenceAt) -> String {
    let line = match at {
        ReferenceAt::Attached => {
            "The attached picture is the reference: make the model look like this, as seen from the \
front (its outline, its proportions, its colours)."
        }
        ReferenceAt::Above => {
            "Keep to the reference picture above: seen from the front, the model should match its \
outline, proportions and colours."
        }
        ReferenceAt::Last => {
            "The last image is the reference picture the design is to look like: keep its outline, \
proportions and colours."
        }
    };
    format!("{prompt}\n{line}")
}

/// Rating turn 2 with a reference picture (attached): how well the render matches it.
pub fn rate_match(target: &str) -> String {
    format!(
        "{}\nThe structure was meant to look like the attached reference picture (\"{target}\"). How \
well does the render match the reference picture? Use this scale:\n1 = nothing in common;\n2 \
= a faint hint, at most one feature fits;\n3 = some of its parts are there, but the whole \
does not read as the picture;\n4 = clearly the picture, with several of its parts, \
proportions or colours right;\n5 = unmistakably the picture: its outline, proportions and \
colours match.\nAnswer in JSON: {{\"rating\": <1 to 5>, \"reason\": \"...\"}}",
        Stage::RateScore.heading()
    )
}

/// A comparison with the reference picture as image 3.
pub fn compare_reference(target: &str) -> String {
    format!(
        "{}\nTwo block structures were built to look like the reference picture (\"{target}\"). \
Image 1 is design A, image 2 is design B and image 3 is the reference picture. Which design \
matches the reference picture better? Judge only the resemblance. Answer in JSON: \
{{\"better\": \"A\" or \"B\", \"reason\": \"...\"}}",
        Stage::Compare.heading()
    )
}

/// What the two pictures of a design are (rating and look-and-revise).
pub const TWO_VIEWS: &str = "Image 1 shows it from above at an angle (iso view) and image 2 \
straight from the front (front view, looking along +y, x to the right, z up).";

/// Rating turn 1: describe and guess, without the target, from two views.
pub fn rate_describe() -> String {
    format!(
        "{}\nThe images show one structure built from blocks. {TWO_VIEWS} Describe what you see in \
two or three sentences. Then give 10 guesses of what object it is meant to be, the most likely \
first. Answer in JSON: {{\"description\": \"...\", \"guesses\": [\"...\", ...]}}",
        Stage::RateDescribe.heading()
    )
}

/// Rating turn 2: the target and the rubric.
pub fn rate_score(target: &str) -> String {
    format!(
        "{}\nThe structure was meant to be: \"{target}\". How much does it resemble one? Use this \
scale:\n1 = no resemblance at all;\n2 = a faint hint, at most one feature fits;\n3 = some key \
features are there, but the whole does not read as one;\n4 = clearly meant as one, with several \
key features;\n5 = unmistakable: the key features and the overall proportions are right.\n\
Answer in JSON: {{\"rating\": <1 to 5>, \"reason\": \"...\"}}",
        Stage::RateScore.heading()
    )
}

/// A text stage answered with nothing.
pub fn empty_answer() -> String {
    format!(
        "{}\nYour answer was empty. Please answer the previous question.",
        Stage::Repair.heading()
    )
}

/// A reminder when a rating or comparison answer could not be read.
pub fn answer_again(what: &str) -> String {
    format!(
        "{}\nI could not read your answer. Reply with only the JSON object: {what}",
        Stage::Repair.heading()
    )
}

/// Knockout: which of two images (A first, then B) looks more like the target.
pub fn compare(target: &str) -> String {
    format!(
        "{}\nTwo block structures were built to look like \"{target}\". Image 1 is design A and \
image 2 is design B. Which one looks more like {}? Judge only the resemblance. Answer in \
JSON: {{\"better\": \"A\" or \"B\", \"reason\": \"...\"}}",
        Stage::Compare.heading(),
        with_article(target)
    )
}

/// "a giraffe", "an elephant" (a relayed model flagged "a elephant"); a phrase that
/// already starts with an article or a capital (a name) is left as it is.
pub fn with_article(target: &str) -> String {
    let t = target.trim();
    let first = t.split_whitespace().next().unwrap_or("").to_lowercase();
    if ["a", "an", "the"].contains(&first.as_str())
        || t.chars().next().is_some_and(char::is_uppercase)
    {
        return t.to_owned();
    }
    let vowel = t.chars().next().is_some_and(|c| "aeiouAEIOU".contains(c));
    format!("{} {t}", if vowel { "an" } else { "a" })
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headings_round_trip() {
        for s in [
            describe("x", None),
            look_revise(&look_facts()),
            plan("{}"),
            order(),
            positions(),
            repair("- p"),
            rate_describe(),
            rate_score("x"),
            compare("x"),
        ] {
            assert!(Stage::of_prompt(&s).is_some(), "{s}");
        }
        assert_eq!(Stage::of_prompt(&compare("x")), Some(Stage::Compare));
        assert_eq!(Stage::of_prompt("hello"), None);
    }

    #[test]
    fn json_lines_round_trip() {
        let v = serde_json::json!([{"a": 1, "b": [1, 2]}, {"c": "x"}]);
        let t = json_lines(&v);
        assert_eq!(t.lines().count(), 4);
        assert_eq!(serde_json::from_str::<serde_json::Value>(&t).unwrap(), v);
        let o = serde_json::json!({"k": {"shape": "cuboid"}, "j": 2});
        assert_eq!(
            serde_json::from_str::<serde_json::Value>(&json_lines(&o)).unwrap(),
            o
        );
    }

    fn context() -> FeedbackContext {
        FeedbackContext {
            target: "crane".into(),
            blockset_json: "{\"set\": 1}".into(),
            design_json: "[\"design\"]".into(),
            static_notes: vec!["block \"arm\" cannot be balanced".into()],
        }
    }

    /// Both kinds of feedback: the same frame (heading, set, design, notes, format),
    /// their own finding, images and request.
    #[test]
    fn both_feedback_prompts_share_the_frame() {
        let unstable = feedback(&FeedbackFacts {
            context: context(),
            added_index: 1,
            added_name: "arm".into(),
            moved_index: 1,
            moved_name: "arm".into(),
            displacement_mm: [30.0, 0.0, -40.0],
            rotation_deg: 80.0,
            final_tilt_deg: 80.0,
            final_yaw_deg: 0.0,
            others: Vec::new(),
            max_displacement_mm: 10.0,
            max_rotation_deg: 5.7,
        });
        let fragile = fragile_feedback(&FragileFacts {
            context: context(),
            weak: Some(WeakBlock {
                index: 2,
                name: "hook".into(),
                margin: 0.12,
                towards: Some("-y".into()),
                tips: false,
                while_building: Some((3, "boom".into())),
            }),
            jitter: Some(JitterFall {
                n: 3,
                block_index: 2,
                block_name: "hook".into(),
                fell: 1,
                copies: 4,
            }),
            highlight_name: "hook".into(),
            min_margin: 0.2,
            jitter_mm: 1.0,
            jitter_deg: 1.0,
        });
        for p in [&unstable, &fragile] {
            assert_eq!(Stage::of_prompt(p), Some(Stage::Feedback));
            assert!(p.contains("\"crane\"") && p.contains("[\"design\"]"), "{p}");
            assert!(
                p.contains("adds:\n- block \"arm\" cannot be balanced\n"),
                "{p}"
            );
            assert!(p.ends_with(design_format()), "{p}");
        }
        assert!(unstable.contains("does not stand") && unstable.contains("Image 3"));
        assert!(!fragile.contains("Image 3"));
        assert!(
            fragile.contains(
                "Block \"hook\" (number 3 in the list) is the weakest while the structure is being \
built (once block \"boom\" (number 4 in the list) is placed): its margin is only 0.12, that is, a sideways push of 0.12 of its weight \
towards -y (or tilting the table by 6.8 degrees that way) makes it slide."
            ),
            "{fragile}"
        );
        assert!(
            fragile.contains(
                "When every block lands 1 mm off and turned by up to 1 degrees, the first 3 blocks \
do not stand: in 1 of 4 tries, something falls once block \"hook\" (number 3 in the list) is \
placed."
            ),
            "{fragile}"
        );
        assert!(fragile.contains("with block \"hook\" in red"));
    }

    fn look_facts() -> LookFacts {
        LookFacts {
            target: "giraffe".into(),
            design_json: "[\"design\"]".into(),
            description: Some("A flat top on legs.".into()),
            guesses: vec!["table".into(), "giraffe".into()],
            target_rank: Some(2),
            score: Some(3),
            reason: None,
        }
    }

    /// The questions a capable model asked while designing (issue 15) are answered
    /// up front: the front and the views, yaw, touching faces, friction, colour.
    #[test]
    fn the_system_prompt_answers_the_models_questions() {
        let s = system_design();
        for needle in [
            "the viewer stands on the -y side, so the front view looks along +y with +x to the right and \
z up",
            "for an animal or a vehicle usually its profile, its length along x) faces -y",
            "At yaw 0 a block's written x dimension lies along world x and its y dimension along world \
y; yaw 90 swaps them.",
            "A block may rest face to face on the blocks under it, and blocks must never overlap.",
            "so leave 2 to 5 mm between neighbours (a block that lands on its neighbour's edge tips)",
            "The simulation has gravity and friction (coefficient about 0.5 between blocks)",
            "colour is a strong cue for a viewer",
            "a sideways push of 0.2 of a block's weight would neither tip nor slide it",
        ] {
            assert!(s.contains(needle), "{needle:?}");
        }
        // The friction the prompt states is the simulator's.
        assert_eq!(blox_sim::PhysicsParams::default().friction, 0.5);
    }

    /// Candidates are told they are one of several (so they differ); one alone is not.
    #[test]
    fn candidates_are_told_they_are_one_of_several() {
        assert!(
            describe("giraffe", Some((2, 10)))
                .contains("You are designer 3 of 10, working independently on the same object")
        );
        assert!(!describe("giraffe", Some((0, 1))).contains("designer"));
        assert!(describe("giraffe", None).contains("nothing can hang down or float"));
        assert_eq!(describe("g", None), describe("g", Some((0, 1))));
    }

    /// The rating sees two views and says which is which.
    #[test]
    fn the_rating_names_its_two_views() {
        let r = rate_describe();
        assert!(r.contains(
            "Image 1 shows it from above at an angle (iso view) and image 2 straight from the front"
        ));
        assert!(r.contains("10 guesses"));
    }

    #[test]
    fn look_revise_says_what_the_viewer_saw() {
        let p = look_revise(&look_facts());
        assert_eq!(Stage::of_prompt(&p), Some(Stage::Revise));
        for needle in [
            "They described it as: \"A flat top on legs.\"",
            "Their guesses, the most likely first: \"table\", \"giraffe\". A giraffe was only their \
guess number 2.",
            "they rated the resemblance 3 of 5.",
            "keep the parts that already read well",
            "you may add, remove or move blocks",
            "stand at every step of the build even when each block lands 1 mm off",
        ] {
            assert!(p.contains(needle), "{needle:?} in {p}");
        }
        assert!(p.ends_with(design_format()));
        let missing = look_revise(&LookFacts {
            target_rank: None,
            ..look_facts()
        });
        assert!(missing.contains("A giraffe was not among them."));
    }

    /// The staged prompts' key sentences: what each step asks for and the rules it
    /// states (the rest may be reworded freely).
    #[test]
    fn the_stage_prompts_state_their_rules() {
        let plan = plan("{\"set\": 1}");
        for needle in [
            "```json\n{\"set\": 1}\n```",
            "never use more blocks of a kind than exist",
            "a cuboid's three dimensions may be written in any order",
            "cylinders always stand upright",
            "a block resting on two supports needs both to reach the same height",
        ] {
            assert!(plan.contains(needle), "plan: {needle:?}");
        }
        assert!(order().contains("A block can only rest on blocks that come before it."));
        let positions = positions();
        assert!(positions.contains("a block meant to sit on others must overlap them from above"));
        assert!(positions.ends_with(design_format()));
        assert!(design_format().contains("Do not give z: it comes from the drop."));
        let repair = repair("- block 1: too big");
        assert!(repair.contains("could not be used as a design:\n- block 1: too big\n"));
        assert!(repair.ends_with(design_format()));
        let compare = compare("giraffe");
        assert!(compare.contains("Image 1 is design A and image 2 is design B."));
        assert!(compare.contains("Judge only the resemblance."));
        assert!(rate_score("giraffe").contains("5 = unmistakable"));
    }

    #[test]
    fn targets_get_their_article() {
        assert_eq!(with_article("giraffe"), "a giraffe");
        assert_eq!(with_article("elephant"), "an elephant");
        assert_eq!(with_article("the Eiffel Tower"), "the Eiffel Tower");
        assert_eq!(with_article("Eiffel Tower"), "Eiffel Tower");
        assert!(compare("elephant").contains("Which one looks more like an elephant?"));
    }

    #[test]
    fn direction_in_words() {
        assert_eq!(
            direction_words([12.0, -3.4, -20.0]),
            "12 mm toward +x, 3 mm toward -y, 20 mm down"
        );
        assert_eq!(
            direction_words([0.2, 0.0, 0.0]),
            "less than 1 mm in every direction"
        );
    }
}
