//! The compact on-disk encoding of one subfield: per-ray counts, 16-bit
//! depths and element ids predicted from the neighbouring ray, a primitive
//! palette, half-float specular radiance; then zstd.
//!
//! Owns only bytes <-> subfield arrays; the file layout around it is in
//! `fieldfile`. Depth is quantised to `2R / 65535` (the ray spacing is at
//! least `2R / 20000`), which decoding and re-encoding reproduce exactly.

use crate::field::Subfield;
use glam::Vec3;
use half::f16;

const ZSTD_LEVEL: i32 = 3;

/// Quantises depth `z` in `[-radius, radius]` to 16 bits.
#[inline]
fn quantise(z: f32, radius: f32) -> u16 {
    (((z + radius) / (2.0 * radius)).clamp(0.0, 1.0) * 65535.0).round() as u16
}

#[inline]
fn dequantise(q: u16, radius: f32) -> f32 {
    q as f32 / 65535.0 * (2.0 * radius) - radius
}

/// Quantises every depth of `sub` as the file stores it, so a field in
/// memory and one read back from its file are identical.
pub fn quantise_depths(sub: &mut Subfield, radius: f32) {
    for z in &mut sub.depth {
        *z = dequantise(quantise(*z, radius), radius);
    }
}

/// For each T-intersection, the index of its predictor: the T-intersection
/// at the same position in the ray to the left, else the previous one in
/// this ray, else none.
fn predictors(sub: &Subfield) -> Vec<u32> {
    let total = *sub.offsets.last().unwrap_or(&0) as usize;
    let mut pred = vec![u32::MAX; total];
    for cj in 0..sub.rows {
        for ci in 0..sub.cols {
            let r = (cj * sub.cols + ci) as usize;
            let (a, b) = (sub.offsets[r] as usize, sub.offsets[r + 1] as usize);
            let left = (ci > 0).then(|| (sub.offsets[r - 1] as usize, sub.offsets[r] as usize));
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

/// Encodes a subfield's arrays and specular radiance, compressed.
pub fn encode(sub: &Subfield, specular: &[Vec3], radius: f32) -> Vec<u8> {
    let mut out = Vec::with_capacity(sub.len() * 8 + specular.len() * 6 + 64);
    let cells = (sub.cols * sub.rows) as usize;
    let counts: Vec<u32> = (0..cells)
        .map(|r| sub.offsets[r + 1] - sub.offsets[r])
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
    let pred = predictors(sub);
    let q: Vec<u16> = sub.depth.iter().map(|&z| quantise(z, radius)).collect();
    for t in 0..sub.len() {
        let p = if pred[t] == u32::MAX {
            0
        } else {
            q[pred[t] as usize]
        };
        out.extend_from_slice(&q[t].wrapping_sub(p).to_le_bytes());
    }
    // Primitive palette.
    let mut palette: Vec<u32> = sub.prim.clone();
    palette.sort_unstable();
    palette.dedup();
    out.extend_from_slice(&(palette.len() as u32).to_le_bytes());
    for p in &palette {
        out.extend_from_slice(&p.to_le_bytes());
    }
    let index_bytes = palette_width(palette.len());
    for p in &sub.prim {
        let i = palette.binary_search(p).expect("value is in its palette") as u32;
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
        for c in v.to_array() {
            out.extend_from_slice(&f16::from_f32(c).to_bits().to_le_bytes());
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

/// Decodes what [`encode`] wrote for a subfield with the given rectangle and
/// T-intersection count. Returns the arrays (without elements' blocks) and
/// the specular radiance, or what is wrong.
pub fn decode(
    bytes: &[u8],
    (i0, j0, cols, rows): (i32, i32, u32, u32),
    len: usize,
    radius: f32,
) -> Result<(Subfield, Vec<Vec3>), String> {
    let cells = (cols as usize) * (rows as usize);
    // Upper bound of the raw size: guards the allocation against a bad length.
    let bound = 1 + cells * 4 + len * 14 + 4 + 4 * len.min(1 << 24) + 4 + len * 6 + 64;
    let raw = zstd::bulk::decompress(bytes, bound)
        .map_err(|e| format!("subfield data does not decompress: {e}"))?;
    let mut r = Cursor {
        bytes: &raw,
        pos: 0,
    };
    let wide = r.take(1)?[0] != 0;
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
    let mut sub = Subfield {
        i0,
        j0,
        cols,
        rows,
        offsets,
        depth: Vec::new(),
        prim: Vec::new(),
        element: Vec::new(),
        blocks: Vec::new(),
    };
    let pred = predictors(&sub);
    let mut q = vec![0u16; len];
    for t in 0..len {
        let d = u16::from_le_bytes(r.take(2)?.try_into().expect("2 bytes"));
        let p = if pred[t] == u32::MAX {
            0
        } else {
            q[pred[t] as usize]
        };
        q[t] = d.wrapping_add(p);
    }
    sub.depth = q.iter().map(|&v| dequantise(v, radius)).collect();
    let palette_len = r.u32()? as usize;
    if palette_len > len.max(1) {
        return Err("primitive palette larger than the subfield".into());
    }
    let palette: Vec<u32> = (0..palette_len)
        .map(|_| r.u32())
        .collect::<Result<_, _>>()?;
    let width = palette_width(palette_len);
    let mut prim = Vec::with_capacity(len);
    for _ in 0..len {
        let mut b = [0u8; 4];
        b[..width].copy_from_slice(r.take(width)?);
        let i = u32::from_le_bytes(b) as usize;
        prim.push(
            *palette
                .get(i)
                .ok_or("primitive index outside the palette")?,
        );
    }
    sub.prim = prim;
    let mut element = vec![0u32; len];
    for t in 0..len {
        let d = r.u32()?;
        let p = if pred[t] == u32::MAX {
            0
        } else {
            element[pred[t] as usize]
        };
        element[t] = d.wrapping_add(p);
    }
    sub.element = element;
    let spec_len = r.u32()? as usize;
    if spec_len > len {
        return Err("more specular values than T-intersections".into());
    }
    let mut spec = Vec::with_capacity(spec_len);
    for _ in 0..spec_len {
        let mut c = [0.0f32; 3];
        for v in &mut c {
            *v = f16::from_bits(u16::from_le_bytes(r.take(2)?.try_into().expect("2 bytes")))
                .to_f32();
        }
        spec.push(Vec3::from_array(c));
    }
    if r.pos != raw.len() {
        return Err("trailing bytes in subfield data".into());
    }
    Ok((sub, spec))
}

/// Rounds specular radiance to what the file stores (half floats).
pub fn quantise_specular(spec: &mut [Vec3]) {
    for v in spec {
        *v = Vec3::from_array(v.to_array().map(|c| f16::from_f32(c).to_f32()));
    }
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
    fn round_trip_is_exact_after_quantisation() {
        let scene = crate::mitsuba::demo_scene();
        let geo = crate::field::FieldGeometry::build(
            &scene,
            crate::field::FieldParams { n: 40, m: 4 },
            &|_| {},
        );
        let radius = geo.grid.radius;
        for sub in &geo.subfields {
            let mut sub = sub.clone();
            quantise_depths(&mut sub, radius);
            let mut spec: Vec<Vec3> = (0..sub.len() / 3)
                .map(|i| Vec3::splat(i as f32 * 0.013))
                .collect();
            quantise_specular(&mut spec);
            let bytes = encode(&sub, &spec, radius);
            let (back, spec_back) = decode(
                &bytes,
                (sub.i0, sub.j0, sub.cols, sub.rows),
                sub.len(),
                radius,
            )
            .unwrap();
            assert_eq!(back.offsets, sub.offsets);
            assert_eq!(back.depth, sub.depth);
            assert_eq!(back.prim, sub.prim);
            assert_eq!(back.element, sub.element);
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
}
