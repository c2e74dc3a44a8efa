//! Irradiance maps: per flat surface, the irradiance of its elements laid
//! out by cell of the subfield they lie in, and per sphere, its irradiance
//! over directions from its centre; derived once from a propagated field so
//! that the interpolated eye reads a hit's diffuse light from four
//! neighbouring texels instead of searching four rays of the field.
//!
//! A flat surface's elements all lie in one subfield (the one nearest its
//! normal), one per cell, and every T-intersection of the surface in that
//! subfield is an element. The bilinear look-up over the four cells around
//! a point ([`crate::render::interpolated_irradiance`]) therefore finds, in
//! each cell, exactly the element the map holds there: the map is the same
//! look-up with the searching done once, ahead of the frames.
//!
//! A sphere's elements are spread over all subfields, one near each normal,
//! so its map samples the field's search (in the subfield nearest each
//! texel's normal) on an octahedral map of the sphere, about one texel per
//! element, and is read bilinearly.

use crate::field::primitive::PrimKind;
use crate::field::FieldGeometry;
use crate::tolerance::{COPLANAR_COS, COPLANAR_OFFSET};
use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

/// No map: the primitive's irradiance is read through the field.
const NO_MAP: u32 = u32::MAX;

/// The irradiance maps of a field's flat surfaces and spheres.
#[derive(Debug, Clone, Default)]
pub struct IrradianceMaps {
    /// Per primitive, its map: in `maps`, in `spheres` (with
    /// [`SPHERE_MAP`] set), or [`NO_MAP`].
    of_prim: Vec<u32>,
    maps: Vec<FlatMap>,
    spheres: Vec<SphereMap>,
    /// Every sphere's texels, one after another and in shared-exponent
    /// RGB ([`rgb9e5`], 4 bytes each): a frame's look-ups over many spheres
    /// then touch few cache lines.
    sphere_texels: Vec<u32>,
    /// Per small triangle ([`TRIANGLE_MAP`]), the irradiance the field's
    /// search finds at its three corners, in shared-exponent RGB, found
    /// when a frame first reads the triangle ([`Corners`]).
    triangles: Vec<Corners>,
}

/// A small triangle's corner irradiances and whether they are found yet.
/// Threads that find them at once write the same values (the search is
/// deterministic), so relaxed order suffices.
#[derive(Debug, Default)]
struct Corners {
    found: std::sync::atomic::AtomicBool,
    values: [std::sync::atomic::AtomicU32; 3],
}

impl Clone for Corners {
    fn clone(&self) -> Self {
        use std::sync::atomic::{AtomicBool, AtomicU32, Ordering::Relaxed};
        Corners {
            found: AtomicBool::new(self.found.load(Relaxed)),
            values: std::array::from_fn(|i| AtomicU32::new(self.values[i].load(Relaxed))),
        }
    }
}

/// Marks a sphere's map in [`IrradianceMaps::of_prim`].
const SPHERE_MAP: u32 = 1 << 31;

/// Marks a small triangle's corners in [`IrradianceMaps::of_prim`].
const TRIANGLE_MAP: u32 = 1 << 30;

/// One sphere's irradiance over the directions from its centre.
#[derive(Debug, Clone)]
struct SphereMap {
    center: Vec3,
    /// Texels per side of the octahedral map.
    side: u32,
    /// Its first texel in [`IrradianceMaps::sphere_texels`].
    first: u32,
}

/// `v` (non-negative) in shared-exponent RGB: three 9-bit mantissas and a
/// 5-bit exponent (as OpenGL's `RGB9_E5`), each channel within 2^-9 of the
/// largest (rounded to nearest; negative and NaN channels read as 0).
fn rgb9e5(v: Vec3) -> u32 {
    const MAX: f32 = 511.0 / 512.0 * 65536.0;
    // (`max` with 0 also turns a NaN channel into 0)
    let c = v.max(Vec3::ZERO).min(Vec3::splat(MAX));
    let largest = c.max_element();
    let mut exponent = (largest.log2().floor().max(-16.0) as i32) + 16;
    if (largest / exp2(exponent - 24) + 0.5).floor() >= 512.0 {
        exponent += 1;
    }
    let scale = 1.0 / exp2(exponent - 24);
    let m = |x: f32| ((x * scale + 0.5).floor() as u32).min(511);
    m(c.x) | m(c.y) << 9 | m(c.z) << 18 | (exponent as u32) << 27
}

/// The value [`rgb9e5`] packed.
#[inline]
fn from_rgb9e5(bits: u32) -> Vec3 {
    let scale = exp2((bits >> 27) as i32 - 24);
    Vec3::new(
        (bits & 511) as f32,
        (bits >> 9 & 511) as f32,
        (bits >> 18 & 511) as f32,
    ) * scale
}

