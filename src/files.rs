//! Writing files crash-safely: into a temporary file beside the target (`<name>.tmp`), synced,
//! then renamed over it, so that a crash or an error leaves the old file or the whole new one,
//! and no temporary file after an error.

use std::fs::File;
use std::path::{Path, PathBuf};

use crate::{Error, Result};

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
