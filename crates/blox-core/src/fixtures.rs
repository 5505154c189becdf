//! The labelled fixture sets of this repository (`fixtures/<set>/labels.json`: each
//! design file's per-prefix labels from the paper's simulator), for benches,
//! examples and tests: which designs of a set are large enough to time.

use crate::error::{InputError, Problem};
use std::path::{Path, PathBuf};

/// The designs of the labelled set in `dir` with at least `min_prefixes` labelled
/// prefixes (blocks), by file name in order. E.g. the 9- and 10-block designs of
/// fixtures/stability that the speed figures of issue 18 are measured on.
pub fn labelled_designs(dir: &Path, min_prefixes: usize) -> Result<Vec<PathBuf>, InputError> {
    let mut names: Vec<String> = crate::json::from_file(&dir.join("labels.json"), |v| {
        let labels = v
            .as_object()
            .ok_or_else(|| vec![Problem::new("labels.json is not an object")])?;
        Ok(labels
            .iter()
            .filter(|(_, l)| {
                l["prefix_stable"]
                    .as_array()
                    .is_some_and(|p| p.len() >= min_prefixes)
            })
            .map(|(name, _)| name.clone())
            .collect())
    })?;
    names.sort();
    Ok(names.into_iter().map(|n| dir.join(n)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_large_designs_of_the_stability_set() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/stability");
        let large = labelled_designs(&dir, 9).unwrap();
        // The 20 random designs of 9-10 blocks that issue 18's speed figures use.
        assert_eq!(large.len(), 20);
        assert!(large.windows(2).all(|w| w[0] < w[1]));
        for path in &large {
            let d = crate::Design::from_file(path).unwrap();
            assert!(d.blocks.len() >= 9, "{}", path.display());
        }
        let all = labelled_designs(&dir, 0).unwrap();
        assert!(all.len() > large.len());
        assert!(labelled_designs(&dir.join("missing"), 9).is_err());
    }
}
