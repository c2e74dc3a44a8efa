//! The compact on-disk encoding of one subfield: per-ray counts, 16-bit
//! depths and element ids predicted from the neighbouring ray, a primitive
//! palette, half-float specular radiance; then zstd.
//!
//! Owns only bytes <-> subfield arrays; the file layout around it is in
//! `fieldfile`. Depth is quantised to `2R / 65535` (the ray spacing is at
//! least `2R / 20000`), which decoding and re-encoding reproduce exactly.

use crate::field::{PrimIndex, Subfield};
use crate::propagate::Half3;

const ZSTD_LEVEL: i32 = 1;

/// For each T-intersection, the index of its predictor: the T-intersection
/// at the same position in the ray to the left, else the previous one in
/// this ray, else none. `start(r)` is where ray `r` starts (row-major,
/// `start(cols * rows)` the total).
fn predictors(cols: u32, rows: u32, start: impl Fn(usize) -> usize) -> Vec<u32> {
    let total = start((cols * rows) as usize);
    let mut pred = vec![u32::MAX; total];
    for cj in 0..rows {
        for ci in 0..cols {
            let r = (cj * cols + ci) as usize;
            let (a, b) = (start(r), start(r + 1));
            let left = (ci > 0).then(|| (start(r - 1), a));
            for (q, slot) in pred[a..b].iter_mut().enumerate() {
                *slot = match left {
                    Some((la, lb)) if la + q < lb => (la + q) as u32,
                    _ if q > 0 => (a + q - 1) as u32,
                    _ => u32::MAX,
                };
            }
        }
    }
    pred
}

/// Calls `f(t, predictor)` for every T-intersection in order, with the same
/// predictor as [`predictors`] (offsets: `cols * rows + 1` CSR values), without
/// building the table.
fn for_each_prediction(
    cols: u32,
    rows: u32,
    offsets: &[u32],
    mut f: impl FnMut(usize, Option<usize>),
) {
    for cj in 0..rows {
        for ci in 0..cols {
            let r = (cj * cols + ci) as usize;
            let (a, b) = (offsets[r] as usize, offsets[r + 1] as usize);
            let left_len = if ci > 0 {
                a - offsets[r - 1] as usize
            } else {
                0
            };
            let left = a - left_len;
            for q in 0..b - a {
                let pred = if q < left_len {
                    Some(left + q)
                } else if q > 0 {
                    Some(a + q - 1)
                } else {
                    None
                };
                f(a + q, pred);
            }
        }
    }
}

/// Encodes a subfield's arrays and specular radiance, compressed.
pub fn encode(sub: &Subfield, specular: &[Half3]) -> Vec<u8> {
    let mut out = Vec::with_capacity(sub.len() * 8 + specular.len() * 6 + 64);
    let cells = (sub.cols * sub.rows) as usize;
    let counts: Vec<u32> = (0..cells)
        .map(|r| (sub.ray_start(r + 1) - sub.ray_start(r)) as u32)
        .collect();
    let wide = counts.iter().any(|&c| c > 255);
    out.push(wide as u8);
    for &c in &counts {
        if wide {
            out.extend_from_slice(&c.to_le_bytes());
        } else {
            out.push(c as u8);
        }
    }
    let pred = predictors(sub.cols, sub.rows, |r| sub.ray_start(r));
    let q = sub.quantised_depths();
    for t in 0..sub.len() {
        let p = if pred[t] == u32::MAX {
            0
        } else {
            q[pred[t] as usize]
        };
        out.extend_from_slice(&q[t].wrapping_sub(p).to_le_bytes());
    }
    // Primitive palette.
    let (palette, index) = sub.prim_palette();
    out.extend_from_slice(&(palette.len() as u32).to_le_bytes());
    for p in &palette {
        out.extend_from_slice(&p.to_le_bytes());
    }
    let index_bytes = palette_width(palette.len());
    for i in index {
        out.extend_from_slice(&i.to_le_bytes()[..index_bytes]);
    }
    for (t, &pt) in pred.iter().enumerate() {
        let p = if pt == u32::MAX {
            0
        } else {
            sub.element(pt as usize)
        };
        out.extend_from_slice(&sub.element(t).wrapping_sub(p).to_le_bytes());
    }

    out.extend_from_slice(&(specular.len() as u32).to_le_bytes());
    for v in specular {
        for c in v.bits() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    zstd::bulk::compress(&out, ZSTD_LEVEL).expect("compressing into memory cannot fail")
}

fn palette_width(len: usize) -> usize {
    match len {
        0..=256 => 1,
        257..=65536 => 2,
        _ => 4,
    }
}

/// The fewest and the most bytes the encoding of a subfield of `cells`
/// rays and `len` T-intersections can take before compression: one byte
/// (else four) per ray count; two per depth; the palette (at most one entry
/// per T-intersection) and one to four bytes of index each; four per
/// element link; six per specular value (at most one per T-intersection).
pub fn raw_size_bounds(cells: usize, len: usize) -> (u64, u64) {
    let (c, l) = (cells as u64, len as u64);
    let least = 1 + c + 2 * l + 4 + l + 4 * l + 4;
    let most = 1 + 4 * c + 2 * l + 4 + 4 * l.max(1) + 4 * l + 4 * l + 4 + 6 * l;
    (least, most)
}

/// Decompresses a subfield's bytes, which must come to between `least`
/// and `most` bytes. The output grows with what the data holds: it is
/// never allocated ahead from a count the file states (a first guess is
/// bounded by the compressed size).
fn decompress(bytes: &[u8], least: u64, most: u64) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let fail = |e: std::io::Error| format!("subfield data does not decompress: {e}");
    let declared = zstd::zstd_safe::get_frame_content_size(bytes)
        .ok()
        .flatten()
        .unwrap_or(0);
    let guess = declared.min(most).min(64 * bytes.len() as u64 + 1024);
    let mut raw = Vec::with_capacity(guess as usize);
    let decoder = zstd::stream::read::Decoder::with_buffer(bytes).map_err(fail)?;
    decoder.take(most + 1).read_to_end(&mut raw).map_err(fail)?;
    if raw.len() as u64 > most {
        return Err("subfield data larger than its ray and T-intersection counts allow".into());
    }
    if (raw.len() as u64) < least {
        return Err("subfield data ends early".into());
    }
    Ok(raw)
}

