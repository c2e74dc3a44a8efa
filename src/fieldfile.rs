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

use crate::atomic_write::write_atomically_with;
use crate::field::directions::DirectionSet;
use crate::field::maps::IrradianceMaps;
use crate::field::primitive::{PrimKind, Primitive};
use crate::field::{Elements, FieldGeometry, FieldParams, Grid, Subfield, NO_ELEMENT, SAME};
use crate::propagate::{CycleReport, Half3, Radiance, Slots};
use crate::scene::{Coat, FovAxis, Material, View};
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;
use std::sync::OnceLock;

mod block;
pub mod lights;
pub mod textures;
use thiserror::Error;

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

/// Writes a field given by its parts to `path` through a temporary file
/// (what [`LightField::save`] does, without the eye's derived tables: build
/// checkpoints save a rasterised geometry with zero radiance this way).
pub fn save_parts(
    path: &Path,
    geometry: &FieldGeometry,
    radiance: &Radiance,
    views: &[View],
    build: &BuildInfo,
) -> Result<(), FieldFileError> {
    let name = path.display().to_string();
    write_atomically_with(path, |file| {
        let mut w = CrcWriter {
            inner: file,
            crc: crc32fast::Hasher::new(),
            len: 0,
        };
        LightField::write_payload(&mut w, geometry, radiance, views, build)?;
        let crc = w.crc.clone().finalize();
        let len = w.len;
        let file = w.inner;
        file.write_all(&len.to_le_bytes())?;
        file.write_all(&crc.to_le_bytes())?;
        file.write_all(TRAILER_MAGIC)
    })
    .map_err(|source| FieldFileError::Io { path: name, source })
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
        let sub = &self.geometry.subfields[k];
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
            let slot = self.radiance.slots[k].get(t);
            if slot != crate::propagate::NO_SLOT {
                l += self.radiance.specular[k][slot as usize].get();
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
        // Per element: subfield, tint, prim (u32), position, normal (Vec3), irradiance (Vec3).
        let elements = g.elements.len() as u64 * (3 * 4 + 3 * 12);
        vec![
            ("ray starts", sub[0]),
            ("depths", sub[1]),
            ("primitives", sub[2]),
            ("element links", sub[3]),
            ("depth blocks", sub[4]),
            ("specular slots", slots),
            ("specular radiance", spec),
            ("elements", elements),
            (
                "irradiance maps",
                self.maps.get().map_or(0, IrradianceMaps::bytes),
            ),
            ("textures", g.textures.bytes()),
        ]
        .into_iter()
        .filter(|&(name, bytes)| name != "textures" || bytes > 0)
        .collect()
    }

    /// Writes the field to `path` through a temporary file.
    pub fn save(&self, path: &Path) -> Result<(), FieldFileError> {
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
        write_subfields(w, &g.subfields, &radiance.specular)?;
        write_elements(w, &g.elements, &radiance.irradiance)?;
        let textures = textures::encode(&g.textures);
        w.u32(textures.len() as u32)?;
        w.bytes(&textures)?;
        let lights = lights::encode(&g.lights);
        w.u32(lights.len() as u32)?;
        w.bytes(&lights)?;
        Ok(())
    }

    /// Reads a field file, checking magic, version, length and checksum before
    /// parsing, and every index after.
    pub fn load(path: &Path) -> Result<LightField, FieldFileError> {
        let name = path.display().to_string();
        let io = |source| FieldFileError::Io {
            path: name.clone(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let size = file.metadata().map_err(io)?.len();
        read_field(file, size, &name)
    }

    /// Parses a field from the bytes of a file named `name` (for messages).
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<LightField, FieldFileError> {
        read_field(std::io::Cursor::new(bytes), bytes.len() as u64, name)
    }
}

/// Reads a field of `size` bytes from `src`: magic, version and trailer
/// first, then one streaming pass that parses and checksums; the result is
/// returned only if the checksum matches, so a damaged file is never half-read.
fn read_field<R: std::io::Read + std::io::Seek + Send>(
    mut src: R,
    size: u64,
    name: &str,
) -> Result<LightField, FieldFileError> {
    use std::io::{Read, SeekFrom};
    let damaged = |problem: &str| FieldFileError::Damaged {
        path: name.to_string(),
        problem: problem.to_string(),
    };
    let io = |source| FieldFileError::Io {
        path: name.to_string(),
        source,
    };
    let mut head = [0u8; 16];
    if size < 16 || src.read_exact(&mut head).is_err() || &head[..8] != MAGIC {
        return Err(FieldFileError::Foreign { path: name.into() });
    }
    let version = u32::from_le_bytes(head[8..12].try_into().expect("4 bytes"));
    if !(OLDEST_VERSION..=VERSION).contains(&version) {
        return Err(FieldFileError::Version {
            path: name.into(),
            found: version,
            expected: VERSION,
        });
    }
    if size < 32 {
        return Err(damaged("truncated (no end marker)"));
    }
    let mut trailer = [0u8; 16];
    src.seek(SeekFrom::Start(size - 16)).map_err(io)?;
    src.read_exact(&mut trailer).map_err(io)?;
    if &trailer[12..] != TRAILER_MAGIC {
        return Err(damaged("truncated (no end marker)"));
    }
    let len = u64::from_le_bytes(trailer[..8].try_into().expect("8 bytes"));
    if len != size - 16 {
        return Err(damaged("truncated or extended (length does not match)"));
    }
    let crc = u32::from_le_bytes(trailer[8..12].try_into().expect("4 bytes"));
    src.seek(SeekFrom::Start(16)).map_err(io)?;
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&head);
    let mut r = Reader {
        src: std::io::BufReader::with_capacity(1 << 20, src),
        crc: hasher,
        remaining: len - 16,
    };
    let parsed = parse(&mut r, version);
    // The checksum decides first: a parse error in a damaged file is damage.
    let complete = r.remaining == 0;
    if parsed.is_err() || complete {
        let mut rest = Vec::new();
        let _ = (&mut r.src).take(r.remaining).read_to_end(&mut rest);
        r.crc.update(&rest);
        if r.crc.clone().finalize() != crc {
            return Err(damaged("checksum mismatch"));
        }
    }
    let field = parsed.map_err(|p| damaged(&p))?;
    if !complete {
        return Err(damaged("trailing bytes after the last section"));
    }
    Ok(field)
}

fn fov_axis_code(a: FovAxis) -> u32 {
    match a {
        FovAxis::X => 0,
        FovAxis::Y => 1,
        FovAxis::Diagonal => 2,
        FovAxis::Smaller => 3,
        FovAxis::Larger => 4,
    }
}

/// Parses the sections after the version and flags, checking every count,
/// index, offset and view against the file's own sizes before it is used.
fn parse<R: std::io::Read + Send>(r: &mut Reader<R>, version: u32) -> Result<LightField, String> {
    let header = read_header(r)?;
    let params = FieldParams {
        n: header.n,
        m: header.m,
    };
    let materials = read_materials(r, version)?;
    let primitives = read_primitives(r, materials.len())?;
    let views = read_views(r)?;
    let directions = DirectionSet::hemicube(params.m);
    let (subfields, specular, slots) =
        read_subfields(r, &header, &directions, &primitives, &materials)?;
    let (elements, irradiance) = read_elements(r)?;
    let textures = if version >= 3 {
        let len = r.u32()? as usize;
        let bytes = r.take(len)?;
        textures::decode(&bytes, materials.len(), primitives.len())?
    } else {
        Default::default()
    };
    let lights = if version >= 4 {
        let len = r.u32()? as usize;
        lights::decode(&r.take(len)?)?
    } else {
        Default::default()
    };
    let tints: u64 = subfields.iter().map(|s| s.len() as u64).sum();
    if header.tints != tints {
        return Err(format!(
            "header says {} T-intersections, the subfields hold {tints}",
            header.tints
        ));
    }
    if header.elements != elements.len() as u64 {
        return Err(format!(
            "header says {} elements, the file holds {}",
            header.elements,
            elements.len()
        ));
    }
    let grid = Grid::new(
        Vec3::from_array(header.grid_center),
        header.grid_radius,
        params.n,
    );
    check_links(&subfields, elements.len())?;
    check_elements(
        &elements,
        &irradiance,
        &subfields,
        &grid,
        &directions,
        primitives.len(),
    )?;
    let mut geometry = FieldGeometry {
        params,
        grid,
        element_directions: crate::field::element_directions_of(&primitives, &directions),
        directions,
        surfaces: crate::field::surfaces_of(&primitives),
        rims: crate::field::Rims::new(subfields.len()),
        planes: crate::field::planes_of(&primitives),
        spheres: crate::field::spheres_of(&primitives),
        mesh: crate::field::primitive::mesh_triangles_of(&primitives),
        twins: crate::field::primitive::twins_of(&primitives),
        emitters: crate::field::primitive::emitters_of(&primitives, &materials),
        primitives,
        materials,
        subfields,
        elements,
        textures: Default::default(),
        lights,
    };
    geometry.attach_textures(textures);
    Ok(LightField::new(
        geometry,
        Radiance {
            irradiance,
            slots,
            specular,
        },
        views,
        header.build,
    ))
}

/// The JSON header, with the field's parameters and bounding sphere checked.
fn read_header<R: std::io::Read>(r: &mut Reader<R>) -> Result<Header, String> {
    let json_len = r.u32()? as usize;
    let header: Header =
        serde_json::from_slice(&r.take(json_len)?).map_err(|e| format!("header: {e}"))?;
    FieldParams {
        n: header.n,
        m: header.m,
    }
    .check()?;
    let center = Vec3::from_array(header.grid_center);
    let radius = header.grid_radius;
    if !(center.is_finite() && radius.is_finite() && radius > 0.0) {
        return Err(format!(
            "header: bounding sphere centre {center} radius {radius} is not finite with a positive radius"
        ));
    }
    Ok(header)
}

/// The materials, each checked as a scene's are (from version 4 with its coat).
fn read_materials<R: std::io::Read>(
    r: &mut Reader<R>,
    version: u32,
) -> Result<Vec<Material>, String> {
    let count = r.u32()? as usize;
    // (40 bytes each, at least: the remaining bytes bound the allocation)
    let mut materials = Vec::with_capacity(r.capacity(count, 40));
    for i in 0..count {
        let mut m = Material {
            kd: r.vec3()?,
            ks: r.vec3()?,
            glossiness: r.f32()?,
            emission: r.vec3()?,
            coat: Coat::None,
        };
        if version >= 4 {
            m.coat = match r.u32()? {
                0 => Coat::None,
                1 => {
                    let eta = r.f32()?;
                    Coat::dielectric(eta)
                        .ok_or_else(|| format!("material {i}: coat index eta {eta} is not > 0"))?
                }
                2 => Coat::Conductor {
                    eta: r.vec3()?,
                    k: r.vec3()?,
                },
                3 => {
                    let (eta, kt) = (r.f32()?, r.vec3()?);
                    let thin = match r.u32()? {
                        0 => false,
                        1 => true,
                        other => {
                            return Err(format!(
                                "material {i}: glass thin flag {other} is neither 0 nor 1"
                            ))
                        }
                    };
                    Coat::Glass(
                        crate::scene::coat::Glass::new(eta, kt, thin).ok_or_else(|| {
                            format!("material {i}: glass index eta {eta} is not > 0")
                        })?,
                    )
                }
                other => return Err(format!("material {i}: unknown coat kind {other}")),
            };
        }
        m.check().map_err(|e| format!("material {i}: {e}"))?;
        materials.push(m);
    }
    Ok(materials)
}

/// The primitives, each of a known kind, of an object that exists, with
/// finite and non-degenerate geometry.
fn read_primitives<R: std::io::Read>(
    r: &mut Reader<R>,
    material_count: usize,
) -> Result<Vec<Primitive>, String> {
    let count = r.u32()? as usize;
    // (28 bytes at least each: a sphere)
    let mut primitives = Vec::with_capacity(r.capacity(count, 28));
    for i in 0..count {
        let fail = |e: String| format!("primitive {i}: {e}");
        let object = r.u32()?;
        if object as usize >= material_count {
            return Err(fail(format!(
                "refers to object {object} of {material_count}"
            )));
        }
        let flipped = match r.u32()? {
            0 => false,
            1 => true,
            other => return Err(fail(format!("flipped flag {other} is neither 0 nor 1"))),
        };
        let kind = match r.u32()? {
            0 => PrimKind::Sphere {
                center: r.vec3()?,
                radius: r.f32()?,
            },
            1 => PrimKind::Quad {
                origin: r.vec3()?,
                edge_u: r.vec3()?,
                edge_v: r.vec3()?,
            },
            2 => {
                let c = [r.vec3()?, r.vec3()?, r.vec3()?];
                let n = [r.vec3()?, r.vec3()?, r.vec3()?];
                PrimKind::Triangle {
                    corners: c,
                    normals: n,
                }
            }
            other => return Err(fail(format!("unknown kind {other}"))),
        };
        check_geometry(&kind).map_err(fail)?;
        primitives.push(Primitive {
            object,
            kind,
            flipped,
        });
    }
    Ok(primitives)
}

/// Whether a primitive's geometry is finite and spans some area (as every
/// primitive of a valid scene does).
fn check_geometry(kind: &PrimKind) -> Result<(), String> {
    let (points, normal): (&[Vec3], Vec3) = match kind {
        PrimKind::Sphere { center, radius } => {
            if !(center.is_finite() && radius.is_finite() && *radius > 0.0) {
                return Err(format!(
                    "sphere centre {center} radius {radius} is not finite with a positive radius"
                ));
            }
            return Ok(());
        }
        PrimKind::Quad {
            origin,
            edge_u,
            edge_v,
        } => (&[*origin, *edge_u, *edge_v], edge_u.cross(*edge_v)),
        PrimKind::Triangle { corners: c, .. } => (c, (c[1] - c[0]).cross(c[2] - c[0])),
    };
    if !points.iter().all(|p| p.is_finite()) {
        return Err("coordinates are not finite".into());
    }
    if normal == Vec3::ZERO {
        return Err("degenerate (zero area)".into());
    }
    Ok(())
}

/// The views, each checked as a scene's are.
fn read_views<R: std::io::Read>(r: &mut Reader<R>) -> Result<Vec<View>, String> {
    let count = r.u32()? as usize;
    let mut views = Vec::new();
    for i in 0..count {
        let len = r.u32()? as usize;
        let name =
            String::from_utf8(r.take(len)?).map_err(|_| format!("view {i}: name is not UTF-8"))?;
        let origin = r.vec3()?;
        let forward = r.vec3()?;
        let up = r.vec3()?;
        let fov_deg = r.f32()?;
        let fov_axis = match r.u32()? {
            0 => FovAxis::X,
            1 => FovAxis::Y,
            2 => FovAxis::Diagonal,
            3 => FovAxis::Smaller,
            4 => FovAxis::Larger,
            other => return Err(format!("view {i} ({name}): unknown fov axis {other}")),
        };
        let view = View {
            name,
            origin,
            forward,
            up,
            fov_deg,
            fov_axis,
            width: r.u32()?,
            height: r.u32()?,
            aperture_radius: r.f32()?,
            focus_distance: r.f32()?,
        };
        view.check()
            .map_err(|e| format!("view {i} ({}): {e}", view.name))?;
        views.push(view);
    }
    Ok(views)
}

/// A subfield as decoded, with its specular radiance and slots.
type Decoded = (Subfield, Vec<Half3>, Slots);

/// The subfields, their specular radiance and their slots.
type Subfields = (Vec<Subfield>, Vec<Vec<Half3>>, Vec<Slots>);

/// A stored rectangle: first column, first row, columns, rows.
type Rect = (i32, i32, u32, u32);

/// The subfields, one per direction, each within the grid, decoded and
/// checked ([`crate::fieldfile::codec::decode`]) while the reader goes on, its
/// primitives among the field's and one specular value per specular
/// T-intersection.
fn read_subfields<R: std::io::Read + Send>(
    r: &mut Reader<R>,
    header: &Header,
    directions: &DirectionSet,
    primitives: &[Primitive],
    materials: &[Material],
) -> Result<Subfields, String> {
    let count = r.u32()? as usize;
    if count != directions.len() {
        return Err(format!("{count} subfields, expected {}", directions.len()));
    }
    // A small compressed stream can state a huge field: refuse one that
    // cannot fit before decoding any of it, and decode no more than stated.
    let need = header
        .tints
        .saturating_mul(crate::field::FIELD_BYTES_PER_TINT);
    if let Some(available) = crate::memory::available_memory() {
        if need > available {
            return Err(format!(
                "it states {} T-intersections, about {} MiB to load, more than the {} MiB available",
                header.tints,
                need >> 20,
                available >> 20
            ));
        }
    }
    let mut stated: u64 = 0;
    let specular_prim: Vec<bool> = primitives
        .iter()
        .map(|p| materials[p.object as usize].is_specular())
        .collect();
    let decoded: Vec<std::sync::Mutex<Option<Result<Decoded, String>>>> =
        (0..count).map(|_| std::sync::Mutex::new(None)).collect();
    rayon::scope(|scope| -> Result<(), String> {
        for (k, out) in decoded.iter().enumerate() {
            let (rect, len) =
                read_subfield_head(r, header.n).map_err(|e| format!("subfield {k}: {e}"))?;
            stated += len as u64;
            if stated > header.tints {
                return Err(format!(
                    "subfield {k}: the subfields state more than the header's {} T-intersections",
                    header.tints
                ));
            }
            let size = r.u32()? as usize;
            let blob = r.take(size)?;
            let specular_prim = &specular_prim;
            let radius = header.grid_radius;
            scope.spawn(move |_| {
                let result = crate::fieldfile::codec::decode(&blob, rect, len, radius)
                    .and_then(|(sub, spec)| {
                        if let Some(p) = sub
                            .max_prim_id()
                            .filter(|&p| p as usize >= specular_prim.len())
                        {
                            return Err(format!(
                                "T-intersection refers to primitive {p} of {}",
                                specular_prim.len()
                            ));
                        }
                        let slots = Slots::from_mask(
                            sub.prim_mask(|p| specular_prim[(p & !SAME) as usize]),
                        );
                        if slots.len() != spec.len() {
                            return Err(format!(
                                "{} specular values for {} specular T-intersections",
                                spec.len(),
                                slots.len()
                            ));
                        }
                        Ok((sub, spec, slots))
                    })
                    .map_err(|e| format!("subfield {k}: {e}"));
                if let Ok(mut slot) = out.lock() {
                    *slot = Some(result);
                }
            });
        }
        Ok(())
    })?;
    let mut subfields = Vec::with_capacity(count);
    let mut specular = Vec::with_capacity(count);
    let mut slots = Vec::with_capacity(count);
    for d in decoded {
        let result = d.into_inner().ok().flatten();
        let (sub, spec, slot) = result.ok_or("a subfield was not decoded")??;
        subfields.push(sub);
        specular.push(spec);
        slots.push(slot);
    }
    Ok((subfields, specular, slots))
}

/// A subfield's rectangle (inside the `n x n` grid) and T-intersection count.
fn read_subfield_head<R: std::io::Read>(
    r: &mut Reader<R>,
    n: u32,
) -> Result<(Rect, usize), String> {
    let (i0, j0, cols, rows) = (r.u32()?, r.u32()?, r.u32()?, r.u32()?);
    let len = r.u32()? as usize;
    let inside =
        |first: u32, count: u32| count >= 1 && first.checked_add(count).is_some_and(|end| end <= n);
    if !(inside(i0, cols) && inside(j0, rows)) {
        return Err(format!(
            "rectangle at ({i0}, {j0}) of {cols} x {rows} cells is not inside the {n} x {n} grid"
        ));
    }
    Ok(((i0 as i32, j0 as i32, cols, rows), len))
}

/// The elements' subfield, T-intersection and primitive ids, positions,
/// normals and irradiance (checked by [`check_elements`]).
fn read_elements<R: std::io::Read>(r: &mut Reader<R>) -> Result<(Elements, Vec<Vec3>), String> {
    let count = r.u32()? as usize;
    let subfield: Vec<u32> = r.array(count)?;
    let tint: Vec<u32> = r.array(count)?;
    let prim: Vec<u32> = r.array(count)?;
    // Position, normal and irradiance per element, read as one block.
    let triples: Vec<[f32; 9]> = r.array(count)?;
    let position = triples.iter().map(|e| Vec3::from_slice(&e[0..3])).collect();
    let normal = triples.iter().map(|e| Vec3::from_slice(&e[3..6])).collect();
    let irradiance = triples.iter().map(|e| Vec3::from_slice(&e[6..9])).collect();
    let elements = Elements {
        subfield,
        tint,
        position,
        normal,
        prim,
    };
    Ok((elements, irradiance))
}

/// Every T-intersection's element link names one of the `count` elements.
fn check_links(subfields: &[Subfield], count: usize) -> Result<(), String> {
    for (k, s) in subfields.iter().enumerate() {
        let bad = s
            .linked_elements()
            .iter()
            .find(|&&e| e != NO_ELEMENT && e as usize >= count);
        if let Some(e) = bad {
            return Err(format!(
                "subfield {k}: T-intersection refers to element {e} of {count}"
            ));
        }
    }
    Ok(())
}

/// Every element is a T-intersection of a subfield that exists, on the
/// primitive it names, linked to itself, at that T-intersection's point
/// (within a cell), with a finite normal and irradiance.
fn check_elements(
    e: &Elements,
    irradiance: &[Vec3],
    subfields: &[Subfield],
    grid: &Grid,
    directions: &DirectionSet,
    prim_count: usize,
) -> Result<(), String> {
    for (i, light) in irradiance.iter().enumerate() {
        let fail = |what: String| format!("element {i}: {what}");
        let k = e.subfield[i] as usize;
        let sub = subfields
            .get(k)
            .ok_or_else(|| fail(format!("in subfield {k} of {}", subfields.len())))?;
        let t = e.tint[i] as usize;
        let (ci, cj) = sub.ray_of(t).ok_or_else(|| {
            fail(format!(
                "T-intersection {t} of {} in subfield {k}",
                sub.len()
            ))
        })?;
        let prim = e.prim[i];
        if prim as usize >= prim_count {
            return Err(fail(format!("primitive {prim} of {prim_count}")));
        }
        if sub.primitive(t) != prim || sub.element(t) != i as u32 {
            return Err(fail(format!(
                "names primitive {prim}, its T-intersection {t} lies on {} and reads element {}",
                sub.primitive(t),
                sub.element(t)
            )));
        }
        let (p, n) = (e.position[i], e.normal[i]);
        if !(p.is_finite() && n.is_finite() && light.is_finite()) {
            return Err(fail("position, normal or irradiance is not finite".into()));
        }
        let at = grid.point(directions.get(k), ci, cj, sub.depth(t));
        if (p - at).length() > grid.h {
            return Err(fail(format!("lies at {p}, its T-intersection at {at}")));
        }
    }
    Ok(())
}

struct CrcWriter<'a> {
    inner: &'a mut std::io::BufWriter<std::fs::File>,
    crc: crc32fast::Hasher,
    len: u64,
}

