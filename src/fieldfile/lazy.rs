//! Reading a field file too large to hold in memory. One streaming pass
//! checksums the whole file and reads every section but the subfields,
//! noting where each subfield's compressed block lies (and its own CRC-32);
//! a second pass decodes every block once, checks it as the full read does
//! (the subfield, its links, the elements that lie in it) and drops it. The
//! subfields are then decoded again from the file on first use
//! ([`FileSource`], positional reads) into a cache bounded by a memory
//! budget ([`LazySubfields`]).

use super::read::{
    check_counts, check_element, check_rest, damaged, decode_subfield, open_frame,
    read_counted_head, read_elements, read_header, read_materials, read_primitives,
    read_textures_and_lights, read_views, Reader, Rect,
};
use super::{FieldFileError, Header, LightField, MAGIC};
use crate::field::directions::DirectionSet;
use crate::field::textures::FieldTextures;
use crate::field::{
    Elements, FieldGeometry, FieldParams, GeometryParts, Grid, LazySubfields, SubfieldData,
    SubfieldHead, SubfieldSource, FIELD_BYTES_PER_TINT, NO_ELEMENT,
};
use crate::propagate::Radiance;
use crate::scene::lights::Lights;
use crate::scene::{Material, View};
use glam::Vec3;
use rayon::prelude::*;
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::sync::Arc;

/// Where one subfield's compressed block lies in the file.
#[derive(Debug, Clone, Copy)]
struct Block {
    rect: Rect,
    len: usize,
    offset: u64,
    size: usize,
    /// CRC-32 of the block's bytes, taken in the checksummed pass.
    crc: u32,
}

/// The field file a lazily read field decodes its subfields from.
struct FileSource {
    name: String,
    file: File,
    blocks: Vec<Block>,
    radius: f32,
    /// Which primitives are specular (their T-intersections have slots).
    specular_prim: Vec<bool>,
}

impl FileSource {
    /// Reads block `k`, checks it against the CRC-32 taken on load, and
    /// decodes and checks the subfield (the error without the file's name).
    fn decode(&self, k: usize) -> Result<SubfieldData, String> {
        let b = &self.blocks[k];
        let mut blob = vec![0u8; b.size];
        self.file
            .read_exact_at(&mut blob, b.offset)
            .map_err(|e| format!("reading its block at byte {}: {e}", b.offset))?;
        if crc32fast::hash(&blob) != b.crc {
            return Err(format!(
                "its block at byte {} differs from the one checked on load (checksum)",
                b.offset
            ));
        }
        let (sub, specular, slots) =
            decode_subfield(&blob, b.rect, b.len, self.radius, &self.specular_prim)?;
        Ok(SubfieldData::new(sub, slots, specular))
    }
}

impl SubfieldSource for FileSource {
    fn read(&self, k: usize) -> Result<SubfieldData, String> {
        self.decode(k)
            .map_err(|e| format!("{}: damaged field file: subfield {k}: {e}", self.name))
    }
}

/// Everything a field file holds but its subfields' contents.
struct Skimmed {
    header: Header,
    materials: Vec<Material>,
    primitives: Vec<crate::field::primitive::Primitive>,
    views: Vec<View>,
    blocks: Vec<Block>,
    elements: Elements,
    irradiance: Vec<Vec3>,
    textures: FieldTextures,
    lights: Lights,
}

/// The T-intersections the header of the field file at `path` states, if
/// it reads as one (checked no further: the load that follows checks all).
pub(super) fn stated_tints(path: &Path) -> Option<u64> {
    let mut file = File::open(path).ok()?;
    let mut head = [0u8; 20];
    file.read_exact(&mut head).ok()?;
    if &head[..8] != MAGIC {
        return None;
    }
    let len = u32::from_le_bytes(head[16..20].try_into().ok()?) as usize;
    if len > 1 << 24 {
        return None;
    }
    let mut json = vec![0u8; len];
    file.read_exact(&mut json).ok()?;
    let header: Header = serde_json::from_slice(&json).ok()?;
    Some(header.tints)
}

/// Reads the field file `file` (`size` bytes, named `name` in messages)
/// with its subfields decoded on first use into a cache of `budget` bytes:
/// checksum and sections first, then every subfield checked one at a time.
pub(super) fn read_field_lazy(
    file: File,
    size: u64,
    name: &str,
    budget: u64,
) -> Result<LightField, FieldFileError> {
    let io = |source| FieldFileError::Io {
        path: name.to_string(),
        source,
    };
    let (mut r, version, crc) = open_frame(file.try_clone().map_err(io)?, size, name)?;
    let skimmed = skim(&mut r, version);
    let complete = r.remaining == 0;
    check_rest(r, crc, name)?;
    let s = skimmed.map_err(|p| damaged(name, &p))?;
    if !complete {
        return Err(damaged(name, "trailing bytes after the last section"));
    }
    // Before any block is decoded: the cache must hold the largest.
    check_budget(name, &s.blocks, budget)?;
    let source = FileSource {
        name: name.to_string(),
        file,
        blocks: s.blocks.clone(),
        radius: s.header.grid_radius,
        specular_prim: s
            .primitives
            .iter()
            .map(|p| s.materials[p.object as usize].is_specular())
            .collect(),
    };
    let params = FieldParams {
        n: s.header.n,
        m: s.header.m,
    };
    let grid = Grid::new(
        Vec3::from_array(s.header.grid_center),
        s.header.grid_radius,
        params.n,
    );
    let directions = DirectionSet::hemicube(params.m);
    let heads = check_blocks(&source, &s, &grid, &directions).map_err(|p| damaged(name, &p))?;
    let mut geometry = FieldGeometry::assemble(GeometryParts {
        params,
        grid,
        directions,
        primitives: s.primitives,
        materials: s.materials,
        subfields: Vec::new(),
        elements: s.elements,
        lights: s.lights,
    });
    geometry.attach_textures(s.textures);
    geometry.lazy = Some(Arc::new(LazySubfields::new(
        Box::new(source),
        heads,
        budget,
    )));
    let radiance = Radiance {
        irradiance: s.irradiance,
        slots: Vec::new(),
        specular: Vec::new(),
    };
    Ok(LightField::new(geometry, radiance, s.views, s.header.build))
}

