//! The one way imports run (docs/architecture.md). Between crates Cargo enforces it; the
//! manifests are checked here to keep saying it (the report, in rs-report, builds without
//! Burn). Inside rs-train, which Cargo cannot see: the experiment engine never calls into the
//! report or the commands, and the training layer knows no part above it.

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
            } else if p.extension().is_some_and(|x| x == "rs") && !is_unit_tests(&p) {
                let text = std::fs::read_to_string(&p).unwrap();
                out.push((p, text));
            }
        }
    }
    assert!(!out.is_empty(), "no sources under src/{dir}");
    out
}

/// A module's unit tests, kept in a file of their own (`foo/tests.rs` beside `foo.rs`).
fn is_unit_tests(p: &Path) -> bool {
    p.file_name().is_some_and(|n| n == "tests.rs")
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

/// The `[dependencies]` of a workspace crate's manifest, by name.
fn dependencies(krate: &str) -> Vec<String> {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(krate)
        .join("Cargo.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let mut in_deps = false;
    let mut names = Vec::new();
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            in_deps = line == "[dependencies]";
        } else if in_deps && !line.is_empty() && !line.starts_with('#') {
            let name = line.split(['=', '.', ' ']).next().unwrap_or("");
            names.push(name.to_string());
        }
    }
    assert!(
        !names.is_empty(),
        "{}: no [dependencies]",
        manifest.display()
    );
    names
}

/// Cargo enforces the direction between crates once the manifests say it; this keeps the
/// manifests saying it: rs-envs, rs-settings and rs-report (the report: statistics, claims,
/// plots, run files) never depend on Burn, rs-agent or rs-train, and rs-agent never on
/// rs-report or rs-train.
#[test]
fn the_report_and_the_settings_build_without_burn() {
    let mut found = Vec::new();
    for (krate, forbidden) in [
        (
            "rs-envs",
            &[
                "burn",
                "burn-rl",
                "rs-settings",
                "rs-agent",
                "rs-report",
                "rs-train",
            ][..],
        ),
        (
            "rs-settings",
            &["burn", "burn-rl", "rs-agent", "rs-report", "rs-train"][..],
        ),
        (
            "rs-report",
            &["burn", "burn-rl", "rs-agent", "rs-train"][..],
        ),
        ("rs-agent", &["rs-report", "rs-train"][..]),
    ] {
        let deps = dependencies(krate);
        for f in forbidden {
            if deps.iter().any(|d| d == f) {
                found.push(format!("{krate} depends on {f}"));
            }
        }
    }
    assert!(
        found.is_empty(),
        "a dependency against the direction: {found:#?}"
    );
    assert!(dependencies("rs-report").iter().any(|d| d == "rs-settings"));
}

/// Whether the code of `file` names `report::` other than as the crate `rs_report::`.
fn names_the_report(file: &str) -> bool {
    let text = code(&std::fs::read_to_string(file).unwrap());
    text.match_indices("report::")
        .any(|(i, _)| !text[..i].ends_with("rs_"))
}

#[test]
fn the_experiment_never_calls_into_the_report_the_commands_or_the_flags() {
    // `rs_report::experiment` is the plan, below the report; `report::` anywhere else (a
    // grouped `use crate::{report::…}`) is the report
    let found: Vec<String> = named(
        "experiment",
        &[
            "crate::report",
            "report::",
            "crate::commands",
            "crate::args",
        ],
    )
    .into_iter()
    .filter(|f| !f.ends_with(": report::") || names_the_report(f.split(": ").next().unwrap()))
    .collect();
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
        "shell.rs",
        "progress.rs",
        "policy.rs",
    ] {
        let text = std::fs::read_to_string(root.join(file)).unwrap();
        for f in [
            "crate::commands",
            "crate::experiment",
            "crate::report",
            "crate::args",
        ] {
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
        ("rs-train", &[][..]),
        ("rs-report", &["src/files.rs"][..]),
        ("rs-agent", &["src/checkpoint/atomic.rs"][..]),
        // a sync opens the file it flushes
        ("rs-settings", &["src/atomic.rs"][..]),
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
                if p.extension().is_none_or(|x| x != "rs")
                    || allowed.contains(&rel.as_str())
                    || is_unit_tests(&p)
                {
                    continue;
                }
                let text = std::fs::read_to_string(&p).unwrap();
                // unit tests (here, or in a tests.rs of their own) read what they wrote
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
