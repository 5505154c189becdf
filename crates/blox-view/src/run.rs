//! A run folder as the web viewer shows it.
//!
//! Phase I writes `report.json`, `candidates/K/{design.json, iso.png, ...}` and
//! `best/design.json` (docs/phase1.md). Phase II outputs are picked up from
//! `RUN_DIR/redesign/` when present: `report.json`, `before_after_iso.png`,
//! `redesigned.json`, `robustness_before.json`, `robustness_after.json`, i.e. what
//! `bloxnet redesign RUN/best/design.json -o RUN/redesign/redesigned.json --report
//! RUN/redesign --robustness-trials N` writes.
//!
//! `report.json` is read as plain JSON, field by field, so the viewer keeps working
//! on a run that is still going (status "running") and on older or newer reports:
//! a missing field is shown as unknown, never an error.

use crate::error::ViewError;
use crate::parts::unique_names;
use blox_core::Design;
use serde_json::{Value, json};
use std::path::{Component, Path, PathBuf};

/// A run folder opened for viewing.
#[derive(Clone, Debug)]
pub struct RunFolderView {
    root: PathBuf,
}

/// Which design the 3D view asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Which {
    Best,
    Candidate(usize),
    Redesigned,
}

impl Which {
    /// From the API's query: `candidate=K`, `which=best` or `which=redesigned`.
    pub fn from_query(query: &str) -> Option<Which> {
        let mut out = Which::Best;
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            out = match (k, v) {
                ("candidate", v) => Which::Candidate(v.parse().ok()?),
                ("which", "best") => Which::Best,
                ("which", "redesigned") => Which::Redesigned,
                _ => return None,
            };
        }
        Some(out)
    }
}

fn read_json(path: &Path) -> Option<Value> {
    let text = blox_core::json::read_text(path).ok()?;
    serde_json::from_str(&text).ok()
}

impl RunFolderView {
    /// Opens `dir`; it must be a folder with a readable `report.json` holding a
    /// `candidates` list (what `bloxnet design --out DIR` writes).
    pub fn open(dir: &Path) -> Result<RunFolderView, ViewError> {
        let not = |why: String| ViewError::NotARun {
            path: dir.to_path_buf(),
            why,
        };
        let hint = "make one with `bloxnet design WORD --out DIR`";
        if !dir.is_dir() {
            return Err(not(if dir.exists() {
                format!("it is not a folder ({hint})")
            } else {
                format!("no such folder ({hint})")
            }));
        }
        let report = dir.join("report.json");
        let text = blox_core::json::read_text(&report).map_err(|e| {
            let why = e
                .problems
                .first()
                .map(|p| p.message.clone())
                .unwrap_or_default();
            not(format!("report.json: {why} ({hint})"))
        })?;
        let v: Value = serde_json::from_str(&text)
            .map_err(|e| not(format!("report.json is not valid JSON: {e}")))?;
        if !v.get("candidates").is_some_and(Value::is_array) {
            return Err(not(
                "report.json has no \"candidates\" list (it is not a Phase I run report)".into(),
            ));
        }
        let root = dir
            .canonicalize()
            .map_err(|e| ViewError::io("cannot resolve", dir, e))?;
        Ok(RunFolderView { root })
    }

    /// The run folder (canonical path).
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The file at `rel` (a URL path below `/files/`, already percent-decoded) if it
    /// lies inside the run folder. `..`, absolute paths, backslashes, NUL bytes and
    /// symbolic links that lead outside are all refused ([`ViewError::OutsideRun`]);
    /// a path that is simply missing is [`ViewError::NoSuchFile`].
    pub fn resolve(&self, rel: &str) -> Result<PathBuf, ViewError> {
        let outside = || ViewError::OutsideRun(rel.to_owned());
        let missing = || ViewError::NoSuchFile(rel.to_owned());
        if rel.is_empty() || rel.contains('\0') || rel.contains('\\') || rel.starts_with('/') {
            return Err(outside());
        }
        let p = Path::new(rel);
        if !p.components().all(|c| matches!(c, Component::Normal(_))) {
            return Err(outside());
        }
        let full = self.root.join(p);
        // Whatever the reason it cannot be followed, there is no file to serve there.
        let canon = full.canonicalize().map_err(|_| missing())?;
        if !canon.starts_with(&self.root) {
            return Err(outside());
        }
        if canon.is_file() {
            Ok(canon)
        } else {
            Err(missing())
        }
    }

