//! Reading a field file: the trailer and CRC checked first, then each
//! section parsed and checked (geometry, links, elements) into a
//! [`LightField`](super::LightField), every refusal naming the file and what is wrong.

use super::{
    lights, textures, FieldFileError, Header, LightField, MAGIC, OLDEST_VERSION, TRAILER_MAGIC,
    VERSION,
};
use crate::field::directions::DirectionSet;
use crate::field::primitive::{PrimKind, Primitive};
use crate::field::textures::FieldTextures;
use crate::field::{
    Elements, FieldGeometry, FieldParams, GeometryParts, Grid, Subfield, NO_ELEMENT, SAME,
};
use crate::propagate::{Half3, Radiance, Slots};
use crate::scene::lights::Lights;
use crate::scene::{Coat, FovAxis, Material, View};
use glam::Vec3;

/// Reads a field of `size` bytes from `src`: magic, version and trailer
/// first, then one streaming pass that parses and checksums; the result is
/// returned only if the checksum matches, so a damaged file is never half-read.
pub(super) fn read_field<R: std::io::Read + std::io::Seek + Send>(
    src: R,
    size: u64,
    name: &str,
) -> Result<LightField, FieldFileError> {
    let (mut r, version, crc) = open_frame(src, size, name)?;
    let parsed = parse(&mut r, version);
    let complete = r.remaining == 0;
    check_rest(r, crc, name)?;
    let field = parsed.map_err(|p| damaged(name, &p))?;
    if !complete {
        return Err(damaged(name, "trailing bytes after the last section"));
    }
    Ok(field)
}

/// The refusal of file `name` as damaged, saying what is wrong.
pub(super) fn damaged(name: &str, problem: &str) -> FieldFileError {
    FieldFileError::Damaged {
        path: name.to_string(),
        problem: problem.to_string(),
    }
}

/// Checks the magic, the version and the trailer of a field of `size`
/// bytes, and returns a reader positioned after the flags (checksumming
/// what it reads), the version and the checksum the trailer states.
pub(super) fn open_frame<R: std::io::Read + std::io::Seek>(
    mut src: R,
    size: u64,
    name: &str,
) -> Result<(Reader<R>, u32, u32), FieldFileError> {
    use std::io::SeekFrom;
    let damaged = |problem: &str| damaged(name, problem);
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
    let r = Reader {
        src: std::io::BufReader::with_capacity(1 << 20, src),
        crc: hasher,
        remaining: len - 16,
        end: len,
    };
    Ok((r, version, crc))
}

/// After the sections were parsed (successfully or not): checksums the
/// bytes left and compares with `crc`. The checksum decides first: a parse
/// error in a damaged file is damage.
pub(super) fn check_rest<R: std::io::Read>(
    mut r: Reader<R>,
    crc: u32,
    name: &str,
) -> Result<(), FieldFileError> {
    use std::io::Read;
    let mut rest = [0u8; 1 << 16];
    loop {
        let want = r.remaining.min(rest.len() as u64) as usize;
        match r.src.read(&mut rest[..want]) {
            Ok(got) if got > 0 => {
                r.crc.update(&rest[..got]);
                r.remaining -= got as u64;
            }
            _ => break,
        }
    }
    if r.crc.finalize() != crc {
        return Err(damaged(name, "checksum mismatch"));
    }
    Ok(())
}