/// Decodes what [`encode`] wrote for a subfield with the given rectangle and
/// T-intersection count in a field of bounding radius `radius`. Returns the
/// subfield (depth-range blocks computed) and the specular radiance, or what
/// is wrong. Every array is allocated only once the decompressed data is
/// known to hold it, and the subfield is checked ([`Subfield::check`]).
pub fn decode(
    bytes: &[u8],
    rect: (i32, i32, u32, u32),
    len: usize,
    radius: f32,
) -> Result<(Subfield, Vec<Half3>), String> {
    let (_, _, cols, rows) = rect;
    let cells = (cols as usize) * (rows as usize);
    let (least, most) = raw_size_bounds(cells, len);
    let raw = decompress(bytes, least, most)?;
    let mut r = Cursor {
        bytes: &raw,
        pos: 0,
    };
    let offsets = read_ray_counts(&mut r, cells, len)?;
    let q = read_depths(&mut r, cols, rows, &offsets)?;
    let (palette, index) = read_prims(&mut r, len)?;
    let element = read_element_links(&mut r, cols, rows, &offsets)?;
    let spec = read_specular(&mut r, len)?;
    if r.pos != raw.len() {
        return Err("trailing bytes in subfield data".into());
    }
    let sub = Subfield::from_palette(rect, &offsets, q, radius, palette, index, element);
    sub.check()?;
    Ok((sub, spec))
}

/// The width flag and the ray counts, as CSR offsets adding up to `len`.
fn read_ray_counts(r: &mut Cursor, cells: usize, len: usize) -> Result<Vec<u32>, String> {
    let wide = match r.take(1)?[0] {
        0 => false,
        1 => true,
        other => {
            return Err(format!(
                "subfield count width flag {other} is neither 0 nor 1"
            ))
        }
    };
    let mut offsets = Vec::with_capacity(cells + 1);
    offsets.push(0u32);
    let mut total = 0u64;
    for _ in 0..cells {
        let c = if wide { r.u32()? } else { r.take(1)?[0] as u32 };
        total += c as u64;
        if total > len as u64 {
            return Err("ray counts exceed the T-intersection count".into());
        }
        offsets.push(total as u32);
    }
    if total != len as u64 {
        return Err("ray counts do not add up to the T-intersection count".into());
    }
    Ok(offsets)
}

/// The quantised depths, undoing the prediction.
fn read_depths(r: &mut Cursor, cols: u32, rows: u32, offsets: &[u32]) -> Result<Vec<u16>, String> {
    let len = offsets.last().map_or(0, |&l| l as usize);
    let deltas = r.take(2 * len)?;
    let mut q = vec![0u16; len];
    for_each_prediction(cols, rows, offsets, |t, pred| {
        let d = u16::from_le_bytes([deltas[2 * t], deltas[2 * t + 1]]);
        q[t] = d.wrapping_add(pred.map_or(0, |p| q[p]));
    });
    Ok(q)
}

/// The primitive palette (ascending) and each T-intersection's index into it.
fn read_prims(r: &mut Cursor, len: usize) -> Result<(Vec<u32>, PrimIndex), String> {
    let palette_len = r.u32()? as usize;
    if palette_len > len.max(1) {
        return Err("primitive palette larger than the subfield".into());
    }
    let palette: Vec<u32> = (0..palette_len)
        .map(|_| r.u32())
        .collect::<Result<_, _>>()?;
    if palette.windows(2).any(|w| w[0] >= w[1]) {
        return Err("primitive palette not in ascending order".into());
    }
    let width = palette_width(palette_len);
    let raw_index = r.take(width * len)?;
    let index = match width {
        1 => PrimIndex::Byte(raw_index.to_vec()),
        2 => PrimIndex::Short(
            raw_index
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect(),
        ),
        _ => PrimIndex::Word(
            raw_index
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        ),
    };
    if index.max().is_some_and(|i| i as usize >= palette_len) {
        return Err("primitive index outside the palette".into());
    }
    Ok((palette, index))
}