    fn report(&self) -> Value {
        read_json(&self.root.join("report.json")).unwrap_or(Value::Null)
    }

    /// URL of a run file if it exists.
    fn file_url(&self, rel: &str) -> Value {
        if self.root.join(rel).is_file() {
            Value::String(format!("/files/{rel}"))
        } else {
            Value::Null
        }
    }

    /// The design file of `which`, relative to the run folder.
    pub fn design_path(&self, which: &Which) -> String {
        match which {
            Which::Best => self
                .report()
                .pointer("/best/design")
                .and_then(Value::as_str)
                .filter(|p| self.resolve(p).is_ok())
                .unwrap_or("best/design.json")
                .to_owned(),
            Which::Candidate(k) => format!("candidates/{k}/design.json"),
            Which::Redesigned => "redesign/redesigned.json".into(),
        }
    }

    /// The design of `which`, dropped into place (resting poses from
    /// [`blox_sim::drop_design`]) and its landings, or `None` if it is missing or
    /// unreadable.
    pub fn design(&self, which: &Which) -> Option<(Design, Vec<blox_sim::Landing>)> {
        let path = self.resolve(&self.design_path(which)).ok()?;
        let mut d = Design::from_file(&path).ok()?;
        let landings = blox_sim::drop_design(&mut d);
        Some((d, landings))
    }

    /// `/api/design`: the blocks of a design with resting poses, in build order.
    pub fn design_json(&self, which: &Which) -> Option<Value> {
        let (d, landings) = self.design(which)?;
        Some(design_value(&d, &landings, &self.design_path(which)))
    }

    /// `/api/run`: everything the page shows, in one request.
    pub fn summary(&self) -> Value {
        let r = self.report();
        let best_k = r.pointer("/best/candidate").and_then(Value::as_u64);
        let candidates: Vec<Value> = r
            .get("candidates")
            .and_then(Value::as_array)
            .map(|a| a.as_slice())
            .unwrap_or_default()
            .iter()
            .map(|c| {
                let k = c.get("index").and_then(Value::as_u64).unwrap_or(0);
                let st = c.get("stability").unwrap_or(&Value::Null);
                let rating = c.get("rating").unwrap_or(&Value::Null);
                json!({
                    "index": k,
                    "status": c.get("status"),
                    "failure": c.get("failure"),
                    "chosen": best_k == Some(k),
                    "blocks": st.get("blocks"),
                    "stable": st.get("stable"),
                    "first_unstable": st.get("first_unstable"),
                    "worst_block": st.get("worst_block"),
                    "max_disp_mm": st.get("max_disp_mm"),
                    "max_rot_rad": st.get("max_rot_rad"),
                    "badness": st.get("badness"),
                    "rating": rating.get("score"),
                    "rating_error": rating.get("error"),
                    "guesses": rating.get("guesses"),
                    "target_in_guesses": rating.get("target_in_guesses"),
                    "repairs": c.get("repairs"),
                    "feedback_rounds": c.get("feedback").and_then(Value::as_array).map(Vec::len),
                    "iso": self.file_url(&format!("candidates/{k}/iso.png")),
                    "after": self.file_url(&format!("candidates/{k}/after.png")),
                    "design": self.file_url(&format!("candidates/{k}/design.json")),
                    "transcript": self.file_url(&format!("candidates/{k}/transcript.md")),
                })
            })
            .collect();
        let best = self.design_json(&Which::Best);
        json!({
            "run": {
                "folder": self.root.file_name().map(|n| n.to_string_lossy().into_owned()),
                "target": r.get("target"),
                "status": r.get("status"),
                "designer": r.get("designer"),
                "model": r.get("model"),
                "seed": r.get("seed"),
                "candidates_requested": r.get("candidates_requested"),
                "totals": r.get("totals"),
                "failures": r.get("failures"),
                "report_md": self.file_url("report.md"),
            },
            "candidates": candidates,
            "best": {
                "candidate": best_k,
                "stable": r.pointer("/best/stable"),
                "rating": r.pointer("/best/rating"),
                "iso": self.file_url("best/iso.png"),
                "design": best,
                "glb": "/api/design.glb?which=best",
            },
            "redesign": self.redesign(),
        })
    }

