//! Writing files crash-safely: into a temporary file beside the target (`<name>.tmp`), synced,
//! then renamed over it, so that a crash or an error leaves the old file or the whole new one,
//! and no temporary file after an error.

use std::fs::File;
use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// The largest input file (a curve, a case, a campaign, a config) vspec reads: 16 MiB.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Reads the text file `path` given as `field`, refusing one larger than [`MAX_INPUT_BYTES`]
/// (or not UTF-8) before reading it whole.
pub fn read_text(path: &Path, field: &str) -> Result<String> {
    read_text_at_most(path, field, MAX_INPUT_BYTES)
}

/// [`read_text`] with the limit `max_bytes`.
pub fn read_text_at_most(path: &Path, field: &str, max_bytes: u64) -> Result<String> {
    use std::io::Read;
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len > max_bytes {
        return Err(Error::invalid(
            field,
            format!("{} ({len} bytes)", path.display()),
            format!("a file of at most {max_bytes} bytes"),
        ));
    }
    let mut bytes = Vec::new();
    file.take(max_bytes + 1).read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        Error::invalid(
            field,
            path.display(),
            format!("a UTF-8 text file (byte {} is not)", e.utf8_error().valid_up_to()),
        )
    })
}

/// A TOML error in the file `path` (content `text`) as one line: the file, the line, the key
/// written on that line and the parser's message.
pub fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> Error {
    let (line, key) = match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let line = text[..start].matches('\n').count() + 1;
            let src = text.lines().nth(line - 1).unwrap_or("");
            let key =
                src.split_once('=').map(|(k, _)| k.trim()).filter(|k| !k.is_empty() && !k.starts_with('['));
            (line, key.map(|k| format!("{k}: ")).unwrap_or_default())
        }
        None => (0, String::new()),
    };
    Error::File {
        path: path.to_path_buf(),
        line,
        message: format!("{key}{}", e.message().trim().replace('\n', " ")),
    }
}

/// Environment variable for crash tests: set to a point's name, the process aborts there (as if
/// killed). The points: `temp-written` (a file's temporary is written, not yet renamed), and the
/// store's `before-files`, `after-first-file`, `after-rename` and `before-commit`
/// ([`crate::store::Store::put`]), `merge-after-object` and `merge-before-commit`
/// ([`crate::store::Store::merge_from`]); the runner's `after-checkpoint:K`.
pub const TEST_ABORT_ENV: &str = "VSPEC_TEST_ABORT";

/// Aborts the process if [`TEST_ABORT_ENV`] names `point`. For crash tests only: the kill
/// lands at a known point, not after a guessed delay.
pub fn abort_point(point: &str) {
    if std::env::var(TEST_ABORT_ENV).is_ok_and(|v| v == point) {
        std::process::abort();
    }
}

/// The temporary file `write_atomically` uses for `path`.
pub fn temporary_for(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Writes `path` with `write`, through [`temporary_for`]`(path)`: create, write, fsync, rename.
pub fn write_atomically(path: &Path, write: impl FnOnce(&mut File) -> Result<()>) -> Result<()> {
    if path.file_name().is_none() {
        return Err(Error::invalid("path", path.display(), "a file name"));
    }
    let tmp = temporary_for(path);
    let result = (|| {
        let mut file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        write(&mut file)?;
        file.sync_all().map_err(|e| Error::io(&tmp, e))?;
        abort_point("temp-written");
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;

    #[test]
    fn a_write_that_fails_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        write_atomically(&path, |f| f.write_all(b"old").map_err(|e| Error::io("a", e))).unwrap();
        let err = write_atomically(&path, |f| {
            f.write_all(b"half").unwrap();
            Err(Error::invalid("x", 1, "a failure"))
        });
        assert!(err.is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert!(!temporary_for(&path).exists());
        write_atomically(&path, |f| f.write_all(b"new").map_err(|e| Error::io("a", e))).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
    }
}