/// 2^e for e in [-126, 127], exactly.
#[inline]
fn exp2(e: i32) -> f32 {
    f32::from_bits(((e + 127) as u32) << 23)
}

/// Octahedral map of unit vector `n` onto `[-1, 1]^2`.
#[inline]
fn octahedral(n: Vec3) -> Vec2 {
    let p = Vec2::new(n.x, n.y) / (n.x.abs() + n.y.abs() + n.z.abs());
    if n.z >= 0.0 {
        p
    } else {
        let sign = |v: f32| if v >= 0.0 { 1.0 } else { -1.0 };
        Vec2::new((1.0 - p.y.abs()) * sign(p.x), (1.0 - p.x.abs()) * sign(p.y))
    }
}

/// The unit vector [`octahedral`] maps to `e`.
fn from_octahedral(e: Vec2) -> Vec3 {
    let z = 1.0 - e.x.abs() - e.y.abs();
    let t = (-z).max(0.0);
    let sign = |v: f32| if v >= 0.0 { 1.0 } else { -1.0 };
    Vec3::new(e.x - t * sign(e.x), e.y - t * sign(e.y), z).normalize()
}

/// One flat surface's elements by cell of its element subfield.
#[derive(Debug, Clone)]
struct FlatMap {
    /// Cell coordinates of a world point, less half a cell (bilinear
    /// footprint origin): `u = xyz . p + w`, likewise `v`.
    u: Vec4,
    v: Vec4,
    i0: i32,
    j0: i32,
    cols: i32,
    rows: i32,
    /// Irradiance and 1 where the cell holds an element, all 0 where not.
    texels: Vec<[f32; 4]>,
}

/// The irradiance `search` finds at each texel of each sphere's map
/// (`sides[s]` texels a side, row-major), per sphere. The texels are
/// searched in the order of the subfield each reads (the one nearest its
/// normal), so that a field read on first use decodes each subfield about
/// once for all the maps however small its budget; the values do not
/// depend on the order.
fn sphere_texels_by_subfield(
    geo: &FieldGeometry,
    spheres: &[(u32, Vec3, f32)],
    sides: &[u32],
    search: impl Fn(u32, Vec3) -> Vec3 + Sync,
) -> Vec<Vec<Vec3>> {
    let point = |s: usize, t: u32| {
        let (_, center, radius) = spheres[s];
        let side = sides[s];
        let e = (Vec2::new((t % side) as f32, (t / side) as f32) + 0.5) * (2.0 / side as f32) - 1.0;
        center + from_octahedral(e) * radius
    };
    let mut order: Vec<(u32, u32, u32)> = (0..spheres.len())
        .flat_map(|s| (0..sides[s] * sides[s]).map(move |t| (s as u32, t)))
        .map(|(s, t)| {
            let k = geo.element_direction(spheres[s as usize].0, point(s as usize, t));
            (k as u32, s, t)
        })
        .collect();
    order.sort_unstable();
    let found: Vec<Vec3> = order
        .par_iter()
        .map(|&(_, s, t)| search(spheres[s as usize].0, point(s as usize, t)))
        .collect();
    let mut texels: Vec<Vec<Vec3>> = sides
        .iter()
        .map(|&side| vec![Vec3::ZERO; (side * side) as usize])
        .collect();
    for (&(_, s, t), e) in order.iter().zip(found) {
        texels[s as usize][t as usize] = e;
    }
    texels
}

impl IrradianceMaps {
    /// Maps of every flat surface and diffuse sphere of `geo`, from the
    /// `irradiance` its elements carry, a sphere's texels from `search`ing
    /// the field at a point of a primitive (the eye's search).
    ///
    /// A surface (object side) gets a map when all its primitives are planar,
    /// lie in one plane and so share one element subfield; a surface folded
    /// over several planes (a closed mesh) is read through the field, where
    /// a look-up near a fold may meet the surface's other plane.
    pub fn new(
        geo: &FieldGeometry,
        irradiance: &[Vec3],
        search: impl Fn(u32, Vec3) -> Vec3 + Sync,
    ) -> Self {
        let mut maps = Self::flat_maps(geo, irradiance);
        let spheres: Vec<(u32, Vec3, f32)> = geo
            .primitives
            .iter()
            .enumerate()
            .filter(|(_, p)| geo.materials[p.object as usize].kd != Vec3::ZERO)
            .filter_map(|(id, p)| match p.kind {
                PrimKind::Sphere { center, radius } => Some((id as u32, center, radius)),
                _ => None,
            })
            .collect();
        // About one texel per element: elements lie about a cell apart, a
        // texel spans about 3.5 / side radians. (saturating: a sphere of
        // radius 1e30 gets the largest map)
        let sides: Vec<u32> = spheres
            .iter()
            .map(|&(_, _, radius)| {
                ((3.5 * radius / geo.grid.h).ceil() as u32)
                    .saturating_add(1)
                    .clamp(2, 512)
            })
            .collect();
        let texels = sphere_texels_by_subfield(geo, &spheres, &sides, &search);
        for ((&(id, center, _), &side), texels) in spheres.iter().zip(&sides).zip(texels) {
            maps.of_prim[id as usize] = SPHERE_MAP | maps.spheres.len() as u32;
            maps.spheres.push(SphereMap {
                center,
                side,
                first: maps.sphere_texels.len() as u32,
            });
            maps.sphere_texels.extend(texels.into_iter().map(rgb9e5));
        }
        maps.add_small_triangles(geo);
        maps
    }

