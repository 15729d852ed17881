//! Every output is written to a temporary name beside its target and renamed into place,
//! so a reader never sees a half-written file; a write that fails removes its temporary.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let (mut f, tmp) = begin(path)?;
    let written = f.write_all(bytes).and_then(|_| finish(f, &tmp, path));
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// The temporary file to write `path` through (open to read back too), and its name; [`finish`] puts it in place
/// (the caller removes it when writing fails).
pub fn begin(path: &Path) -> io::Result<(fs::File, PathBuf)> {
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir)?;
    }
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = path.with_file_name(format!(".{}.tmp", name.to_string_lossy()));
    let f = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(true)
        .open(&tmp)?;
    Ok((f, tmp))
}

/// Put the written temporary `tmp` in place of `path`.
pub fn finish(f: fs::File, tmp: &Path, path: &Path) -> io::Result<()> {
    f.sync_all()?;
    fs::rename(tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("nebula-atomic-{}", std::process::id()));
        let path = dir.join("sub/a.txt");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"two");
        let names: Vec<_> = fs::read_dir(dir.join("sub"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1);
        // A failed rename (onto a folder) leaves no temporary behind.
        fs::create_dir_all(dir.join("sub/b")).unwrap();
        fs::write(dir.join("sub/b/x"), b"x").unwrap();
        assert!(write_atomic(&dir.join("sub/b"), b"three").is_err());
        let names: Vec<_> = fs::read_dir(dir.join("sub"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
        fs::remove_dir_all(dir).unwrap();
    }
}
