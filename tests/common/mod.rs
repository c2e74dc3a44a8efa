//! What the integration tests share: the scenes and Mitsuba 3 references of
//! `../shared`, beside the repository (CI always has it there).
//!
//! A test that needs them fails, naming the missing path, rather than pass
//! without having checked anything. `VLF_SHARED=DIR` reads them from `DIR`
//! instead (and so shows what a test does when they are missing).

pub mod field_bytes;
pub mod meshes;

use std::path::{Path, PathBuf};

/// `scene` built at `n`, `m` with the default propagation, without
/// progress output; `name` is the scene name its header records.
#[allow(dead_code)] // not every test crate builds a field
pub fn build(scene: &vlf::scene::Scene, name: &str, n: u32, m: u32) -> vlf::fieldfile::LightField {
    vlf::build::build_field_quietly(
        scene,
        name,
        vlf::field::FieldParams { n, m },
        &vlf::propagate::PropagationParams::default(),
    )
}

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
