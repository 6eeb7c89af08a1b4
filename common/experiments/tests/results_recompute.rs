//! Every committed harness experiment under results/ recomputes from what is committed.
//!
//! For each committed `experiment.json` under results/ this copies the inputs of
//! `aura experiment summarise` into a fresh directory: experiment.json, trials.csv and, of
//! summary.json, only its `settings` (the base scenarios' budgets; summarise reads them from
//! the first trial's run directory, and the run directories are not committed, see
//! results/README.md). It summarises there and compares summary.json, summary.md and every
//! picture byte for byte with the committed files; a file summarise writes that is not
//! committed fails too.
use std::path::{Path, PathBuf};

fn results_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results")
}

/// The harness experiments committed under results/: the folders with an experiment.json,
/// one or two levels down (results/cost/recheck-car-sst is one inside another).
fn experiments() -> Vec<PathBuf> {
    let subdirs = |d: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(d)
            .expect("readable")
            .map(|e| e.expect("a directory entry").path())
            .filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n != "runs"))
            .collect()
    };
    let mut dirs: Vec<PathBuf> = subdirs(&results_dir())
        .into_iter()
        .flat_map(|d| {
            let mut v = subdirs(&d);
            v.push(d);
            v
        })
        .filter(|p| p.join("experiment.json").is_file())
        .collect();
    dirs.sort();
    dirs
}

/// The files summarise writes, as committed: summary.json, summary.md and the pictures.
fn outputs(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("readable")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n == "summary.json" || n == "summary.md" || n.ends_with(".svg"))
        .collect();
    names.sort();
    names
}

#[test]
fn every_committed_summary_recomputes_from_committed_data() {
    let experiments = experiments();
    assert!(experiments.len() >= 7, "expected the committed harness experiments, found {experiments:?}");
    let scratch = std::env::temp_dir().join(format!("aura-results-recompute-{}", std::process::id()));
    let mut failures = Vec::new();
    for dir in &experiments {
        let name = dir.strip_prefix(results_dir()).expect("under results/").to_string_lossy().into_owned();
        let copy = scratch.join(&name);
        std::fs::create_dir_all(&copy).expect("scratch directory");
        for f in ["experiment.json", "trials.csv"] {
            std::fs::copy(dir.join(f), copy.join(f)).expect("copy an input");
        }
        // Only the `settings` of the committed summary.json (the scenarios' budgets, which
        // summarise takes from the first trial's run directory and, where that is gone, from
        // the summary it replaces); everything else in it is recomputed from trials.csv.
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("summary.json")).expect("a committed summary.json"))
                .expect("summary.json parses");
        let settings = serde_json::json!({ "settings": summary["settings"] });
        std::fs::write(copy.join("summary.json"), settings.to_string()).expect("write the settings");
        aura_experiments::harness::summarise_existing(&copy)
            .unwrap_or_else(|e| panic!("{name}: summarise failed: {e}"));
        let committed = outputs(dir);
        assert!(committed.iter().any(|n| n == "summary.json"), "{name}: no committed summary.json");
        for file in &committed {
            let want = std::fs::read(dir.join(file)).expect("committed output");
            let got = std::fs::read(copy.join(file)).unwrap_or_default();
            if want != got {
                failures.push(format!(
                    "{name}/{file}: recomputed differs from the committed file ({} vs {} bytes)",
                    got.len(),
                    want.len()
                ));
            }
        }
        for file in outputs(&copy) {
            if !committed.contains(&file) {
                failures.push(format!("{name}/{file}: summarise writes it and it is not committed"));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