impl CrcWriter<'_> {
    fn bytes(&mut self, b: &[u8]) -> std::io::Result<()> {
        self.crc.update(b);
        self.len += b.len() as u64;
        self.inner.write_all(b)
    }
    fn u32(&mut self, v: u32) -> std::io::Result<()> {
        self.bytes(&v.to_le_bytes())
    }
    fn f32(&mut self, v: f32) -> std::io::Result<()> {
        self.bytes(&v.to_le_bytes())
    }
    fn vec3(&mut self, v: Vec3) -> std::io::Result<()> {
        self.bytes(bytemuck::cast_slice(&v.to_array()))
    }
}

struct Reader<R: std::io::Read> {
    src: std::io::BufReader<R>,
    crc: crc32fast::Hasher,
    remaining: u64,
}

impl<R: std::io::Read> Reader<R> {
    fn fill(&mut self, buf: &mut [u8]) -> Result<(), String> {
        use std::io::Read;
        if buf.len() as u64 > self.remaining {
            return Err(format!(
                "a section runs past the end ({} bytes left)",
                self.remaining
            ));
        }
        self.src
            .read_exact(buf)
            .map_err(|e| format!("read failed: {e}"))?;
        self.crc.update(buf);
        self.remaining -= buf.len() as u64;
        Ok(())
    }
    /// How many of `count` values of at least `bytes` bytes each the
    /// remaining bytes can hold: a bound for an allocation ahead of them.
    fn capacity(&self, count: usize, bytes: u64) -> usize {
        count.min((self.remaining / bytes) as usize)
    }
    fn take(&mut self, n: usize) -> Result<Vec<u8>, String> {
        if n as u64 > self.remaining {
            return Err(format!(
                "a section runs past the end ({} bytes left)",
                self.remaining
            ));
        }
        let mut v = vec![0u8; n];
        self.fill(&mut v)?;
        Ok(v)
    }
    fn u32(&mut self) -> Result<u32, String> {
        let mut b = [0u8; 4];
        self.fill(&mut b)?;
        Ok(u32::from_le_bytes(b))
    }
    fn f32(&mut self) -> Result<f32, String> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn vec3(&mut self) -> Result<Vec3, String> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }
    /// Reads `count` little-endian values straight into a vector (the
    /// supported targets are little endian).
    fn array<T: bytemuck::Pod>(&mut self, count: usize) -> Result<Vec<T>, String> {
        let n = count
            .checked_mul(std::mem::size_of::<T>())
            .ok_or("array size overflows")?;
        if n as u64 > self.remaining {
            return Err(format!(
                "a section runs past the end ({} bytes left)",
                self.remaining
            ));
        }
        let mut v = vec![T::zeroed(); count];
        self.fill(bytemuck::cast_slice_mut(&mut v))?;
        Ok(v)
    }
}

