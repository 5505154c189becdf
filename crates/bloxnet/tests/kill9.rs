//! `kill -9` anywhere (issue 19, item 4): `bloxnet batch` (offline designer, two
//! letters) and `bloxnet eval constructability` (Table III, one trial) are each killed with
//! SIGKILL at 20 random moments and run again; every run that finishes must leave
//! the same results as an uninterrupted run, no temporary file, and only JSON
//! files that parse; right after each kill, every file in place must be whole
//! (JSON parses, PNG decodes: writes are atomic).
//!
//! The moments are drawn from a seeded generator, uniformly over the measured
//! duration of the uninterrupted run; the seed is printed (`BLOXNET_KILL_SEED=S`
//! replays a failure). A killed run is rerun, and the rerun may itself be killed:
//! a chain of kills on one folder ends with a run that finishes, which is compared
//! with the reference; then the folder starts over, until 20 kills have happened.
//!
//! "The same results" means: the same set of files; pictures and every other
//! non-text file byte for byte; JSON files (and `DONE` markers) equal once parsed,
//! without timings (keys `seconds`, `*_seconds` and `throughput`) and with durations in strings
//! ("fit 0.3 s") masked; Markdown equal with durations masked. `batch.json`
//! describes its own invocation, so an object finished by an earlier run counts as
//! done there (status `skipped` is read as `done`, the two counts are dropped).

mod support;

use blox_core::rng::SplitMix64;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use support::{bin, tmp_dir};

/// Quick to design (a few blocks each) and to build in the twin.
const OBJECTS: &[&str] = &["letter T", "letter L"];
const KILLS: usize = 20;

/// A file's content as compared (see the module doc).
#[derive(Debug, PartialEq)]
enum Content {
    Json(Value),
    Text(String),
    Bytes(Vec<u8>),
}

/// Durations written as `N s` or `N ms` become `# s`.
fn mask_durations(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    while i < b.len() {
        let starts_number = b[i].is_ascii_digit()
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.'));
        if !starts_number {
            let c = s[i..].chars().next().unwrap();
            out.push(c);
            i += c.len_utf8();
            continue;
        }
        let mut j = i;
        while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
            j += 1;
        }
        let unit = [" s", " ms"].iter().find(|u| s[j..].starts_with(*u));
        let ends = |k: usize| b.get(k).is_none_or(|c| !c.is_ascii_alphanumeric());
        match unit {
            Some(u) if ends(j + u.len()) => out.push('#'),
            _ => out.push_str(&s[i..j]),
        }
        i = j;
    }
    out
}

/// Drops timings and masks durations in strings, everywhere in `v`.
fn without_timings(v: Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.into_iter()
                .filter(|(k, _)| k != "seconds" && !k.ends_with("_seconds") && k != "throughput")
                .map(|(k, v)| (k, without_timings(v)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.into_iter().map(without_timings).collect()),
        Value::String(s) => Value::String(mask_durations(&s)),
        v => v,
    }
}

/// `batch.json` as any invocation that finished the same batch writes it.
fn as_whole_batch(mut v: Value) -> Value {
    if let Some(m) = v.as_object_mut() {
        m.remove("done");
        m.remove("skipped");
    }
    for row in v["rows"].as_array_mut().into_iter().flatten() {
        if row["status"] == "skipped" {
            row["status"] = "done".into();
            // A skipped row does not repeat what the earlier run counted.
            row["http_requests"] = Value::Null;
        }
    }
    v
}

/// Every file under `dir` (relative path -> content as compared). Panics on a
/// temporary file left behind or a JSON file that does not parse.
fn snapshot(dir: &Path) -> BTreeMap<String, Content> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<String, Content>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
                continue;
            }
            let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            assert!(
                !name.ends_with(".partial") && !name.ends_with(".tmp") && !name.starts_with('.'),
                "a temporary file is left: {rel}"
            );
            let bytes = std::fs::read(&p).unwrap();
            let content = if name.ends_with(".json") || name == "DONE" {
                let v: Value = serde_json::from_slice(&bytes)
                    .unwrap_or_else(|e| panic!("{rel} is not JSON: {e}"));
                let v = if rel == "batch.json" {
                    as_whole_batch(v)
                } else {
                    v
                };
                Content::Json(without_timings(v))
            } else if name.ends_with(".md") {
                Content::Text(mask_durations(&String::from_utf8(bytes).unwrap()))
            } else {
                Content::Bytes(bytes)
            };
            out.insert(rel, content);
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Asserts that `got` equals `want`, naming the first file that differs.
fn assert_same(what: &str, got: &BTreeMap<String, Content>, want: &BTreeMap<String, Content>) {
    let names = |m: &BTreeMap<String, Content>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(got), names(want), "{what}: not the same files");
    for (k, v) in want {
        assert!(
            got[k] == *v,
            "{what}: {k} differs:\n{:?}\nwanted\n{v:?}",
            got[k]
        );
    }
}

