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

/// A word that may not be UTF-8 (a path), quoted for a POSIX shell: as [`shell_quote`] where it
/// is UTF-8, else as `$'…'` (POSIX.1-2024, bash, zsh, ksh) with every byte that is not
/// printable ASCII written `\xNN`, so the command pasted names the same bytes.
pub fn shell_quote_os(a: &std::ffi::OsStr) -> String {
    if let Some(s) = a.to_str() {
        return shell_quote(s);
    }
    let mut out = String::from("$'");
    for &b in a.as_encoded_bytes() {
        match b {
            b'\'' => out.push_str("\\'"),
            b'\\' => out.push_str("\\\\"),
            0x20..=0x7e => out.push(char::from(b)),
            _ => out.push_str(&format!("\\x{b:02x}")),
        }
    }
    out.push('\'');
    out
}

/// The command line as typed, quoted for a POSIX shell: what re-runs an interrupted experiment.
pub fn command_line() -> String {
    std::env::args_os()
        .map(|a| shell_quote_os(&a))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `words` followed by `path`, each quoted for a POSIX shell: a command to paste.
pub fn quoted_command(words: &[&str], path: &Path) -> String {
    words
        .iter()
        .map(|w| shell_quote(w))
        .chain([shell_quote_os(path.as_os_str())])
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::ffi::OsStrExt;

    /// What a shell makes of a quoted word, by running it through bash.
    fn through_bash(quoted: &str) -> Vec<u8> {
        let out = std::process::Command::new("bash")
            .arg("-c")
            .arg(format!("printf %s {quoted}"))
            .output()
            .expect("bash runs");
        out.stdout
    }

    #[test]
    fn a_non_utf8_path_is_quoted_to_the_same_bytes() {
        for bytes in [
            &b"runs/caf\xe9 run"[..],
            b"a'b\\c\xff",
            b"plain/dir",
            b"with space",
        ] {
            let q = shell_quote_os(std::ffi::OsStr::from_bytes(bytes));
            assert!(q.is_ascii(), "{q}");
            assert_eq!(through_bash(&q), bytes, "{q}");
        }
    }
}