/// Each T-intersection's element id, undoing the prediction.
fn read_element_links(
    r: &mut Cursor,
    cols: u32,
    rows: u32,
    offsets: &[u32],
) -> Result<Vec<u32>, String> {
    let len = offsets.last().map_or(0, |&l| l as usize);
    let raw_element = r.take(4 * len)?;
    let mut element = vec![0u32; len];
    for_each_prediction(cols, rows, offsets, |t, pred| {
        let c = &raw_element[4 * t..4 * t + 4];
        let d = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        element[t] = d.wrapping_add(pred.map_or(0, |p| element[p]));
    });
    Ok(element)
}

/// The specular radiance, at most one value per T-intersection.
fn read_specular(r: &mut Cursor, len: usize) -> Result<Vec<Half3>, String> {
    let spec_len = r.u32()? as usize;
    if spec_len > len {
        return Err("more specular values than T-intersections".into());
    }
    let raw_spec = r.take(6 * spec_len)?;
    Ok(raw_spec
        .chunks_exact(6)
        .map(|c| {
            Half3::from_bits([
                u16::from_le_bytes([c[0], c[1]]),
                u16::from_le_bytes([c[2], c[3]]),
                u16::from_le_bytes([c[4], c[5]]),
            ])
        })
        .collect())
}

struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or("subfield data ends early")?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let scene = crate::mitsuba::demo_scene();
        let geo = crate::field::FieldGeometry::build(
            &scene,
            crate::field::FieldParams { n: 40, m: 4 },
            &|_| {},
        );
        let radius = geo.grid.radius;
        for sub in &geo.subfields {
            let spec: Vec<Half3> = (0..sub.len() / 3)
                .map(|i| Half3::new(glam::Vec3::splat(i as f32 * 0.013)))
                .collect();
            let bytes = encode(sub, &spec);
            let (back, spec_back) = decode(
                &bytes,
                (sub.i0, sub.j0, sub.cols, sub.rows),
                sub.len(),
                radius,
            )
            .unwrap();
            assert_eq!(&back, sub);
            assert_eq!(spec_back, spec);
            assert!(decode(
                &bytes[..bytes.len() / 2],
                (sub.i0, sub.j0, sub.cols, sub.rows),
                sub.len(),
                radius
            )
            .is_err());
        }
    }

    /// Every encoding lies within the size bounds of its counts, and a
    /// count far beyond what the data holds is refused without allocating
    /// for it (80 GB here).
    #[test]
    fn encodings_lie_within_their_size_bounds() {
        let scene = crate::mitsuba::demo_scene();
        let params = crate::field::FieldParams { n: 40, m: 4 };
        let geo = crate::field::FieldGeometry::build(&scene, params, &|_| {});
        for sub in &geo.subfields {
            let bytes = encode(sub, &[]);
            let raw = zstd::bulk::decompress(&bytes, 1 << 28).unwrap();
            let (least, most) = raw_size_bounds((sub.cols * sub.rows) as usize, sub.len());
            assert!((least..=most).contains(&(raw.len() as u64)));
            let rect = (sub.i0, sub.j0, sub.cols, sub.rows);
            let err = decode(&bytes, rect, 0xFFFF_FFF0, geo.grid.radius).unwrap_err();
            assert!(err.contains("ends early"), "{err}");
        }
    }

    #[test]
    fn wide_palettes_and_sparse_links_round_trip() {
        // 300 and 70000 distinct primitives (16-bit indices, then values
        // kept as they are), a third of the T-intersections unlinked.
        for distinct in [300u32, 70_000] {
            let cols = 1000u32;
            let counts: Vec<u32> = (0..cols).map(|r| 70 + r % 7).collect();
            let mut offsets = vec![0u32];
            for c in &counts {
                offsets.push(offsets.last().unwrap() + c);
            }
            let total = *offsets.last().unwrap() as usize;
            // Depths ascend along each ray (as rasterisation leaves them).
            let depth_q: Vec<u16> = offsets
                .windows(2)
                .enumerate()
                .flat_map(|(r, w)| (0..w[1] - w[0]).map(move |q| (q * 800 + r as u32 % 97) as u16))
                .collect();
            let prims: Vec<u32> = (0..total as u32).map(|t| t % distinct).collect();
            let links: Vec<u32> = (0..total as u32)
                .map(|t| {
                    if t % 3 == 0 {
                        crate::field::NO_ELEMENT
                    } else {
                        t / 2
                    }
                })
                .collect();
            let radius = 1.5;
            let sub =
                Subfield::from_parts((0, 0, cols, 1), &offsets, depth_q, radius, &prims, links);
            let spec = vec![Half3::new(glam::Vec3::new(0.5, 0.25, 2.0)); 10];
            let bytes = encode(&sub, &spec);
            let (back, spec_back) = decode(&bytes, (0, 0, cols, 1), total, radius).unwrap();
            assert_eq!(back, sub);
            assert_eq!(spec_back, spec);
        }
    }
}