/// Parses the sections after the version and flags, checking every count,
/// index, offset and view against the file's own sizes before it is used.
pub(super) fn parse<R: std::io::Read + Send>(
    r: &mut Reader<R>,
    version: u32,
) -> Result<LightField, String> {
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
    let (textures, lights) = read_textures_and_lights(r, version, &materials, &primitives)?;
    let tints: u64 = subfields.iter().map(|s| s.len() as u64).sum();
    check_counts(&header, tints, &elements)?;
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
    let mut geometry = FieldGeometry::assemble(GeometryParts {
        params,
        grid,
        directions,
        primitives,
        materials,
        subfields,
        elements,
        lights,
    });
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

/// The textures section (format 3 on) and the lights section (4 on).
pub(super) fn read_textures_and_lights<R: std::io::Read + Send>(
    r: &mut Reader<R>,
    version: u32,
    materials: &[Material],
    primitives: &[Primitive],
) -> Result<(FieldTextures, Lights), String> {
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
    Ok((textures, lights))
}

/// Refuses a file whose header's counts of T-intersections and elements
/// differ from what its sections hold.
pub(super) fn check_counts(header: &Header, tints: u64, elements: &Elements) -> Result<(), String> {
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
    Ok(())
}

/// The JSON header, with the field's parameters and bounding sphere checked.
pub(super) fn read_header<R: std::io::Read>(r: &mut Reader<R>) -> Result<Header, String> {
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
pub(super) fn read_materials<R: std::io::Read>(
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
pub(super) fn read_primitives<R: std::io::Read>(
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
pub(super) fn check_geometry(kind: &PrimKind) -> Result<(), String> {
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
pub(super) fn read_views<R: std::io::Read>(r: &mut Reader<R>) -> Result<Vec<View>, String> {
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
pub(super) type Decoded = (Subfield, Vec<Half3>, Slots);

/// The subfields, their specular radiance and their slots.
pub(super) type Subfields = (Vec<Subfield>, Vec<Vec<Half3>>, Vec<Slots>);

/// A stored rectangle: first column, first row, columns, rows.
pub(super) type Rect = (i32, i32, u32, u32);

/// The subfields, one per direction, each within the grid, decoded and
/// checked ([`crate::fieldfile::codec::decode`]) while the reader goes on, its
/// primitives among the field's and one specular value per specular
/// T-intersection.
pub(super) fn read_subfields<R: std::io::Read + Send>(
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
    refuse_unloadable(header)?;
    let mut stated: u64 = 0;
    let specular_prim: Vec<bool> = primitives
        .iter()
        .map(|p| materials[p.object as usize].is_specular())
        .collect();
    let decoded: Vec<std::sync::Mutex<Option<Result<Decoded, String>>>> =
        (0..count).map(|_| std::sync::Mutex::new(None)).collect();
    rayon::scope(|scope| -> Result<(), String> {
        for (k, out) in decoded.iter().enumerate() {
            let (rect, len) = read_counted_head(r, header, k, &mut stated)?;
            let size = r.u32()? as usize;
            let blob = r.take(size)?;
            let specular_prim = &specular_prim;
            let radius = header.grid_radius;
            scope.spawn(move |_| {
                let result = decode_subfield(&blob, rect, len, radius, specular_prim)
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

/// Refuses a field whose stated T-intersections would not fit in the
/// memory available, before any of it is decoded.
fn refuse_unloadable(header: &Header) -> Result<(), String> {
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
    Ok(())
}

/// One subfield decoded from its compressed `blob` (rectangle `rect`, `len`
/// T-intersections), with its specular slots (`specular_prim`: which
/// primitives are specular), checked against the primitives and the
/// specular values stored.
pub(super) fn decode_subfield(
    blob: &[u8],
    rect: Rect,
    len: usize,
    radius: f32,
    specular_prim: &[bool],
) -> Result<Decoded, String> {
    let (sub, spec) = crate::fieldfile::codec::decode(blob, rect, len, radius)?;
    if let Some(p) = sub
        .max_prim_id()
        .filter(|&p| p as usize >= specular_prim.len())
    {
        return Err(format!(
            "T-intersection refers to primitive {p} of {}",
            specular_prim.len()
        ));
    }
    let slots = Slots::from_mask(sub.prim_mask(|p| specular_prim[(p & !SAME) as usize]));
    if slots.len() != spec.len() {
        return Err(format!(
            "{} specular values for {} specular T-intersections",
            spec.len(),
            slots.len()
        ));
    }
    Ok((sub, spec, slots))
}

/// Subfield `k`'s head ([`read_subfield_head`]), its T-intersections added
/// to `stated`, which may not pass the header's count.
pub(super) fn read_counted_head<R: std::io::Read>(
    r: &mut Reader<R>,
    header: &Header,
    k: usize,
    stated: &mut u64,
) -> Result<(Rect, usize), String> {
    let (rect, len) = read_subfield_head(r, header.n).map_err(|e| format!("subfield {k}: {e}"))?;
    *stated += len as u64;
    if *stated > header.tints {
        return Err(format!(
            "subfield {k}: the subfields state more than the header's {} T-intersections",
            header.tints
        ));
    }
    Ok((rect, len))
}

/// A subfield's rectangle (inside the `n x n` grid) and T-intersection count.
pub(super) fn read_subfield_head<R: std::io::Read>(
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
pub(super) fn read_elements<R: std::io::Read>(
    r: &mut Reader<R>,
) -> Result<(Elements, Vec<Vec3>), String> {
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
pub(super) fn check_links(subfields: &[Subfield], count: usize) -> Result<(), String> {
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
pub(super) fn check_elements(
    e: &Elements,
    irradiance: &[Vec3],
    subfields: &[Subfield],
    grid: &Grid,
    directions: &DirectionSet,
    prim_count: usize,
) -> Result<(), String> {
    for i in 0..irradiance.len() {
        let k = e.subfield[i] as usize;
        let sub = subfields
            .get(k)
            .ok_or_else(|| format!("element {i}: in subfield {k} of {}", subfields.len()))?;
        check_element(e, irradiance, i, sub, grid, directions, prim_count)?;
    }
    Ok(())
}

/// [`check_elements`] for element `i`, which lies in subfield `sub`.
pub(super) fn check_element(
    e: &Elements,
    irradiance: &[Vec3],
    i: usize,
    sub: &Subfield,
    grid: &Grid,
    directions: &DirectionSet,
    prim_count: usize,
) -> Result<(), String> {
    let light = &irradiance[i];
    let k = e.subfield[i] as usize;
    let fail = |what: String| format!("element {i}: {what}");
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
    Ok(())
}

pub(super) struct Reader<R: std::io::Read> {
    pub(super) src: std::io::BufReader<R>,
    pub(super) crc: crc32fast::Hasher,
    pub(super) remaining: u64,
    /// Where the payload ends (the trailer's offset in the file).
    pub(super) end: u64,
}

impl<R: std::io::Read> Reader<R> {
    pub(super) fn fill(&mut self, buf: &mut [u8]) -> Result<(), String> {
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
    /// The offset in the file of the next byte to read.
    pub(super) fn position(&self) -> u64 {
        self.end - self.remaining
    }
    /// How many of `count` values of at least `bytes` bytes each the
    /// remaining bytes can hold: a bound for an allocation ahead of them.
    pub(super) fn capacity(&self, count: usize, bytes: u64) -> usize {
        count.min((self.remaining / bytes) as usize)
    }
    pub(super) fn take(&mut self, n: usize) -> Result<Vec<u8>, String> {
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
    pub(super) fn u32(&mut self) -> Result<u32, String> {
        let mut b = [0u8; 4];
        self.fill(&mut b)?;
        Ok(u32::from_le_bytes(b))
    }
    pub(super) fn f32(&mut self) -> Result<f32, String> {
        Ok(f32::from_bits(self.u32()?))
    }
    pub(super) fn vec3(&mut self) -> Result<Vec3, String> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }
    /// Reads `count` little-endian values straight into a vector (the
    /// supported targets are little endian).
    pub(super) fn array<T: bytemuck::Pod>(&mut self, count: usize) -> Result<Vec<T>, String> {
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