    /// Phase II outputs in `redesign/`, or null.
    fn redesign(&self) -> Value {
        let dir = self.root.join("redesign");
        let report = read_json(&dir.join("report.json"));
        let rb = read_json(&dir.join("robustness_before.json"));
        let ra = read_json(&dir.join("robustness_after.json"));
        let after = self.design_json(&Which::Redesigned);
        if report.is_none() && after.is_none() && rb.is_none() {
            return Value::Null;
        }
        let rep = report.unwrap_or(Value::Null);
        let stab = |s: &Value| json!({"stable": s.get("stable"), "first_unstable": s.get("first_unstable")});
        let metrics = |r: &Option<Value>, short: Option<&Value>| -> Value {
            // The full robustness report when present, else report.json's summary.
            let src = r.as_ref().or(short.filter(|v| !v.is_null()));
            match src {
                None => Value::Null,
                Some(v) => json!({
                    "placed_correct_pct": v.get("placed_correct_pct"),
                    "end_state_pct": v.get("end_state_pct"),
                    "completion_pct": v.get("completion_pct"),
                    "trials": v.pointer("/params/trials").or(v.get("trials")),
                    "seed": v.get("seed"),
                }),
            }
        };
        json!({
            "image": self.file_url("redesign/before_after_iso.png"),
            "blocks_moved": rep.get("blocks_moved"),
            "mean_move_of_moved_mm": rep.get("mean_move_of_moved_mm"),
            "max_move_mm": rep.get("max_move_mm"),
            "before": rep.get("before").map(stab),
            "after": rep.get("after").map(stab),
            "moves": rep.get("blocks").and_then(Value::as_array).map(|bs| bs.iter().map(|b| json!({
                "index": b.get("index"), "name": b.get("name"),
                "move_mm": b.get("move_distance_mm"), "status": b.get("status"),
            })).collect::<Vec<_>>()),
            "robustness": {
                "before": metrics(&rb, rep.pointer("/robustness/before")),
                "after": metrics(&ra, rep.pointer("/robustness/after")),
            },
            "design": after,
            "glb": "/api/design.glb?which=redesigned",
        })
    }
}

/// The page's form of a dropped design: blocks with resting poses and supports.
pub fn design_value(d: &Design, landings: &[blox_sim::Landing], source: &str) -> Value {
    let names = unique_names(d);
    let blocks: Vec<Value> = d
        .blocks
        .iter()
        .enumerate()
        .map(|(i, b)| {
            json!({
                "index": i,
                "name": names[i],
                "type": b.block_type,
                "shape": b.dimensions.shape().as_str(),
                "dimensions": b.dimensions,
                "color": b.color,
                "position": {"x": b.position.x, "y": b.position.y, "z": b.z()},
                "yaw": b.yaw,
                "supports": landings.get(i).map(|l| l.supports.clone()).unwrap_or_default(),
            })
        })
        .collect();
    json!({
        "name": d.name,
        "source": source,
        "block_count": d.blocks.len(),
        "blocks": blocks,
    })
}
