//! Writing a field file: the sections in order through a CRC-32 writer,
//! then the trailer.

use super::{BuildInfo, FieldFileError, LightField, TRAILER_MAGIC};
use crate::atomic_write::write_atomically_with;
use crate::field::primitive::{PrimKind, Primitive};
use crate::field::{Elements, FieldGeometry, Subfield};
use crate::propagate::{Half3, Radiance};
use crate::scene::{Coat, FovAxis, Material, View};
use glam::Vec3;
use rayon::prelude::*;
use std::io::Write;
use std::path::Path;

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
    save_parts_shared(path, geometry, radiance, views, build, &crate::share::Alone)
}

/// [`save_parts`] of a geometry the processes of `share` hold parts of
/// (see [`FieldGeometry::partition`]), called by all of them: process 0
/// writes the file, receiving the others' subfields already encoded, a
/// batch at a time in file order, so that no process holds the whole
/// field; the others only send theirs.
pub fn save_parts_shared(
    path: &Path,
    geometry: &FieldGeometry,
    radiance: &Radiance,
    views: &[View],
    build: &BuildInfo,
    share: &dyn crate::share::Share,
) -> Result<(), FieldFileError> {
    if geometry.partition.is_some() && share.rank() != 0 {
        subfield_batches(geometry, &radiance.specular, share, &mut |_| Ok(()))
            .expect("sending writes nothing");
        return Ok(());
    }
    let name = path.display().to_string();
    write_atomically_with(path, |file| {
        let mut w = CrcWriter {
            inner: file,
            crc: crc32fast::Hasher::new(),
            len: 0,
        };
        LightField::write_payload(&mut w, geometry, radiance, views, build, share)?;
        let crc = w.crc.clone().finalize();
        let len = w.len;
        let file = w.inner;
        file.write_all(&len.to_le_bytes())?;
        file.write_all(&crc.to_le_bytes())?;
        file.write_all(TRAILER_MAGIC)
    })
    .map_err(|source| FieldFileError::Io { path: name, source })
}

pub(super) fn fov_axis_code(a: FovAxis) -> u32 {
    match a {
        FovAxis::X => 0,
        FovAxis::Y => 1,
        FovAxis::Diagonal => 2,
        FovAxis::Smaller => 3,
        FovAxis::Larger => 4,
    }
}

pub(super) struct CrcWriter<'a> {
    pub(super) inner: &'a mut std::io::BufWriter<std::fs::File>,
    pub(super) crc: crc32fast::Hasher,
    pub(super) len: u64,
}

impl CrcWriter<'_> {
    pub(super) fn bytes(&mut self, b: &[u8]) -> std::io::Result<()> {
        self.crc.update(b);
        self.len += b.len() as u64;
        self.inner.write_all(b)
    }
    pub(super) fn u32(&mut self, v: u32) -> std::io::Result<()> {
        self.bytes(&v.to_le_bytes())
    }
    pub(super) fn f32(&mut self, v: f32) -> std::io::Result<()> {
        self.bytes(&v.to_le_bytes())
    }
    pub(super) fn vec3(&mut self, v: Vec3) -> std::io::Result<()> {
        self.bytes(bytemuck::cast_slice(&v.to_array()))
    }
}

/// The materials section: count, then each one's channels and coat.
pub(super) fn write_materials(w: &mut CrcWriter, materials: &[Material]) -> std::io::Result<()> {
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
pub(super) fn write_primitives(w: &mut CrcWriter, primitives: &[Primitive]) -> std::io::Result<()> {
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
pub(super) fn write_views(w: &mut CrcWriter, views: &[View]) -> std::io::Result<()> {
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
pub(super) fn write_subfields(
    w: &mut CrcWriter,
    subfields: &[Subfield],
    specular: &[Vec<Half3>],
) -> std::io::Result<()> {
    w.u32(subfields.len() as u32)?;
    // Encode and compress the subfields in parallel, a batch at a time
    // (so the compressed file is never all in memory), write them in order.
    pub(super) const BATCH: usize = 32;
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

/// One subfield's record in the subfields section: its rectangle,
/// T-intersection count, the compressed arrays' length and the arrays.
fn subfield_record(s: &Subfield, spec: &[Half3]) -> Vec<u8> {
    let blob = crate::fieldfile::codec::encode(s, spec);
    let mut out = Vec::with_capacity(24 + blob.len());
    for v in [
        s.i0 as u32,
        s.j0 as u32,
        s.cols,
        s.rows,
        s.len() as u32,
        blob.len() as u32,
    ] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&blob);
    out
}

/// The subfields section of a partitioned geometry: every process encodes
/// the subfields of a batch it holds, and `write` receives every
/// subfield's record in order, from whichever process holds it.
pub(super) fn subfield_batches(
    geometry: &FieldGeometry,
    specular: &[Vec<Half3>],
    share: &dyn crate::share::Share,
    write: &mut dyn FnMut(&[u8]) -> std::io::Result<()>,
) -> std::io::Result<()> {
    pub(super) const BATCH: usize = 32;
    let part = geometry.partition.as_ref().expect("a partitioned geometry");
    let count = geometry.subfields.len();
    for batch in (0..count).collect::<Vec<_>>().chunks(BATCH) {
        let mine: Vec<Vec<u8>> = batch
            .par_iter()
            .filter(|&&k| part.holds(k))
            .map(|&k| subfield_record(&geometry.subfields[k], &specular[k]))
            .collect();
        let all = share.all_gather(&mine.concat());
        drop(mine);
        let mut at = vec![0usize; all.len()];
        for &k in batch {
            let o = part.owner[k] as usize;
            let bytes = &all[o][at[o]..];
            let blob = u32::from_le_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]) as usize;
            write(&bytes[..24 + blob])?;
            at[o] += 24 + blob;
        }
    }
    Ok(())
}

/// The elements section: count, their subfields, T-intersections and
/// primitives, then each one's position, normal and irradiance.
pub(super) fn write_elements(
    w: &mut CrcWriter,
    e: &Elements,
    irradiance: &[Vec3],
) -> std::io::Result<()> {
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
