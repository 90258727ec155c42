//! `bench worlds`: a family's worlds written as scenario files, with an index.
//!
//! `DIR/<family>-<seed>.toml` for each seed, and `DIR/worlds.json`: for each world its
//! name, seed, file, corridor width, obstacles (kind, near and far face) and whether the
//! way is closed, for tables per kind of world.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{Family, Obstacle, generate};

/// One world in `worlds.json`.
#[derive(Debug, Serialize)]
struct IndexEntry<'a> {
    name: &'a str,
    seed: u64,
    file: String,
    width_m: f64,
    closed: bool,
    set: &'static str,
    obstacles: &'a [Obstacle],
}

/// Which of the family's sets a seed is in.
fn set_of(family: &Family, seed: u64) -> &'static str {
    let within = |[first, last]: [u64; 2]| (first..=last).contains(&seed);
    if within(family.tuning_seeds) {
        "tuning"
    } else if within(family.evaluation_seeds) {
        "evaluation"
    } else {
        "other"
    }
}

/// A world or the index that cannot be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}", path.display())]
pub struct WriteError {
    /// The file or directory.
    pub path: PathBuf,
    /// The OS error.
    #[source]
    pub source: std::io::Error,
}

/// Writes the worlds of `family` for the seeds `first..=last` into `out` (made if need be);
/// the files written, the index last.
pub fn write_worlds(
    family: &Family,
    [first, last]: [u64; 2],
    out: &Path,
) -> Result<Vec<PathBuf>, WriteError> {
    let failed = |path: &Path, source: std::io::Error| WriteError {
        path: path.to_owned(),
        source,
    };
    std::fs::create_dir_all(out).map_err(|e| failed(out, e))?;
    let worlds: Vec<_> = (first..=last).map(|seed| generate(family, seed)).collect();
    let mut written = Vec::with_capacity(worlds.len() + 1);
    let mut index = Vec::with_capacity(worlds.len());
    for world in &worlds {
        let file = format!("{}.toml", world.name);
        let path = out.join(&file);
        std::fs::write(&path, world.to_scenario_toml()).map_err(|e| failed(&path, e))?;
        written.push(path);
        index.push(IndexEntry {
            name: &world.name,
            seed: world.seed,
            file,
            width_m: world.width_m,
            closed: world.closed(),
            set: set_of(family, world.seed),
            obstacles: &world.obstacles,
        });
    }
    let path = out.join("worlds.json");
    let json = serde_json::to_string_pretty(&index).map_err(|e| failed(&path, e.into()))?;
    std::fs::write(&path, json + "\n").map_err(|e| failed(&path, e))?;
    written.push(path);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn the_worlds_and_their_index_are_written_and_read_back() {
        let family = Family::load(
            &Path::new(
                &std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
            )
            .join("../worlds/corridors.toml"),
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let written = write_worlds(&family, [98, 101], dir.path()).unwrap();
        assert_eq!(written.len(), 5);
        for (path, seed) in written[..4].iter().zip(98..) {
            let scenario = Scenario::load(path).unwrap();
            assert_eq!(scenario.name, format!("corridors-{seed}"));
        }
        let index: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&written[4]).unwrap()).unwrap();
        let sets: Vec<&str> = index
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w["set"].as_str().unwrap())
            .collect();
        assert_eq!(sets, ["tuning", "tuning", "other", "other"]);
        assert_eq!(index[0]["file"], "corridors-98.toml");
    }
}
