//! Build checkpoints: the rasterised geometry and the propagation state after
//! each cycle, each written atomically into a directory, so that a build
//! killed at any point resumes from its last completed phase and ends with
//! the same field as a build that ran through.
//!
//! A checkpoint directory holds two files:
//! - `geometry.vlf`: the rasterised and linked field with zero radiance, in
//!   the field-file format (`vlf info` reads it);
//! - `state.vlfstate`: `VLFSTATE`, format `u32`, the build's fingerprint
//!   `u64`, the CRC-32 of `geometry.vlf`'s payload `u32`, the seconds spent
//!   rasterising and propagating so far (`f64` each), the state's length
//!   `u64` and bytes ([`Propagation::encode`]), and a CRC-32 of all before it.
//!
//! The fingerprint hashes vlf's version, the scene as loaded, its name and
//! every build setting: a directory is resumed only by the build that wrote it.

use crate::atomic_write::write_atomically;
use crate::field::{FieldGeometry, FieldParams};
use crate::fieldfile::{save_parts, BuildInfo, LightField};
use crate::propagate::{Propagation, PropagationParams, Radiance};
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use thiserror::Error;

const STATE_MAGIC: &[u8; 8] = b"VLFSTATE";
const STATE_VERSION: u32 = 1;
const GEOMETRY_FILE: &str = "geometry.vlf";
const STATE_FILE: &str = "state.vlfstate";

/// Why a checkpoint could not be written or resumed.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// Reading or writing a checkpoint file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The directory holds a checkpoint of another scene, settings or vlf version.
    #[error(
        "{path}: a checkpoint of another build (the scene, its settings or vlf's \
         version differ); resume with the same command, or remove it"
    )]
    OtherBuild {
        /// The checkpoint file.
        path: String,
    },
    /// A checkpoint file is damaged.
    #[error("{path}: damaged checkpoint: {what}")]
    Damaged {
        /// The checkpoint file.
        path: String,
        /// What is wrong.
        what: String,
    },
}

/// A build's checkpoint directory.
pub struct Checkpoint {
    dir: PathBuf,
    fingerprint: u64,
}

/// What a checkpoint directory held when a build resumed from it.
pub struct Resumed {
    /// The rasterised geometry and the seconds its rasterisation took.
    pub geometry: (FieldGeometry, f64),
    /// The propagation state after its last saved cycle, with the seconds
    /// propagated so far (none when the build stopped before cycle 0 closed).
    pub state: Option<(Propagation, f64)>,
}

