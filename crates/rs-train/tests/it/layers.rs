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

/// Every file a command reads goes through the guarded readers (`files::read_input`,
/// `files::read_user_file`, `files::open_regular`; rs-agent's `checkpoint::atomic::read_file`):
/// regular files only, a size cap per kind. A direct read anywhere else would hang on a FIFO
/// or read a link to /dev/zero without end.
#[test]
fn every_file_is_read_through_the_guarded_readers() {
    let direct = [
        "fs::read(",
        "fs::read_to_string(",
        "File::open(",
        "from_path(",
        "read_to_end(",
    ];
    let mut found = Vec::new();
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for (krate, allowed) in [
        ("rs-train", &["src/files.rs"][..]),
        ("rs-agent", &["src/checkpoint/atomic.rs"][..]),
    ] {
        let root = crates.join(krate);
        let mut stack = vec![root.join("src")];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                    continue;
                }
                let rel = p
                    .strip_prefix(&root)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                if p.extension().is_none_or(|x| x != "rs") || allowed.contains(&rel.as_str()) {
                    continue;
                }
                let text = std::fs::read_to_string(&p).unwrap();
                // unit tests read what they wrote
                let text = text.split("#[cfg(test)]").next().unwrap_or("");
                for (i, line) in code(text).lines().enumerate() {
                    // the machine's description reads /proc, which is no input of a command
                    if direct.iter().any(|d| line.contains(d)) && !line.contains("\"/proc/") {
                        found.push(format!("{krate}/{rel}:{}: {}", i + 1, line.trim()));
                    }
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "files read around the guarded readers: {found:#?}"
    );
}
