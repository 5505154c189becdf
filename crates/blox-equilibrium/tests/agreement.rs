//! Agreement of the static-equilibrium verdict with the paper's simulator (PyBullet,
//! paper parameters) on the labelled fixtures: the 80 random designs of
//! fixtures/stability and the hand-made ones of fixtures/handmade. Prints the
//! confusion matrices over the clear prefixes (the class held in every PyBullet
//! variant) and every disagreement with the block that decided it; asserts at
//! least 98% on the clear prefixes of fixtures/stability, the figure the README
//! publishes.

use blox_core::Design;
use blox_equilibrium::{EquilibriumOptions, Verdict, check_equilibrium};
use blox_sim::{PhysicsParams, drop_design};
use serde_json::Value;
use std::path::PathBuf;

fn fixtures(set: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(set)
}

/// (file, per-prefix PyBullet stable, per-prefix class)
fn labels(set: &str) -> Vec<(String, Vec<bool>, Vec<String>)> {
    let text = std::fs::read_to_string(fixtures(set).join("labels.json")).expect("labels.json");
    let v: Value = serde_json::from_str(&text).unwrap();
    let mut out: Vec<_> = v
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, r)| {
            let stable = r["prefix_stable"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| b.as_bool().unwrap())
                .collect();
            let class = r["prefix_class"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_str().unwrap().to_owned())
                .collect();
            (k.clone(), stable, class)
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[derive(Default, Debug)]
struct Confusion {
    /// [label stable?][equilibrium stable?]
    m: [[usize; 2]; 2],
    failed: usize,
    marginal_agree: usize,
    marginal: usize,
    /// Programs solved, with and without the elastic certificate.
    programs: usize,
    programs_solver_only: usize,
}

impl Confusion {
    fn agree(&self) -> usize {
        self.m[0][0] + self.m[1][1]
    }
    fn total(&self) -> usize {
        self.m.iter().flatten().sum::<usize>() + self.failed
    }
    fn print(&self, title: &str) {
        println!("== {title}: clear prefixes ==");
        println!("                      equilibrium stable   equilibrium unstable");
        println!(
            "  PyBullet stable     {:>18}   {:>20}",
            self.m[1][1], self.m[1][0]
        );
        println!(
            "  PyBullet unstable   {:>18}   {:>20}",
            self.m[0][1], self.m[0][0]
        );
        println!(
            "  agreement {}/{} = {:.2}%  (solver failures: {}); marginal prefixes: {}/{} agree",
            self.agree(),
            self.total(),
            100.0 * self.agree() as f64 / self.total().max(1) as f64,
            self.failed,
            self.marginal_agree,
            self.marginal
        );
        println!(
            "  programs solved: {} with the elastic certificate, {} without",
            self.programs, self.programs_solver_only
        );
    }
}

fn run(set: &str) -> Confusion {
    let physics = PhysicsParams::default();
    let opts = EquilibriumOptions::default();
    // The elastic shortcut only ever accepts with a verified certificate: the verdicts
    // must be those of the optimiser alone.
    let solver_only = EquilibriumOptions {
        elastic_shortcut: false,
        ..EquilibriumOptions::default()
    };
    let mut c = Confusion::default();
    for (file, stable, class) in labels(set) {
        let mut d = Design::from_file(&fixtures(set).join(&file)).expect("fixture parses");
        drop_design(&mut d);
        let r = check_equilibrium(&d.blocks, &physics, &opts).expect("analysis runs");
        let s = check_equilibrium(&d.blocks, &physics, &solver_only).expect("analysis runs");
        assert_eq!(
            r.prefixes.iter().map(|p| p.verdict).collect::<Vec<_>>(),
            s.prefixes.iter().map(|p| p.verdict).collect::<Vec<_>>(),
            "{set}/{file}: same verdicts with and without the elastic shortcut"
        );
        c.programs += r.programs;
        c.programs_solver_only += s.programs;
        for (k, p) in r.prefixes.iter().enumerate() {
            let ours = match p.verdict {
                Verdict::Stable => Some(true),
                Verdict::Unstable => Some(false),
                Verdict::SolverFailed => None,
            };
            if class[k] == "marginal" {
                c.marginal += 1;
                c.marginal_agree += (ours == Some(stable[k])) as usize;
                continue;
            }
            match ours {
                None => {
                    c.failed += 1;
                    println!("  solver failure: {set}/{file} prefix {}", p.n);
                }
                Some(o) => {
                    c.m[stable[k] as usize][o as usize] += 1;
                    if o != stable[k] {
                        let who: Vec<String> = p
                            .unbalanced
                            .iter()
                            .map(|u| format!("{:?} (residual {:.3})", u.name, u.residual))
                            .collect();
                        println!(
                            "  disagreement: {set}/{file} prefix {} (newest {:?}): PyBullet {}, equilibrium {}{}",
                            p.n,
                            d.blocks[p.n - 1].name,
                            if stable[k] { "stable" } else { "unstable" },
                            if o { "stable" } else { "unstable" },
                            if who.is_empty() {
                                String::new()
                            } else {
                                format!(", unbalanced: {}", who.join(", "))
                            }
                        );
                    }
                }
            }
        }
    }
    c
}

#[test]
fn agrees_with_the_paper_simulator_on_clear_prefixes() {
    let random = run("stability");
    random.print("fixtures/stability (80 random designs)");
    let handmade = run("handmade");
    handmade.print("fixtures/handmade");
    assert_eq!(random.failed + handmade.failed, 0, "no solver failures");
    // The figure the README publishes is this measurement, and at least 98 %.
    let pct = 100.0 * random.agree() as f64 / random.total() as f64;
    assert!(
        pct >= 98.0,
        "{pct:.2}% agreement on the clear prefixes of fixtures/stability"
    );
    let readme = std::fs::read_to_string(fixtures("").join("../README.md")).expect("README.md");
    let published =
        format!("Static equilibrium agrees with PyBullet on {pct:.1} % of the clear prefixes");
    assert!(readme.contains(&published), "README lacks {published:?}");
}
