//! Writing output files whole or not at all: a temporary sibling, then a rename.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files being written now, removed by [`remove_unfinished`] when
/// the process is interrupted, so that a stopped write leaves nothing behind.
static UNFINISHED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn unfinished() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    UNFINISHED.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes the temporary files of every write still in progress, and keeps
/// any other from starting or finishing: called on SIGINT or SIGTERM right
/// before the process exits. A write that has already been renamed into
/// place is complete and stays; one that starts after this blocks until the
/// process is gone, so it cannot create a temporary file that outlives it.
pub fn remove_unfinished() {
    let mut pending = unfinished();
    for tmp in pending.drain(..) {
        let _ = std::fs::remove_file(tmp);
    }
    // The lock is never released: the process is about to exit.
    std::mem::forget(pending);
}

/// Whether a file can be written at `path` later: its folder exists and
/// `path` is not itself a folder. Checked before long work (a build) so
/// that it does not fail only at the end; nothing is created.
pub fn check_destination(path: &Path) -> std::io::Result<()> {
    use std::io::{Error, ErrorKind};
    if path.is_dir() {
        return Err(Error::new(
            ErrorKind::IsADirectory,
            "is a folder, not a file",
        ));
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match std::fs::metadata(folder) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(Error::new(
            ErrorKind::NotADirectory,
            format!("{} is not a folder", folder.display()),
        )),
        Err(e) => Err(Error::new(
            e.kind(),
            format!("its folder {}: {e}", folder.display()),
        )),
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory,
/// renamed into place only after everything was written and flushed.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomically_with(path, |file| file.write_all(bytes))
}

/// Like [`write_atomically`], with the content produced by `fill` into a buffered writer.
pub fn write_atomically_with(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let file_name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    // Created and noted under the lock: an interrupt either comes first (and
    // this write never starts) or finds the file to remove.
    let created = {
        let mut pending = unfinished();
        let created = std::fs::File::create(&tmp);
        if created.is_ok() {
            pending.push(tmp.clone());
        }
        created
    };
    let result = (|| {
        let mut writer = std::io::BufWriter::new(created?);
        fill(&mut writer)?;
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        // Renamed under the lock: an interrupt either removes the whole
        // temporary file first or finds it already in place.
        let mut pending = unfinished();
        let renamed = std::fs::rename(&tmp, path);
        pending.retain(|p| p != &tmp);
        renamed
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
        unfinished().retain(|p| p != &tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_destination_needs_a_folder_and_must_not_be_one() {
        let dir = tempfile::tempdir().expect("tempdir");
        assert!(check_destination(&dir.path().join("f.vlf")).is_ok());
        let folder = check_destination(dir.path()).expect_err("a folder");
        assert!(folder.to_string().contains("is a folder"), "{folder}");
        let missing = check_destination(&dir.path().join("no/f.vlf")).expect_err("no folder");
        assert!(missing.to_string().contains("its folder"), "{missing}");
        std::fs::write(dir.path().join("plain"), b"x").expect("write");
        let file = check_destination(&dir.path().join("plain/f.vlf")).expect_err("a file");
        assert!(file.to_string().contains("is not a folder"), "{file}");
        assert!(check_destination(Path::new("relative.vlf")).is_ok());
        assert_eq!(
            std::fs::read_dir(dir.path()).expect("list").count(),
            1,
            "nothing created"
        );
    }
}