/// Runs `cmd` to the end and asserts that it succeeded.
fn run_through(mut cmd: Command) -> Duration {
    let t = Instant::now();
    let o = cmd.stdout(Stdio::null()).output().unwrap();
    assert!(
        o.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    t.elapsed()
}

/// Kills `command()` at random moments within `span`, rerunning (and again
/// killing) it until `KILLS` kills; every run that finishes on its own is compared
/// with `reference`, after which `reset` starts the folder over; after every kill
/// the files in place must be whole. Ends with a run that finishes, compared too.
/// Returns (runs compared, temporary files seen right after the kills).
fn kill_and_rerun(
    what: &str,
    rng: &mut SplitMix64,
    span: Duration,
    command: &dyn Fn() -> Command,
    folder: &Path,
    reference: &BTreeMap<String, Content>,
    reset: &dyn Fn(),
) -> (usize, usize) {
    let (mut kills, mut compared, mut leftovers) = (0, 0, 0);
    let mut moments = Vec::new();
    while kills < KILLS {
        let at = span.mul_f64((rng.next_u64() % 10_000) as f64 / 10_000.0);
        let mut child = command()
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let t = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break Some(s);
            }
            if t.elapsed() >= at {
                break None;
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        match status {
            // SIGKILL: nothing of the program runs after this.
            None => {
                child.kill().unwrap();
                child.wait().unwrap();
                kills += 1;
                moments.push(format!("{:.0}", at.as_secs_f64() * 1000.0));
                leftovers += assert_whole(folder);
            }
            Some(s) => {
                assert!(s.success(), "{what}: a rerun failed ({s})");
                assert_same(
                    &format!("{what}, after {kills} kills"),
                    &snapshot(folder),
                    reference,
                );
                compared += 1;
                reset();
            }
        }
    }
    run_through(command());
    assert_same(
        &format!("{what}, the last rerun"),
        &snapshot(folder),
        reference,
    );
    eprintln!("{what}: killed at (ms) {}", moments.join(" "));
    (compared + 1, leftovers)
}

/// Right after a kill: every file in place is whole (JSON parses, PNG decodes);
/// returns how many temporary files the killed run left (the rerun clears them).
fn assert_whole(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut temporary = 0;
    for p in entries.map(|e| e.unwrap().path()) {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            temporary += assert_whole(&p);
        } else if name.ends_with(".partial") {
            temporary += 1;
        } else if name.ends_with(".json") || name == "DONE" {
            let bytes = std::fs::read(&p).unwrap();
            if let Err(e) = serde_json::from_slice::<Value>(&bytes) {
                panic!("{p:?} is half written: {e}");
            }
        } else if name.ends_with(".png") {
            let bytes = std::fs::read(&p).unwrap();
            if let Err(e) = image::load_from_memory(&bytes) {
                panic!("{p:?} is half written: {e}");
            }
        }
    }
    temporary
}

/// Removes what `eval constructability` adds to a batch folder.
fn remove_eval(out: &Path) {
    for e in ["eval", "plots"] {
        let _ = std::fs::remove_dir_all(out.join(e));
    }
    for f in ["report.md", "report.json", "contact_sheet.png"] {
        let _ = std::fs::remove_file(out.join(f));
    }
}

#[test]
fn batch_and_constructability_killed_anywhere_finish_with_the_uninterrupted_results() {
    let started = Instant::now();
    let seed = std::env::var("BLOXNET_KILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
        });
    eprintln!("kill moments: BLOXNET_KILL_SEED={seed}");
    let mut rng = SplitMix64::new(seed);
    let dir = tmp_dir("kill9");
    let list = dir.join("objects.json");
    std::fs::write(&list, serde_json::to_string(OBJECTS).unwrap()).unwrap();
    // Every run uses this one folder, so paths written into reports are the same.
    let out: PathBuf = dir.join("batch");
    let batch = || {
        let mut c = bin();
        c.args(["batch", "--offline", "--json", "--objects"])
            .arg(&list)
            .arg("--out")
            .arg(&out);
        c
    };
    let constructability = || {
        let mut c = bin();
        // Table III only: Table II's reset takes most of the time and resumes alike.
        c.args([
            "eval",
            "constructability",
            "--trials",
            "1",
            "--tables",
            "iii",
            "--json",
        ])
        .arg(&out);
        c
    };

    // The references: uninterrupted runs.
    let batch_span = run_through(batch());
    let batch_ref = snapshot(&out);
    let eval_span = run_through(constructability());
    let eval_ref = snapshot(&out);
    let _ = std::fs::remove_dir_all(&out);
    eprintln!(
        "uninterrupted: batch {:.2} s, eval constructability {:.2} s",
        batch_span.as_secs_f64(),
        eval_span.as_secs_f64()
    );

    let reset_batch = || std::fs::remove_dir_all(&out).unwrap();
    let (b_runs, b_left) = kill_and_rerun(
        "batch",
        &mut rng,
        batch_span,
        &batch,
        &out,
        &batch_ref,
        &reset_batch,
    );
    // The batch folder is now the reference batch again: build on it.
    let reset_eval = || remove_eval(&out);
    let (e_runs, e_left) = kill_and_rerun(
        "eval constructability",
        &mut rng,
        eval_span,
        &constructability,
        &out,
        &eval_ref,
        &reset_eval,
    );
    eprintln!(
        "{KILLS} kills each; finished runs compared: batch {b_runs}, constructability {e_runs}; \
         temporary files found right after kills (then cleared): {}; {:.1} s in all",
        b_left + e_left,
        started.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
