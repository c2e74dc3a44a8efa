//! The propagated light field as one value ([`LightField`]) and its versioned
//! binary file: magic, format version, build parameters, the scene's views,
//! the subfields and radiance, and a CRC-32 over everything.
//!
//! Layout (little endian): `b"VLFFIELD"`, `u32` version, `u32` flags, then
//! sections, then a trailer of `u64` payload length, `u32` CRC-32 of all
//! bytes before the trailer, and `b"VEND"`. The trailer is checked before any
//! section is parsed, so a truncated or damaged file is reported as such and
//! never half-read. See `docs/file-format.md`.

pub mod codec;

use crate::field::maps::IrradianceMaps;
use crate::field::{FieldGeometry, LazySubfields, NO_ELEMENT};
use crate::propagate::{CycleReport, Radiance};
use crate::scene::View;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::OnceLock;

mod block;
mod lazy;
pub mod lights;
mod read;
pub mod textures;
mod write;

use read::read_field;
use thiserror::Error;
pub use write::save_parts;
use write::{
    write_elements, write_materials, write_primitives, write_subfields, write_views, CrcWriter,
};

/// File magic.
pub const MAGIC: &[u8; 8] = b"VLFFIELD";
/// Current format version (3 added the textures section, 4 each material's
/// coat and the lights section).
pub const VERSION: u32 = 4;
/// The oldest format version this vlf reads (a field without textures).
pub const OLDEST_VERSION: u32 = 2;
const TRAILER_MAGIC: &[u8; 4] = b"VEND";

/// Errors reading or writing a field file.
#[derive(Debug, Error)]
pub enum FieldFileError {
    /// I/O failure.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Not a vlf field file at all.
    #[error("{path}: not a vlf field file (bad magic)")]
    Foreign {
        /// File.
        path: String,
    },
    /// A field file of another format version.
    #[error("{path}: field file format version {found}, this vlf reads versions 2 to {expected}")]
    Version {
        /// File.
        path: String,
        /// Version in the file.
        found: u32,
        /// Version supported.
        expected: u32,
    },
    /// A field read on first use whose largest subfield alone needs more
    /// memory than the budget given for it.
    #[error("{path}: {problem}")]
    Budget {
        /// File.
        path: String,
        /// What does not fit.
        problem: String,
    },
    /// Truncated or corrupted.
    #[error("{path}: damaged field file: {problem}")]
    Damaged {
        /// File.
        path: String,
        /// What is wrong.
        problem: String,
    },
}

/// Build metadata kept in the file and shown by `vlf info`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct BuildInfo {
    /// Scene file the field was built from.
    pub scene: String,
    /// Transport used.
    pub transport: String,
    /// First-bounce method.
    pub direct: String,
    /// Relative unshot threshold.
    pub threshold: f32,
    /// Cycle limit.
    pub max_cycles: u32,
    /// Seconds spent rasterising and linking elements.
    pub rasterise_seconds: f64,
    /// Seconds spent propagating.
    pub propagate_seconds: f64,
    /// Peak resident memory of the build in bytes (0 if unknown).
    pub peak_bytes: u64,
    /// Per-cycle energy books.
    pub cycles: Vec<CycleBooks>,
    /// The scene integrator's `hide_emitters`, which the eye honours (kept
    /// only when set, so other fields' headers are as before).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub hide_emitters: bool,
}

/// One cycle's books in plain numbers (RGB, watts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct CycleBooks {
    /// Cycle number.
    pub cycle: u32,
    /// Power shot.
    pub shot: [f32; 3],
    /// Power absorbed.
    pub absorbed: [f32; 3],
    /// Power escaped.
    pub escaped: [f32; 3],
    /// Power left unshot.
    pub unshot: [f32; 3],
    /// Power the books do not account for (see [`CycleReport::residual`]);
    /// zero in files written before it was recorded.
    #[serde(default)]
    pub residual: [f32; 3],
    /// Wall time.
    pub seconds: f64,
}

impl BuildInfo {
    /// Zeroes the timings and the peak memory, so that a build's record
    /// depends only on its scene and settings (`vlf build --reproducible`).
    pub fn clear_timings(&mut self) {
        self.rasterise_seconds = 0.0;
        self.propagate_seconds = 0.0;
        self.peak_bytes = 0;
        for c in &mut self.cycles {
            c.seconds = 0.0;
        }
    }
}