impl Checkpoint {
    /// The checkpoint directory `dir` of the build of `scene` (named
    /// `scene_name` in the field) with these settings; creates `dir`.
    pub fn new(
        dir: &Path,
        scene: &Scene,
        scene_name: &str,
        params: FieldParams,
        prop: &PropagationParams,
    ) -> Result<Self, CheckpointError> {
        std::fs::create_dir_all(dir).map_err(|source| CheckpointError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let mut hash = Fnv64::default();
        use std::fmt::Write;
        // Debug output of floats round-trips, so equal scenes hash equally.
        write!(
            hash,
            "vlf {} {scene_name:?} {params:?} {prop:?} {scene:?}",
            env!("CARGO_PKG_VERSION")
        )
        .expect("hashing never fails");
        Ok(Checkpoint {
            dir: dir.to_path_buf(),
            fingerprint: hash.0,
        })
    }

    fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
        move |source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        }
    }

    /// Saves the rasterised geometry (and drops any older state, which
    /// belonged to another geometry).
    pub fn save_geometry(
        &self,
        geometry: &FieldGeometry,
        rasterise_seconds: f64,
    ) -> Result<(), CheckpointError> {
        let state = self.path(STATE_FILE);
        match std::fs::remove_file(&state) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(Self::io(&state)(e));
            }
            _ => {}
        }
        let zero = Radiance::zero(geometry);
        let build = BuildInfo {
            scene: format!("checkpoint {:016x}", self.fingerprint),
            rasterise_seconds,
            ..BuildInfo::default()
        };
        let path = self.path(GEOMETRY_FILE);
        save_parts(&path, geometry, &zero, &[], &build).map_err(|e| CheckpointError::Io {
            path: path.display().to_string(),
            source: std::io::Error::other(e.to_string()),
        })?;
        // A state naming this geometry's checksum follows after each cycle;
        // until then, an empty state file says the geometry is complete.
        self.write_state(None, rasterise_seconds, 0.0)
    }

    /// Saves the propagation state after a cycle.
    pub fn save_state(
        &self,
        state: &Propagation,
        rasterise_seconds: f64,
        propagate_seconds: f64,
    ) -> Result<(), CheckpointError> {
        self.write_state(Some(state), rasterise_seconds, propagate_seconds)
    }

    fn write_state(
        &self,
        state: Option<&Propagation>,
        rasterise_seconds: f64,
        propagate_seconds: f64,
    ) -> Result<(), CheckpointError> {
        let geometry = self.path(GEOMETRY_FILE);
        let geometry_crc = payload_crc(&geometry)?;
        let body = state.map(Propagation::encode).unwrap_or_default();
        let mut out = Vec::with_capacity(body.len() + 48);
        out.extend_from_slice(STATE_MAGIC);
        out.extend_from_slice(&STATE_VERSION.to_le_bytes());
        out.extend_from_slice(&self.fingerprint.to_le_bytes());
        out.extend_from_slice(&geometry_crc.to_le_bytes());
        out.extend_from_slice(&rasterise_seconds.to_le_bytes());
        out.extend_from_slice(&propagate_seconds.to_le_bytes());
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&body);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        let path = self.path(STATE_FILE);
        write_atomically(&path, &out).map_err(Self::io(&path))
    }

    /// What the directory holds of this build: nothing (`None`: it stopped
    /// before the geometry was saved), the geometry, or the geometry and a
    /// propagation state. A checkpoint of another build is an error.
    pub fn resume(&self) -> Result<Option<Resumed>, CheckpointError> {
        let path = self.path(STATE_FILE);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Self::io(&path)(e)),
        };
        let name = path.display().to_string();
        let damaged = |what: &str| CheckpointError::Damaged {
            path: name.clone(),
            what: what.to_string(),
        };
        const HEAD: usize = 8 + 4 + 8 + 4 + 8 + 8 + 8;
        if bytes.len() < HEAD + 4 || &bytes[..8] != STATE_MAGIC {
            return Err(damaged("not a vlf state file"));
        }
        let (content, crc) = bytes.split_at(bytes.len() - 4);
        if crc32fast::hash(content) != u32::from_le_bytes(crc.try_into().expect("4 bytes")) {
            return Err(damaged("checksum mismatch (a write was cut short?)"));
        }
        let u64_at = |at: usize| u64::from_le_bytes(content[at..at + 8].try_into().expect("8"));
        let u32_at = |at: usize| u32::from_le_bytes(content[at..at + 4].try_into().expect("4"));
        if u32_at(8) != STATE_VERSION {
            return Err(damaged(&format!("state format {}", u32_at(8))));
        }
        if u64_at(12) != self.fingerprint {
            return Err(CheckpointError::OtherBuild { path: name });
        }
        let geometry_path = self.path(GEOMETRY_FILE);
        if payload_crc(&geometry_path)? != u32_at(20) {
            return Err(damaged(&format!(
                "it names another {} than the one beside it",
                GEOMETRY_FILE
            )));
        }
        let rasterise_seconds = f64::from_bits(u64_at(24));
        let propagate_seconds = f64::from_bits(u64_at(32));
        let len = u64_at(40);
        if len != (content.len() - HEAD) as u64 {
            return Err(damaged("state length differs from the file's"));
        }
        let field = LightField::load(&geometry_path).map_err(|e| CheckpointError::Damaged {
            path: geometry_path.display().to_string(),
            what: e.to_string(),
        })?;
        let geometry = field.geometry;
        let state = if len == 0 {
            None
        } else {
            let state =
                Propagation::decode(&geometry, &content[HEAD..]).map_err(|what| damaged(&what))?;
            Some((state, propagate_seconds))
        };
        Ok(Some(Resumed {
            geometry: (geometry, rasterise_seconds),
            state,
        }))
    }

    /// Removes the checkpoint's files (after the field was written), with
    /// any temporary ones a killed write left, and the directory if that
    /// leaves it empty.
    pub fn remove(&self) -> Result<(), CheckpointError> {
        for file in [STATE_FILE, GEOMETRY_FILE] {
            let path = self.path(file);
            match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(Self::io(&path)(e))
                }
                _ => {}
            }
        }
        // Temporary files of writes a kill cut short (SIGKILL leaves them).
        if let Ok(entries) = std::fs::read_dir(&self.dir) {
            for entry in entries.flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                let ours = [STATE_FILE, GEOMETRY_FILE]
                    .iter()
                    .any(|f| name.starts_with(&format!(".{f}.")));
                if ours && name.ends_with(".tmp") {
                    let _ = std::fs::remove_file(entry.path());
                }
            }
        }
        let _ = std::fs::remove_dir(&self.dir);
        Ok(())
    }
}

/// The payload checksum a field file's trailer states.
fn payload_crc(path: &Path) -> Result<u32, CheckpointError> {
    use std::io::{Read, Seek, SeekFrom};
    let io = Checkpoint::io(path);
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut trailer = [0u8; 8];
    file.seek(SeekFrom::End(-8))
        .and_then(|_| file.read_exact(&mut trailer))
        .map_err(Checkpoint::io(path))?;
    Ok(u32::from_le_bytes(
        trailer[..4].try_into().expect("4 bytes"),
    ))
}

/// 64-bit FNV-1a over formatted text.
struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
}

impl std::fmt::Write for Fnv64 {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        for b in s.bytes() {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
        Ok(())
    }
}
