//! rs-agent's modules import one way: the crate documentation lists them, "each importing
//! only from those listed before it", and this test keeps that sentence true (a module's files
//! may name `crate::m` only for an `m` listed before it, or re-exported from rs-settings).

use std::path::{Path, PathBuf};

/// The modules in the order the crate documentation lists them.
fn listed_modules(lib: &str) -> Vec<String> {
    let start = lib
        .find("each importing only from those listed before it")
        .expect("lib.rs states the rule");
    let mut out = Vec::new();
    for line in lib[start..].lines().skip(1) {
        let Some(item) = line.strip_prefix("//! - ") else {
            if out.is_empty() || line.starts_with("//!   ") || line == "//!" {
                continue;
            }
            break;
        };
        let name: String = item
            .trim_start_matches(['[', '`'])
            .trim_start_matches("mod@")
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        out.push(name);
    }
    out
}

/// The `.rs` files of module `m`: `src/m.rs` or everything under `src/m/`.
fn files_of(src: &Path, m: &str) -> Vec<PathBuf> {
    let file = src.join(format!("{m}.rs"));
    if file.exists() {
        return vec![file];
    }
    let mut out = Vec::new();
    let mut stack = vec![src.join(m)];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs")
                && p.file_name().is_some_and(|n| n != "tests.rs")
            {
                // a module's unit tests in a file of their own are tests, as `#[cfg(test)]` is
                out.push(p);
            }
        }
    }
    out
}

/// The modules a file's code (comments and unit tests left out) names as `crate::m`.
fn named_modules(text: &str) -> Vec<String> {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    let mut out = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        for (i, _) in code.match_indices("crate::") {
            let m: String = code[i + 7..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            out.push(m);
        }
    }
    out
}

#[test]
fn each_module_imports_only_from_those_listed_before_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    let order = listed_modules(&lib);
    assert!(order.len() >= 15, "the list in lib.rs: {order:?}");
    // rs-settings' modules, re-exported at the top: below every module here
    let below_all = ["variant", "seeding", "stats", "burn"];
    let mut found = Vec::new();
    for (i, m) in order.iter().enumerate() {
        if m == "prelude" {
            continue;
        }
        for file in files_of(&src, m) {
            let text = std::fs::read_to_string(&file).unwrap();
            for used in named_modules(&text) {
                let ok = used == *m
                    || below_all.contains(&used.as_str())
                    || order[..i].contains(&used)
                    // an item re-exported at the crate root (`crate::AgentSpec`)
                    || used.starts_with(char::is_uppercase);
                if !ok {
                    found.push(format!("{}: crate::{used}", file.display()));
                }
            }
        }
    }
    found.sort();
    found.dedup();
    assert!(
        found.is_empty(),
        "modules that import from one listed after them: {found:#?}"
    );
}

#[test]
fn the_list_is_read_as_it_is_written() {
    let lib = "//! The modules, each importing only from those listed before it:\n//!\n\
               //! - [`spec`]: x;\n//! - [`ops`]: what,\n//!   more;\n//! - [`mod@reference`]: y;\n\
               //! - `burn_rl` (feature): z;\n//!\n//! A population trained";
    assert_eq!(listed_modules(lib), ["spec", "ops", "reference", "burn_rl"]);
    assert_eq!(
        named_modules("use crate::ops::X; // crate::td\nlet a = crate::nn::f();"),
        ["ops", "nn"]
    );
}
