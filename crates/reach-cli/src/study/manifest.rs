//! `study.json`: what a study planned, written once and checked on every resume and merge.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::output::write_atomic;

use super::*;

/// The planned study, recorded as `study.json` so `merge` can check and finish it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StudyManifest {
    /// Which study.
    pub kind: StudyKind,
    /// Base scenario TOML.
    pub scenario: String,
    /// Where the base scenario came from.
    pub scenario_source: String,
    /// Run length actually used (after command-line overrides). Units: s.
    pub duration: f64,
    /// Filter-model element count per segment of the base scenario.
    pub filter_elements: Vec<usize>,
    /// Filter-model resolution each sensor type's runs used (elements per segment, as
    /// [`Scenario::filter_resolution`] states it): a default resolution follows the sensor
    /// type ([`crate::scenario::default_filter_elements`]).
    #[serde(default)]
    pub filter_resolution: std::collections::BTreeMap<String, String>,
    /// Run ids in plan order.
    pub runs: Vec<String>,
    /// The build that planned the study ([`crate::BUILD`]); empty in a `study.json` written
    /// before builds were recorded. Shards and resumed runs must come from the same build.
    #[serde(default)]
    pub reach_build: String,
}

impl StudyManifest {
    /// Whether `other` plans the same study: every field but `scenario_source`, which only
    /// says where the scenario was read from. Compared whole, the same file given as `x.toml`
    /// and `./x.toml`, or a copy at another path on another machine, was refused as "a
    /// different study" on resume and in `study merge`.
    pub fn same_study(&self, other: &StudyManifest) -> bool {
        // Destructured, so that a field added to the manifest is compared here too.
        let StudyManifest {
            kind,
            scenario,
            scenario_source: _,
            duration,
            filter_elements,
            filter_resolution,
            runs,
            reach_build,
        } = self;
        *kind == other.kind
            && same_scenario(scenario, &other.scenario)
            && *duration == other.duration
            && *filter_elements == other.filter_elements
            && *filter_resolution == other.filter_resolution
            && *runs == other.runs
            && *reach_build == other.reach_build
    }

    /// The build that planned it, for a message.
    pub fn build_name(&self) -> String {
        if self.reach_build.is_empty() {
            "a build of reach that did not record itself".to_string()
        } else {
            format!("reach {}", self.reach_build)
        }
    }
}

/// Whether two scenario texts are the same TOML document: the same file saved with CRLF line
/// ends, a trailing blank line or another comment plans the same runs, and compared as text it
/// was "a different study" on resume and in `study merge`.
pub(super) fn same_scenario(a: &str, b: &str) -> bool {
    a == b
        || matches!(
            (toml::from_str::<toml::Table>(a), toml::from_str::<toml::Table>(b)),
            (Ok(x), Ok(y)) if x == y
        )
}

pub(super) fn write_manifest(dir: &Path, manifest: &StudyManifest) -> Result<(), StudyError> {
    let path = dir.join("study.json");
    if path.exists() {
        let old = read_manifest(dir)?;
        if old.reach_build != manifest.reach_build {
            return Err(other_build(dir, &old, manifest));
        }
        if !old.same_study(manifest) {
            return Err(different_study(dir));
        }
        return Ok(());
    }
    let text = serde_json::to_string_pretty(manifest).expect("serialisable");
    write_atomic(&path, format!("{text}\n").as_bytes())?;
    Ok(())
}

pub(super) fn read_manifest(dir: &Path) -> Result<StudyManifest, StudyError> {
    // A file given as the directory fails to open `FILE/study.json` as "not a directory", an
    // I/O error of the machine's rather than the input's.
    if dir.exists() && !dir.is_dir() {
        return Err(no_study(dir));
    }
    let path = dir.join("study.json");
    // A FIFO there would block the read forever.
    if let Ok(m) = std::fs::metadata(&path)
        && !m.is_file()
    {
        return Err(not_a_regular_file(path, &m, "so it is no study manifest"));
    }
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(no_study(dir)),
        Err(e) => return Err(io_err(&path, e)),
    };
    serde_json::from_str(without_bom(&text)).map_err(|e| StudyError::Invalid {
        path,
        message: format!("not a study manifest: {e}"),
    })
}