/// Refuses a budget that cannot hold the largest of `blocks`' subfields
/// decoded, saying what it needs (not a damaged file: a budget too small).
fn check_budget(name: &str, blocks: &[Block], budget: u64) -> Result<(), FieldFileError> {
    let Some((k, block)) = blocks.iter().enumerate().max_by_key(|(_, b)| b.len) else {
        return Ok(());
    };
    let need = block.len as u64 * FIELD_BYTES_PER_TINT;
    if need <= budget {
        return Ok(());
    }
    Err(FieldFileError::Budget {
        path: name.to_string(),
        problem: format!(
            "a memory budget of {} cannot hold its largest subfield ({k}: {} \
             T-intersections, about {} decoded); it needs at least {} (`vlf render \
             --memory-budget`; a frame reads several subfields, so a few times that \
             keeps it fast)",
            crate::memory::human_bytes(budget),
            block.len,
            crate::memory::human_bytes(need),
            crate::memory::human_bytes(need),
        ),
    })
}

/// The sections after the version and flags, checked as the full read
/// checks them, with the subfields' blocks located but not decoded.
fn skim<R: Read + Send>(r: &mut Reader<R>, version: u32) -> Result<Skimmed, String> {
    let header = read_header(r)?;
    let materials = read_materials(r, version)?;
    let primitives = read_primitives(r, materials.len())?;
    let views = read_views(r)?;
    let blocks = skim_subfields(r, &header)?;
    let (elements, irradiance) = read_elements(r)?;
    let (textures, lights) = read_textures_and_lights(r, version, &materials, &primitives)?;
    let tints: u64 = blocks.iter().map(|b| b.len as u64).sum();
    check_counts(&header, tints, &elements)?;
    Ok(Skimmed {
        header,
        materials,
        primitives,
        views,
        blocks,
        elements,
        irradiance,
        textures,
        lights,
    })
}

/// Each subfield's head and where its block lies, the block read through
/// the checksum and hashed on its own.
fn skim_subfields<R: Read + Send>(
    r: &mut Reader<R>,
    header: &Header,
) -> Result<Vec<Block>, String> {
    let count = r.u32()? as usize;
    let expected = DirectionSet::hemicube(header.m).len();
    if count != expected {
        return Err(format!("{count} subfields, expected {expected}"));
    }
    let mut stated: u64 = 0;
    let mut blocks = Vec::with_capacity(count);
    for k in 0..count {
        let (rect, len) = read_counted_head(r, header, k, &mut stated)?;
        let size = r.u32()? as usize;
        let offset = r.position();
        let blob = r.take(size)?;
        blocks.push(Block {
            rect,
            len,
            offset,
            size,
            crc: crc32fast::hash(&blob),
        });
    }
    Ok(blocks)
}

/// Decodes every subfield once (a few at a time, each dropped after), and
/// checks it, its links and the elements that lie in it; returns what is
/// known of each without decoding it again.
fn check_blocks(
    source: &FileSource,
    s: &Skimmed,
    grid: &Grid,
    directions: &DirectionSet,
) -> Result<Vec<SubfieldHead>, String> {
    let count = source.blocks.len();
    let e = &s.elements;
    let mut by_subfield: Vec<Vec<usize>> = vec![Vec::new(); count];
    for i in 0..e.len() {
        let k = e.subfield[i] as usize;
        by_subfield
            .get_mut(k)
            .ok_or_else(|| format!("element {i}: in subfield {k} of {count}"))?
            .push(i);
    }
    let prim_count = s.primitives.len();
    let heads: Vec<Result<SubfieldHead, String>> = (0..count)
        .into_par_iter()
        .map(|k| {
            let data = source.decode(k).map_err(|e| format!("subfield {k}: {e}"))?;
            let sub = &data.sub;
            let bad = sub
                .linked_elements()
                .iter()
                .find(|&&l| l != NO_ELEMENT && l as usize >= e.len());
            if let Some(l) = bad {
                return Err(format!(
                    "subfield {k}: T-intersection refers to element {l} of {}",
                    e.len()
                ));
            }
            for &i in &by_subfield[k] {
                check_element(e, &s.irradiance, i, sub, grid, directions, prim_count)?;
            }
            Ok(SubfieldHead {
                i0: sub.i0,
                j0: sub.j0,
                cols: sub.cols,
                rows: sub.rows,
                len: sub.len() as u32,
                bytes: data.bytes(),
            })
        })
        .collect();
    heads.into_iter().collect()
}