/// The materials section: count, then each one's channels and coat.
fn write_materials(w: &mut CrcWriter, materials: &[Material]) -> std::io::Result<()> {
    w.u32(materials.len() as u32)?;
    for m in materials {
        w.vec3(m.kd)?;
        w.vec3(m.ks)?;
        w.f32(m.glossiness)?;
        w.vec3(m.emission)?;
        match m.coat {
            Coat::None => w.u32(0)?,
            Coat::Dielectric(d) => {
                w.u32(1)?;
                w.f32(d.eta())?;
            }
            Coat::Conductor { eta, k } => {
                w.u32(2)?;
                w.vec3(eta)?;
                w.vec3(k)?;
            }
            Coat::Glass(g) => {
                w.u32(3)?;
                w.f32(g.eta())?;
                w.vec3(g.kt)?;
                w.u32(g.thin as u32)?;
            }
        }
    }
    Ok(())
}

/// The primitives section: count, then each one's object, side and shape.
fn write_primitives(w: &mut CrcWriter, primitives: &[Primitive]) -> std::io::Result<()> {
    w.u32(primitives.len() as u32)?;
    for p in primitives {
        w.u32(p.object)?;
        w.u32(p.flipped as u32)?;
        match p.kind {
            PrimKind::Sphere { center, radius } => {
                w.u32(0)?;
                w.vec3(center)?;
                w.f32(radius)?;
            }
            PrimKind::Quad {
                origin,
                edge_u,
                edge_v,
            } => {
                w.u32(1)?;
                w.vec3(origin)?;
                w.vec3(edge_u)?;
                w.vec3(edge_v)?;
            }
            PrimKind::Triangle { corners, normals } => {
                w.u32(2)?;
                for c in corners.iter().chain(normals.iter()) {
                    w.vec3(*c)?;
                }
            }
        }
    }
    Ok(())
}

