//! rs-train's three parts and the one way their imports run (docs/architecture.md): the
//! report reads files only, the experiment never calls into the report, and neither knows the
//! command line's dispatch.

use std::path::{Path, PathBuf};

/// Every `.rs` file under `src/<dir>` with its text.
fn sources(dir: &str) -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src").join(dir);
    let mut out = Vec::new();
    let mut stack = vec![root];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let text = std::fs::read_to_string(&p).unwrap();
                out.push((p, text));
            }
        }
    }
    assert!(!out.is_empty(), "no sources under src/{dir}");
    out
}

/// The code of a file, without its comments (doc links may name any module).
fn code(text: &str) -> String {
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The paths of `forbidden` that a part's code names, as "file: path".
fn named(dir: &str, forbidden: &[&str]) -> Vec<String> {
    let mut found = Vec::new();
    for (p, text) in sources(dir) {
        let code = code(&text);
        for f in forbidden {
            if code.contains(f) {
                found.push(format!("{}: {f}", p.display()));
            }
        }
    }
    found
}

#[test]
fn the_report_reads_files_and_trains_tests_and_loads_nothing() {
    let found = named(
        "report",
        &[
            "crate::run_dir",
            "crate::checkpoint",
            "crate::checkpoint_eval",
            "crate::experiment::stages",
            "crate::experiment::truth",
            "crate::commands",
            "PopulationOps",
            "PopulationBackend",
            "WithBackend",
            "Autodiff",
            "evaluate_",
            "load_actor",
            "burn::",
        ],
    );
    assert!(
        found.is_empty(),
        "the report names training code: {found:#?}"
    );
}

#[test]
fn the_experiment_never_calls_into_the_report_or_the_commands() {
    let found = named(
        "experiment",
        &["crate::report", "report::", "crate::commands"],
    );
    assert!(
        found.is_empty(),
        "the experiment names a part above it: {found:#?}"
    );
}

#[test]
fn the_training_layer_knows_no_part_above_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut found = Vec::new();
    for file in [
        "run_dir.rs",
        "checkpoint.rs",
        "checkpoint_eval.rs",
        "config.rs",
        "run_files.rs",
        "files.rs",
        "shell.rs",
    ] {
        let text = std::fs::read_to_string(root.join(file)).unwrap();
        for f in ["crate::commands", "crate::experiment", "crate::report"] {
            if code(&text).contains(f) {
                found.push(format!("{file}: {f}"));
            }
        }
    }
    assert!(
        found.is_empty(),
        "the training layer names a part above it: {found:#?}"
    );
}
