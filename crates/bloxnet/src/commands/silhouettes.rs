//! `bloxnet silhouettes`: the silhouettes the offline designer can build from —
//! import a whole Iconify JSON set, list what a name finds, show one as a picture.
//!
//! Imported sets live in one folder (`--dir`; default `$BLOXNET_SILHOUETTES_DIR`,
//! else `$XDG_DATA_HOME/bloxnet/silhouettes`, else `~/.local/share/bloxnet/silhouettes`)
//! and are searched after the curated subset that ships with bloxnet.

use crate::error::CliError;
use blox_offline::library::{Library, Target};
use blox_offline::raster::{DEFAULT_LONG_SIDE_PX, silhouette_of};
use blox_offline::{IconSet, images};
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(clap::Subcommand)]
pub enum SilhouettesCommand {
    /// Add a whole Iconify JSON icon set (e.g. node_modules/@iconify-json/mdi/icons.json) to the sets the offline designer searches.
    Import {
        /// An Iconify JSON icon set.
        file: PathBuf,
        /// Folder of imported sets (default: see `bloxnet silhouettes --help`).
        #[arg(long)]
        dir: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// What a name finds (and close matches); without a name, every benchmark object and its silhouette.
    List {
        query: Option<String>,
        #[arg(long)]
        dir: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Rasterise the silhouette a name finds to a PNG; with --image, show what a picture is understood as.
    Show {
        #[arg(required_unless_present = "image")]
        name: Option<String>,
        /// A PNG or JPEG to understand as `design --image` does: OUT.png shows the
        /// picture beside the silhouette it becomes (background from the border,
        /// sketches closed and filled, specks and holes cleaned, colours kept).
        #[arg(long, value_name = "PICTURE", conflicts_with = "name")]
        image: Option<PathBuf>,
        /// PNG to write.
        #[arg(short, long)]
        out: PathBuf,
        #[arg(long)]
        dir: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

impl SilhouettesCommand {
    pub fn json(&self) -> bool {
        match self {
            SilhouettesCommand::Import { json, .. }
            | SilhouettesCommand::List { json, .. }
            | SilhouettesCommand::Show { json, .. } => *json,
        }
    }
}

/// The folder of imported sets (see the module doc).
pub fn default_dir() -> PathBuf {
    let env = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(d) = env("BLOXNET_SILHOUETTES_DIR") {
        return d;
    }
    if let Some(x) = env("XDG_DATA_HOME") {
        return x.join("bloxnet").join("silhouettes");
    }
    if let Some(h) = env("HOME") {
        return h
            .join(".local")
            .join("share")
            .join("bloxnet")
            .join("silhouettes");
    }
    PathBuf::from(".bloxnet-silhouettes")
}

/// The built-in library plus the imported sets of `dir` (or the default folder).
pub fn library(dir: Option<&Path>) -> Result<Library, CliError> {
    let d = dir.map(Path::to_path_buf).unwrap_or_else(default_dir);
    Library::with_imported(&d).map_err(CliError::usage)
}

fn source_of(lib: &Library, name: &str) -> String {
    match lib.resolve(name) {
        Ok(r) => match &r.target {
            Target::Text(_) => "block font".into(),
            Target::Picture(s) => s.attribution.source.clone(),
            Target::Icons(i) => {
                let alt = i.len() - 1;
                let extra = if alt > 0 {
                    format!(" (+{alt} more)")
                } else {
                    String::new()
                };
                format!(
                    "{} [{}]{extra}",
                    i[0].attribution.source, i[0].attribution.license
                )
            }
        },
        Err(_) => "none".into(),
    }
}

pub fn run(cmd: &SilhouettesCommand) -> Result<i32, CliError> {
    match cmd {
        SilhouettesCommand::Import { file, dir, json } => {
            let text = blox_core::json::read_text(file)?;
            let set = IconSet::from_json_str(&text, &file.display().to_string())
                .map_err(CliError::usage)?;
            // Refuse a set whose drawings cannot be read, before it is stored.
            let first = set.icons.keys().next().cloned().unwrap_or_default();
            if let Some(i) = set.get(&first) {
                silhouette_of(&i, &first, 64).map_err(|e| {
                    CliError::Usage(format!(
                        "{}: the icons cannot be drawn ({e})",
                        file.display()
                    ))
                })?;
            }
            let d = dir.clone().unwrap_or_else(default_dir);
            std::fs::create_dir_all(&d)
                .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", d.display())))?;
            let dest = d.join(format!("{}.json", set.prefix));
            std::fs::write(&dest, &text).map_err(|e| CliError::write(&dest, e))?;
            if *json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&json!({
                        "prefix": set.prefix, "icons": set.icons.len(), "aliases": set.aliases.len(),
                        "license": set.info.license, "author": set.info.author, "file": dest.display().to_string(),
                    }))
                    .unwrap()
                );
            } else {
                println!(
                    "imported {} icons ({} aliases) of {} ({}, by {}) into {}",
                    set.icons.len(),
                    set.aliases.len(),
                    set.info.name,
                    set.info.license,
                    set.info.author,
                    dest.display()
                );
            }
            Ok(0)
        }
        SilhouettesCommand::List { query, dir, json } => {
            let lib = library(dir.as_deref())?;
            match query {
                None => {
                    let rows: Vec<(String, String, String)> = lib
                        .objects
                        .iter()
                        .map(|o| (o.name.clone(), o.category.clone(), source_of(&lib, &o.name)))
                        .collect();
                    let covered = rows.iter().filter(|r| r.2 != "none").count();
                    if *json {
                        let list: Vec<_> = rows
                            .iter()
                            .map(|(n, c, s)| json!({"name": n, "category": c, "silhouette": s}))
                            .collect();
                        println!(
                            "{}",
                            serde_json::to_string_pretty(&json!({"objects": list, "covered": covered,
                                "imported_sets": lib.imported().iter().map(|s| &s.prefix).collect::<Vec<_>>()}))
                            .unwrap()
                        );
                    } else {
                        for (n, c, s) in &rows {
                            println!("{n:<24} {c:<13} {s}");
                        }
                        println!(
                            "{covered} of {} benchmark objects have a silhouette; imported sets: {}",
                            rows.len(),
                            if lib.imported().is_empty() {
                                "none".to_owned()
                            } else {
                                lib.imported()
                                    .iter()
                                    .map(|s| s.prefix.as_str())
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            }
                        );
                    }
                    Ok(0)
                }
                Some(q) => {
                    let found = lib.resolve(q);
                    let close = lib.close_matches(q, 10);
                    if *json {
                        let v = match &found {
                            Ok(r) => {
                                json!({"query": q, "found": source_of(&lib, q), "how": r.how, "close_matches": close})
                            }
                            Err(e) => {
                                json!({"query": q, "found": null, "error": e.message, "close_matches": close})
                            }
                        };
                        println!("{}", serde_json::to_string_pretty(&v).unwrap());
                    } else {
                        match &found {
                            Ok(r) => println!("{q}: {} ({})", source_of(&lib, q), r.how),
                            Err(e) => println!("{}", e.message),
                        }
                        if !close.is_empty() {
                            println!("close matches: {}", close.join(", "));
                        }
                    }
                    Ok(if found.is_ok() { 0 } else { 1 })
                }
            }
        }
        SilhouettesCommand::Show {
            image: Some(picture),
            out,
            json,
            ..
        } => show_picture(picture, out, *json),
        SilhouettesCommand::Show {
            name,
            out,
            dir,
            json,
            ..
        } => {
            let name = name.as_deref().unwrap_or_default();
            let lib = library(dir.as_deref())?;
            let r = lib.resolve(name).map_err(|e| CliError::Usage(e.message))?;
            let sil = match &r.target {
                Target::Text(t) => {
                    blox_offline::font::text_silhouette(t, name).map_err(CliError::usage)?
                }
                Target::Icons(i) => {
                    silhouette_of(&i[0], name, DEFAULT_LONG_SIDE_PX).map_err(CliError::usage)?
                }
                Target::Picture(s) => (**s).clone(),
            };
            std::fs::write(out, images::silhouette_png(&sil))
                .map_err(|e| CliError::write(out, e))?;
            let a = &sil.attribution;
            if *json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&json!({"name": name, "silhouette": a, "width_px": sil.width,
                        "height_px": sil.height, "fill": sil.fill(), "file": out.display().to_string()}))
                    .unwrap()
                );
            } else {
                println!(
                    "{name}: {} ({}, {}), {}x{} px, {:.0}% filled -> {}",
                    a.source,
                    a.license,
                    a.author,
                    sil.width,
                    sil.height,
                    100.0 * sil.fill(),
                    out.display()
                );
            }
            Ok(0)
        }
    }
}

/// `silhouettes show --image PICTURE -o OUT.png`: the picture beside what it is
/// understood as (bad pictures: exit 2 with what was seen and what to try).
fn show_picture(picture: &Path, out: &Path, json: bool) -> Result<i32, CliError> {
    let name = crate::commands::design::picture_name(picture);
    let p = blox_offline::read_picture(picture, &name).map_err(CliError::usage)?;
    std::fs::write(
        out,
        p.understood_png(blox_offline::picture::UNDERSTOOD_HEIGHT_PX),
    )
    .map_err(|e| CliError::write(out, e))?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({"picture": p.file, "sha256": p.sha256,
                "size_px": p.size_px, "understood": p.seen, "summary": p.seen.summary(),
                "fill": p.silhouette.fill(), "file": out.display().to_string()}))
            .unwrap()
        );
    } else {
        println!(
            "{}: {}, {:.0}% of its box filled -> {}",
            p.file,
            p.seen.summary(),
            100.0 * p.silhouette.fill(),
            out.display()
        );
    }
    Ok(0)
}