    /// Corner maps for the diffuse triangles no longer than a cell across
    /// that have no flat map (a dense curved mesh's): the field's search at
    /// each corner, found when a frame first reads the triangle and read
    /// back barycentrically. Such a triangle lies within the cells around
    /// it, so the corners' bilinear look-ups span what a look-up at any
    /// point of it reads, and a frame reads three values where it would
    /// search four rays of a subfield that changes from triangle to
    /// triangle with their normals.
    fn add_small_triangles(&mut self, geo: &FieldGeometry) {
        let h = geo.grid.h;
        for (id, p) in geo.primitives.iter().enumerate() {
            if self.of_prim[id] != NO_MAP || geo.materials[p.object as usize].kd == Vec3::ZERO {
                continue;
            }
            if let PrimKind::Triangle {
                corners: [a, b, c], ..
            } = p.kind
            {
                if (b - a).length().max((c - b).length()).max((a - c).length()) <= h {
                    self.of_prim[id] = TRIANGLE_MAP | self.triangles.len() as u32;
                    self.triangles.push(Corners::default());
                }
            }
        }
    }

    /// One map per flat surface (a plane whose primitives all keep their
    /// elements in one subfield): the cells of its elements in that
    /// subfield, each holding its element's irradiance.
    fn flat_maps(geo: &FieldGeometry, irradiance: &[Vec3]) -> Self {
        let (first, flat) = flat_surfaces(geo);
        let mut map_of_surface = vec![NO_MAP; first.len()];
        let mut directions: Vec<u32> = Vec::new();
        for (s, &p0) in first.iter().enumerate() {
            if let (true, Some(p0)) = (flat[s], p0) {
                map_of_surface[s] = directions.len() as u32;
                directions.push(geo.element_directions[p0 as usize]);
            }
        }
        let cells = element_cells(geo, &map_of_surface, &directions);
        let maps = cells
            .into_iter()
            .zip(directions)
            .map(|(list, k)| FlatMap::of_cells(geo, k, list, irradiance))
            .collect();
        let of_prim = geo
            .surfaces
            .iter()
            .map(|&s| map_of_surface[s as usize])
            .collect();
        IrradianceMaps {
            of_prim,
            maps,
            spheres: Vec::new(),
            sphere_texels: Vec::new(),
            triangles: Vec::new(),
        }
    }

