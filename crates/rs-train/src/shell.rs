//! Commands to paste: words quoted for a POSIX shell, for the resume hints of messages.

use std::path::Path;

/// A word quoted for a POSIX shell where it needs it (`my runs/run 1` → `'my runs/run 1'`).
pub fn shell_quote(a: &str) -> String {
    if !a.is_empty()
        && a.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_./=:,+@%".contains(&b))
    {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', r"'\''"))
    }
}

/// The command line as typed, quoted for a POSIX shell: what re-runs an interrupted experiment.
pub fn command_line() -> String {
    std::env::args()
        .map(|a| shell_quote(&a))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `words` followed by `path`, each quoted for a POSIX shell: a command to paste.
pub fn quoted_command(words: &[&str], path: &Path) -> String {
    words
        .iter()
        .map(|w| shell_quote(w))
        .chain([shell_quote(&path.to_string_lossy())])
        .collect::<Vec<_>>()
        .join(" ")
}