impl From<&CycleReport> for CycleBooks {
    fn from(r: &CycleReport) -> Self {
        CycleBooks {
            cycle: r.cycle,
            shot: r.shot.to_array(),
            absorbed: r.absorbed.to_array(),
            escaped: r.escaped.to_array(),
            unshot: r.unshot.to_array(),
            residual: r.residual.to_array(),
            seconds: r.seconds,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Header {
    n: u32,
    m: u32,
    grid_center: [f32; 3],
    grid_radius: f32,
    tints: u64,
    elements: u64,
    build: BuildInfo,
}

/// A propagated light field: geometry, radiance, views and build record.
#[derive(Debug, Clone)]
pub struct LightField {
    /// Subfields, primitives and elements.
    pub geometry: FieldGeometry,
    /// Propagated radiance.
    pub radiance: Radiance,
    /// The scene's views.
    pub views: Vec<View>,
    /// How it was built.
    pub build: BuildInfo,
    /// Derived from `geometry` and `radiance` by the eye on first use
    /// ([`crate::render::irradiance_maps`]).
    pub(crate) maps: OnceLock<IrradianceMaps>,
}

impl LightField {
    /// A field of `geometry` carrying `radiance` (the look-up tables the
    /// eye derives from them are made on first use).
    pub fn new(
        geometry: FieldGeometry,
        radiance: Radiance,
        views: Vec<View>,
        build: BuildInfo,
    ) -> Self {
        LightField {
            geometry,
            radiance,
            views,
            build,
            maps: OnceLock::new(),
        }
    }

    /// Total outgoing radiance of T-intersection `t` of subfield `k`.
    #[inline]
    pub fn radiance_out(&self, k: usize, t: usize) -> Vec3 {
        let sub = self.geometry.subfield(k);
        let m = self.geometry.material_of(sub.prim(t));
        let mut l = m.emission;
        // Only diffuse surfaces are linked, only specular ones have slots.
        if m.kd != Vec3::ZERO {
            let e = sub.element(t);
            if e != NO_ELEMENT {
                l += self.geometry.element_kd(e as usize)
                    * std::f32::consts::FRAC_1_PI
                    * self.radiance.irradiance[e as usize];
            }
        }
        if m.is_specular() {
            // (A subfield read from the file carries its own.)
            let (slots, specular) = match sub.data() {
                Some(data) => (&data.slots, &data.specular),
                None => (&self.radiance.slots[k], &self.radiance.specular[k]),
            };
            let slot = slots.get(t);
            if slot != crate::propagate::NO_SLOT {
                l += specular[slot as usize].get();
            }
        }
        l
    }

    /// The size in bytes of the field's arrays in memory.
    pub fn memory_bytes(&self) -> u64 {
        self.memory_parts().iter().map(|(_, b)| b).sum()
    }

    /// The field's arrays in memory by part, in bytes.
    pub fn memory_parts(&self) -> Vec<(&'static str, u64)> {
        let g = &self.geometry;
        if let Some(lazy) = &g.lazy {
            return self.lazy_memory_parts(lazy);
        }
        let mut sub = [0u64; 5];
        for s in &g.subfields {
            for (total, b) in sub.iter_mut().zip(s.byte_parts()) {
                *total += b as u64;
            }
        }
        let slots: u64 = self.radiance.slots.iter().map(|s| s.bytes() as u64).sum();
        let spec: u64 = self
            .radiance
            .specular
            .iter()
            .map(|s| std::mem::size_of_val(s.as_slice()) as u64)
            .sum();
        let mut parts = vec![
            ("ray starts", sub[0]),
            ("depths", sub[1]),
            ("primitives", sub[2]),
            ("element links", sub[3]),
            ("depth blocks", sub[4]),
            ("specular slots", slots),
            ("specular radiance", spec),
        ];
        parts.extend(self.whole_memory_parts());
        parts
    }

    /// The parts in memory of a field read on first use: the subfields the
    /// cache holds (with their specular radiance), and what is held whole.
    fn lazy_memory_parts(&self, lazy: &LazySubfields) -> Vec<(&'static str, u64)> {
        let mut parts = vec![("subfields cached", lazy.stats().held)];
        parts.extend(self.whole_memory_parts());
        parts
    }

    /// The parts held whole however the subfields are: elements,
    /// irradiance maps and textures (where there are any).
    fn whole_memory_parts(&self) -> Vec<(&'static str, u64)> {
        let g = &self.geometry;
        // Per element: subfield, tint, prim (u32), position, normal (Vec3), irradiance (Vec3).
        let elements = g.elements.len() as u64 * (3 * 4 + 3 * 12);
        let mut parts = vec![
            ("elements", elements),
            (
                "irradiance maps",
                self.maps.get().map_or(0, IrradianceMaps::bytes),
            ),
        ];
        if g.textures.bytes() > 0 {
            parts.push(("textures", g.textures.bytes()));
        }
        parts
    }

    /// Writes the field to `path` through a temporary file (a field read
    /// on first use is refused: copy its file instead).
    pub fn save(&self, path: &Path) -> Result<(), FieldFileError> {
        if self.geometry.lazy.is_some() {
            return Err(FieldFileError::Io {
                path: path.display().to_string(),
                source: std::io::Error::other(
                    "this field is read from its file on first use and is not saved again",
                ),
            });
        }
        save_parts(
            path,
            &self.geometry,
            &self.radiance,
            &self.views,
            &self.build,
        )
    }

    fn write_payload(
        w: &mut CrcWriter,
        g: &FieldGeometry,
        radiance: &Radiance,
        views: &[View],
        build: &BuildInfo,
        share: &dyn crate::share::Share,
    ) -> std::io::Result<()> {
        w.bytes(MAGIC)?;
        w.u32(VERSION)?;
        w.u32(0)?;
        let header = Header {
            n: g.params.n,
            m: g.params.m,
            grid_center: g.grid.center.to_array(),
            grid_radius: g.grid.radius,
            tints: g.tint_count(),
            elements: g.elements.len() as u64,
            build: build.clone(),
        };
        let json = serde_json::to_vec(&header).map_err(std::io::Error::other)?;
        w.u32(json.len() as u32)?;
        w.bytes(&json)?;
        write_materials(w, &g.materials)?;
        write_primitives(w, &g.primitives)?;
        write_views(w, views)?;
        match g.partition {
            None => write_subfields(w, &g.subfields, &radiance.specular)?,
            Some(_) => {
                w.u32(g.subfields.len() as u32)?;
                write::subfield_batches(g, &radiance.specular, share, &mut |b| w.bytes(b))?;
            }
        }
        write_elements(w, &g.elements, &radiance.irradiance)?;
        let textures = textures::encode(&g.textures);
        w.u32(textures.len() as u32)?;
        w.bytes(&textures)?;
        let lights = lights::encode(&g.lights);
        w.u32(lights.len() as u32)?;
        w.bytes(&lights)?;
        Ok(())
    }

    /// [`Self::save`] by all the processes of `share` together, for a
    /// field whose subfields they hold parts of (see
    /// [`FieldGeometry::partition`]): process 0 writes the file (a field
    /// held whole is written by process 0 alone).
    pub fn save_shared(
        &self,
        path: &Path,
        share: &dyn crate::share::Share,
    ) -> Result<(), FieldFileError> {
        if self.geometry.partition.is_none() {
            return match share.rank() {
                0 => self.save(path),
                _ => Ok(()),
            };
        }
        write::save_parts_shared(
            path,
            &self.geometry,
            &self.radiance,
            &self.views,
            &self.build,
            share,
        )
    }

    /// Reads a field file, checking magic, version, length and checksum before
    /// parsing, and every index after.
    pub fn load(path: &Path) -> Result<LightField, FieldFileError> {
        let (file, size, name) = open_file(path)?;
        read_field(file, size, &name)
    }

    /// Reads a field file as [`Self::load`] does where its subfields fit in
    /// `budget` bytes (about 10 per T-intersection the header states);
    /// else reads everything but the subfields, checks the checksum and
    /// every subfield (each decoded, checked and dropped), and decodes the
    /// subfields again on first use into a cache of at most `budget` bytes
    /// ([`FieldGeometry::lazy`]). The images are the same either way.
    pub fn load_within(path: &Path, budget: u64) -> Result<LightField, FieldFileError> {
        let fits = lazy::stated_tints(path)
            .is_none_or(|t| t.saturating_mul(crate::field::FIELD_BYTES_PER_TINT) <= budget);
        if fits {
            return Self::load(path);
        }
        Self::load_lazily(path, budget)
    }

    /// Reads a field file with its subfields decoded on first use into a
    /// cache of at most `budget` bytes, whatever its size (see
    /// [`Self::load_within`]).
    pub fn load_lazily(path: &Path, budget: u64) -> Result<LightField, FieldFileError> {
        let (file, size, name) = open_file(path)?;
        lazy::read_field_lazy(file, size, &name, budget)
    }

    /// The first failure to read a subfield of a field read on first use
    /// (its file changed or became unreadable after it was loaded), naming
    /// the file and the subfield: a frame rendered after one is not to be
    /// trusted.
    pub fn read_error(&self) -> Option<String> {
        self.geometry
            .lazy
            .as_ref()
            .and_then(|lazy| lazy.error().map(str::to_string))
    }

    /// Parses a field from the bytes of a file named `name` (for messages).
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<LightField, FieldFileError> {
        read_field(std::io::Cursor::new(bytes), bytes.len() as u64, name)
    }
}

/// The file at `path` opened, its size and its name for messages.
fn open_file(path: &Path) -> Result<(std::fs::File, u64, String), FieldFileError> {
    let name = path.display().to_string();
    let io = |source| FieldFileError::Io {
        path: name.clone(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    Ok((file, size, name))
}
