//! Every sentence about a result that the repository commits is the report's own: the
//! generated `results/summary.md`, the `summary` block of `results/README.md` and the `glance`
//! block of `README.md` are what `results/report.json` gives, to the byte, and each sentence
//! names a claim of report.json whose verdicts it states.

use rs_report::report::{ReportFile, block_in, glance_block, summary, summary_block};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn the_committed_sentences_are_the_reports() {
    let root = root();
    let file = ReportFile::read(&root.join("results/report.json")).expect("results/report.json");
    let regenerate = "regenerate with `rs-train report runs/all --out results --published … \
                      --blocks results/README.md --blocks README.md` (results/README.md)";
    assert!(
        read(&root.join("results/summary.md")) == summary(&file),
        "results/summary.md is not what results/report.json gives: {regenerate}"
    );
    let results_readme = read(&root.join("results/README.md"));
    assert!(
        block_in(&results_readme, "summary") == Some(summary_block(&file).as_str()),
        "the summary block of results/README.md is not what results/report.json gives: \
         {regenerate}"
    );
    let readme = read(&root.join("README.md"));
    assert!(
        block_in(&readme, "glance") == Some(glance_block(&file).as_str()),
        "the glance block of README.md is not what results/report.json gives: {regenerate}"
    );
    // each claim is said once in the summary
    let block = summary_block(&file);
    let mut seen = std::collections::HashSet::new();
    for id in block
        .lines()
        .filter_map(|l| l.rsplit_once("[`"))
        .map(|(_, rest)| rest.trim_end_matches("`]"))
    {
        assert!(seen.insert(id), "{id} is said twice in the summary");
    }
    // each sentence cites a claim, and states its verdicts
    let mut cited = 0;
    for line in [summary_block(&file), glance_block(&file)]
        .concat()
        .lines()
        .filter(|l| l.starts_with("- **"))
    {
        let id = line
            .rsplit_once("[`")
            .and_then(|(_, rest)| rest.strip_suffix("`]"))
            .unwrap_or_else(|| panic!("a sentence without its claim's id: {line}"));
        let c = file
            .claims
            .iter()
            .find(|c| c.id == id)
            .unwrap_or_else(|| panic!("no claim {id} in report.json"));
        assert!(line.contains(&format!("— {}", c.verdict)), "{line}");
        assert!(line.contains(c.holm_verdict.as_str()), "{line}");
        cited += 1;
    }
    assert!(cited >= 20, "{cited} sentences");
}

#[test]
fn a_block_is_rewritten_between_its_markers_only() {
    let root = root();
    let file = ReportFile::read(&root.join("results/report.json")).expect("results/report.json");
    let (begin, end) = rs_report::report::markers("glance");
    let text = format!("before\n{begin}\nstale text\n{end}\nafter\n");
    let new = rs_report::report::rewrite_blocks(&text, &file)
        .unwrap()
        .unwrap();
    assert!(new.starts_with("before\n") && new.ends_with(&format!("{end}\nafter\n")));
    assert!(!new.contains("stale text"));
    assert_eq!(block_in(&new, "glance"), Some(glance_block(&file).as_str()));
    // text without a block is left alone; an unknown or unclosed block is an error
    assert_eq!(rs_report::report::rewrite_blocks("plain", &file), Ok(None));
    let unknown = "<!-- BEGIN GENERATED nothing -->\n<!-- END GENERATED nothing -->";
    assert!(rs_report::report::rewrite_blocks(unknown, &file).is_err());
    assert!(rs_report::report::rewrite_blocks(&format!("{begin}\n"), &file).is_err());
}