    /// Irradiance at `p` on the sphere of map `sphere`, bilinearly over the
    /// four texels around `p`'s direction.
    fn sphere_at(&self, sphere: u32, p: Vec3) -> Vec3 {
        let map = &self.spheres[sphere as usize];
        let side = map.side as i32;
        // The octahedral map divides by the L1 norm: no need to normalise.
        let e = octahedral(p - map.center);
        let f = (e + 1.0) * (0.5 * map.side as f32) - 0.5;
        let (i, j) = (crate::field::floor_i32(f.x), crate::field::floor_i32(f.y));
        let (fx, fy) = (f.x - i as f32, f.y - j as f32);
        let texels =
            &self.sphere_texels[map.first as usize..(map.first as i32 + side * side) as usize];
        let texel = |a: i32, b: i32| {
            from_rgb9e5(texels[(b.clamp(0, side - 1) * side + a.clamp(0, side - 1)) as usize])
        };
        let top = texel(i, j) * (1.0 - fx) + texel(i + 1, j) * fx;
        let bottom = texel(i, j + 1) * (1.0 - fx) + texel(i + 1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// Irradiance at `p` on `prim` from its map, flat, sphere or a small
    /// triangle's corners (asking `corners` for the triangle's, and
    /// `search` for the field's irradiance at a corner the first time)
    /// (`None` where it has none, or no element lies near `p` on a flat
    /// one).
    #[inline]
    pub fn irradiance(
        &self,
        prim: u32,
        p: Vec3,
        corners: impl FnOnce() -> [Vec3; 3],
        search: impl Fn(Vec3) -> Vec3,
    ) -> Option<Vec3> {
        match *self.of_prim.get(prim as usize)? {
            NO_MAP => None,
            m if m & SPHERE_MAP != 0 => Some(self.sphere_at(m & !SPHERE_MAP, p)),
            m if m & TRIANGLE_MAP != 0 => {
                Some(self.triangle_at(m & !TRIANGLE_MAP, p, corners(), search))
            }
            m => self.flat_at(m, p),
        }
    }

    /// Irradiance at `p` on small triangle `triangle` (corners `[a, b, c]`),
    /// its corners' (found by `search` on first use) interpolated by `p`'s
    /// barycentric weights (clamped to the triangle).
    #[inline]
    fn triangle_at(
        &self,
        triangle: u32,
        p: Vec3,
        [a, b, c]: [Vec3; 3],
        search: impl Fn(Vec3) -> Vec3,
    ) -> Vec3 {
        use std::sync::atomic::Ordering::Relaxed;
        let slot = &self.triangles[triangle as usize];
        let values = if slot.found.load(Relaxed) {
            slot.values.each_ref().map(|v| from_rgb9e5(v.load(Relaxed)))
        } else {
            let packed = [a, b, c].map(|corner| rgb9e5(search(corner)));
            for (v, bits) in slot.values.iter().zip(packed) {
                v.store(bits, Relaxed);
            }
            slot.found.store(true, Relaxed);
            packed.map(from_rgb9e5)
        };
        let n = (b - a).cross(c - a);
        let area = n.length_squared();
        let weights = [
            (c - b).cross(p - b).dot(n),
            (a - c).cross(p - c).dot(n),
            (b - a).cross(p - a).dot(n),
        ]
        .map(|w| (w / area).max(0.0));
        let sum = weights[0] + weights[1] + weights[2];
        if !(area > 0.0 && sum > 0.0) {
            return (values[0] + values[1] + values[2]) / 3.0;
        }
        (values[0] * weights[0] + values[1] * weights[1] + values[2] * weights[2]) / sum
    }

    /// Irradiance at `p` from flat map `map`, interpolated bilinearly over
    /// the elements in the four cells around it; `None` when no element
    /// lies in those cells.
    #[inline]
    fn flat_at(&self, map: u32, p: Vec3) -> Option<Vec3> {
        let map = &self.maps[map as usize];
        let u = Vec2::new(
            map.u.truncate().dot(p) + map.u.w,
            map.v.truncate().dot(p) + map.v.w,
        );
        let mut sum = Vec3::ZERO;
        let mut weight = 0.0;
        for (i, j, w) in crate::field::bilinear_footprint(u) {
            let (x, y) = (i - map.i0, j - map.j0);
            if w <= 0.0 || x < 0 || y < 0 || x >= map.cols || y >= map.rows {
                continue;
            }
            let t = map.texels[(y * map.cols + x) as usize];
            if t[3] > 0.0 {
                sum += Vec3::new(t[0], t[1], t[2]) * w;
                weight += w;
            }
        }
        (weight > 0.0).then(|| sum / weight)
    }

    /// How many small triangles read their corners ([`TRIANGLE_MAP`]).
    pub fn small_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// Bytes the maps take in memory.
    pub fn bytes(&self) -> u64 {
        let texels: usize = self.maps.iter().map(|m| m.texels.len()).sum();
        (texels * std::mem::size_of::<[f32; 4]>()
            + self.sphere_texels.len() * std::mem::size_of::<u32>()
            + self.maps.len() * std::mem::size_of::<FlatMap>()
            + self.spheres.len() * std::mem::size_of::<SphereMap>()
            + self.triangles.len() * std::mem::size_of::<Corners>()
            + self.of_prim.len() * 4) as u64
    }
}

/// Per surface: its first primitive, and whether the surface is flat (all
/// its primitives planar, in one plane, with their elements in one
/// subfield).
fn flat_surfaces(geo: &FieldGeometry) -> (Vec<Option<u32>>, Vec<bool>) {
    let surface_count = geo
        .surfaces
        .iter()
        .map(|&s| s as usize + 1)
        .max()
        .unwrap_or(0);
    let mut first: Vec<Option<u32>> = vec![None; surface_count];
    let mut flat = vec![true; surface_count];
    for prim in 0..geo.primitives.len() {
        let s = geo.surfaces[prim] as usize;
        let plane = geo.planes[prim];
        let k = geo.element_directions[prim];
        if plane == Vec4::ZERO || k == u32::MAX {
            flat[s] = false;
            continue;
        }
        match first[s] {
            None => first[s] = Some(prim as u32),
            Some(p0) => {
                let p0 = p0 as usize;
                let q = geo.planes[p0];
                let same_plane = plane.truncate().dot(q.truncate()) > 1.0 - COPLANAR_COS
                    && (plane.w - q.w).abs() <= COPLANAR_OFFSET * geo.grid.radius.max(1.0);
                if !same_plane || geo.element_directions[p0] != k {
                    flat[s] = false;
                }
            }
        }
    }
    (first, flat)
}

/// Per map, the cell `(i, j)` of each of its surface's elements in the
/// map's subfield, with the element, in element order.
fn element_cells(
    geo: &FieldGeometry,
    map_of_surface: &[u32],
    directions: &[u32],
) -> Vec<Vec<(i32, i32, u32)>> {
    let grid = &geo.grid;
    let mut cells: Vec<Vec<(i32, i32, u32)>> = vec![Vec::new(); directions.len()];
    for e in 0..geo.elements.len() {
        let prim = geo.elements.prim[e] as usize;
        let map = map_of_surface[geo.surfaces[prim] as usize];
        if map == NO_MAP {
            continue;
        }
        let f = grid.to_frame(
            geo.directions.get(directions[map as usize] as usize),
            geo.elements.position[e],
        );
        cells[map as usize].push((
            crate::field::floor_i32(grid.cell_coord(f.x)),
            crate::field::floor_i32(grid.cell_coord(f.y)),
            e as u32,
        ));
    }
    cells
}

impl FlatMap {
    /// The map over the bounding rectangle of `list`'s cells in subfield
    /// `k`, each cell holding its element's irradiance.
    fn of_cells(
        geo: &FieldGeometry,
        k: u32,
        list: Vec<(i32, i32, u32)>,
        irradiance: &[Vec3],
    ) -> FlatMap {
        let grid = &geo.grid;
        let dir = geo.directions.get(k as usize);
        // u = ((p - c) . a + R) / h - 1/2.
        let axis = |a: Vec3| (a / grid.h).extend((grid.radius - grid.center.dot(a)) / grid.h - 0.5);
        let (mut i0, mut j0, mut i1, mut j1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
        for &(i, j, _) in &list {
            (i0, j0, i1, j1) = (i0.min(i), j0.min(j), i1.max(i), j1.max(j));
        }
        let (cols, rows) = if list.is_empty() {
            (0, 0)
        } else {
            (i1 - i0 + 1, j1 - j0 + 1)
        };
        let mut texels = vec![[0.0f32; 4]; (cols * rows) as usize];
        // Elements come in T-intersection order, so where two share a
        // cell the later one wins, as in the field's own search.
        for (i, j, e) in list {
            let r = irradiance.get(e as usize).copied().unwrap_or(Vec3::ZERO);
            texels[((j - j0) * cols + (i - i0)) as usize] = [r.x, r.y, r.z, 1.0];
        }
        FlatMap {
            u: axis(dir.a),
            v: axis(dir.b),
            i0,
            j0,
            cols,
            rows,
            texels,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_exponent_rgb_keeps_each_channel_within_2_to_the_minus_9_of_the_largest() {
        let mut state = 12345u32;
        let mut next = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1u32 << 24) as f32
        };
        let mut worst = 0.0f32;
        for scale in [1e-6, 1e-3, 0.25, 1.0, 17.0, 3000.0] {
            for _ in 0..200 {
                let v = Vec3::new(next(), next(), next()) * scale;
                let back = from_rgb9e5(rgb9e5(v));
                // Rounded to nearest: within 2^-9 of the largest channel
                // (half the format's smallest step, 2^-25, at the bottom).
                let bound = (v.max_element() * exp2(-9)).max(exp2(-25));
                let error = (back - v).abs().max_element();
                worst = worst.max(error / bound);
                assert!(error <= bound, "{v} read back as {back}");
            }
        }
        eprintln!("worst error: {worst} of the bound");
        assert_eq!(from_rgb9e5(rgb9e5(Vec3::ZERO)), Vec3::ZERO);
        assert_eq!(from_rgb9e5(rgb9e5(Vec3::new(-1.0, f32::NAN, 2.0))).x, 0.0);
        assert_eq!(from_rgb9e5(rgb9e5(Vec3::splat(1.0))), Vec3::splat(1.0));
    }
}
