//! What the integration tests share: the scenes and Mitsuba 3 references of
//! `../shared`, beside the repository (CI always has it there).
//!
//! A test that needs them fails, naming the missing path, rather than pass
//! without having checked anything. `VLF_SHARED=DIR` reads them from `DIR`
//! instead (and so shows what a test does when they are missing).

pub mod field_bytes;
pub mod meshes;

use std::path::{Path, PathBuf};

/// `RELATIVE` under the shared directory (`../shared`, or `VLF_SHARED`),
/// which must exist: the calling test fails with the missing path otherwise.
#[track_caller]
#[allow(dead_code)] // a test crate that only crafts field bytes reads no shared file
pub fn shared(relative: &str) -> PathBuf {
    let dir = match std::env::var_os("VLF_SHARED") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared"),
    };
    let path = dir.join(relative);
    assert!(
        path.exists(),
        "{} is missing: this test needs the shared scenes and Mitsuba references \
         (../shared beside the repository, or VLF_SHARED=DIR)",
        path.display()
    );
    path
}