/// The views section.
fn write_views(w: &mut CrcWriter, views: &[View]) -> std::io::Result<()> {
    w.u32(views.len() as u32)?;
    for v in views {
        w.u32(v.name.len() as u32)?;
        w.bytes(v.name.as_bytes())?;
        w.vec3(v.origin)?;
        w.vec3(v.forward)?;
        w.vec3(v.up)?;
        w.f32(v.fov_deg)?;
        w.u32(fov_axis_code(v.fov_axis))?;
        w.u32(v.width)?;
        w.u32(v.height)?;
        w.f32(v.aperture_radius)?;
        w.f32(v.focus_distance)?;
    }
    Ok(())
}

/// The subfields section: count, then each one's rectangle, T-intersection
/// count and compressed arrays (with its specular radiance).
fn write_subfields(
    w: &mut CrcWriter,
    subfields: &[Subfield],
    specular: &[Vec<Half3>],
) -> std::io::Result<()> {
    w.u32(subfields.len() as u32)?;
    // Encode and compress the subfields in parallel, a batch at a time
    // (so the compressed file is never all in memory), write them in order.
    const BATCH: usize = 32;
    for (subs, specs) in subfields.chunks(BATCH).zip(specular.chunks(BATCH)) {
        let blobs: Vec<Vec<u8>> = subs
            .par_iter()
            .zip(specs.par_iter())
            .map(|(s, spec)| crate::fieldfile::codec::encode(s, spec))
            .collect();
        for (s, blob) in subs.iter().zip(&blobs) {
            w.u32(s.i0 as u32)?;
            w.u32(s.j0 as u32)?;
            w.u32(s.cols)?;
            w.u32(s.rows)?;
            w.u32(s.len() as u32)?;
            w.u32(blob.len() as u32)?;
            w.bytes(blob)?;
        }
    }
    Ok(())
}

/// The elements section: count, their subfields, T-intersections and
/// primitives, then each one's position, normal and irradiance.
fn write_elements(w: &mut CrcWriter, e: &Elements, irradiance: &[Vec3]) -> std::io::Result<()> {
    w.u32(e.len() as u32)?;
    w.bytes(bytemuck::cast_slice(&e.subfield))?;
    w.bytes(bytemuck::cast_slice(&e.tint))?;
    w.bytes(bytemuck::cast_slice(&e.prim))?;
    for ((&position, &normal), &irradiance) in e.position.iter().zip(&e.normal).zip(irradiance) {
        w.vec3(position)?;
        w.vec3(normal)?;
        w.vec3(irradiance)?;
    }
    Ok(())
}
