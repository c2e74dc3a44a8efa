//! Irradiance maps: per flat surface, the irradiance of its elements laid
//! out by cell of the subfield they lie in, derived once from a propagated
//! field so that the interpolated eye reads a hit's diffuse light from four
//! neighbouring texels instead of searching four rays of the field.
//!
//! A flat surface's elements all lie in one subfield (the one nearest its
//! normal), one per cell, and every T-intersection of the surface in that
//! subfield is an element. The bilinear look-up over the four cells around
//! a point ([`crate::render::interpolated_irradiance`]) therefore finds, in
//! each cell, exactly the element the map holds there: the map is the same
//! look-up with the searching done once, ahead of the frames.

use crate::field::FieldGeometry;
use glam::{Vec3, Vec4};

/// No map: the primitive's irradiance is read through the field.
const NO_MAP: u32 = u32::MAX;

/// The irradiance maps of a field's flat surfaces.
#[derive(Debug, Clone, Default)]
pub struct IrradianceMaps {
    /// Per primitive, its map in `maps`, or [`NO_MAP`].
    of_prim: Vec<u32>,
    maps: Vec<FlatMap>,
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

impl IrradianceMaps {
    /// Maps of every flat surface of `geo` whose elements carry
    /// `irradiance` (one value per element).
    ///
    /// A surface (object side) gets a map when all its primitives are planar,
    /// lie in one plane and so share one element subfield; a surface folded
    /// over several planes (a closed mesh) is read through the field, where
    /// a look-up near a fold may meet the surface's other plane.
    pub fn new(geo: &FieldGeometry, irradiance: &[Vec3]) -> Self {
        let prims = geo.primitives.len();
        let surface_count = geo
            .surfaces
            .iter()
            .map(|&s| s as usize + 1)
            .max()
            .unwrap_or(0);
        // Per surface: the first primitive's plane and direction, and whether all agree.
        let mut first: Vec<Option<u32>> = vec![None; surface_count];
        let mut flat = vec![true; surface_count];
        for prim in 0..prims {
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
                    let same_plane = plane.truncate().dot(q.truncate()) > 1.0 - 1e-6
                        && (plane.w - q.w).abs() <= 1e-5 * geo.grid.radius.max(1.0);
                    if !same_plane || geo.element_directions[p0] != k {
                        flat[s] = false;
                    }
                }
            }
        }
        // One map per flat surface: cells of its elements.
        let mut map_of_surface = vec![NO_MAP; surface_count];
        let mut cells: Vec<Vec<(i32, i32, u32)>> = Vec::new();
        let mut directions: Vec<u32> = Vec::new();
        for (s, &p0) in first.iter().enumerate() {
            if let (true, Some(p0)) = (flat[s], p0) {
                map_of_surface[s] = cells.len() as u32;
                cells.push(Vec::new());
                directions.push(geo.element_directions[p0 as usize]);
            }
        }
        let grid = &geo.grid;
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
        let maps = cells
            .into_iter()
            .zip(directions)
            .map(|(list, k)| {
                let dir = geo.directions.get(k as usize);
                // u = ((p - c) . a + R) / h - 1/2.
                let axis = |a: Vec3| {
                    (a / grid.h).extend((grid.radius - grid.center.dot(a)) / grid.h - 0.5)
                };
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
            })
            .collect();
        let of_prim = geo
            .surfaces
            .iter()
            .map(|&s| map_of_surface[s as usize])
            .collect();
        IrradianceMaps { of_prim, maps }
    }

    /// Irradiance at `p` on primitive `prim`, interpolated bilinearly over
    /// the elements in the four cells around it; `None` when `prim` has no
    /// map or no element lies in those cells.
    #[inline]
    pub fn flat(&self, prim: u32, p: Vec3) -> Option<Vec3> {
        let map = self.maps.get(*self.of_prim.get(prim as usize)? as usize)?;
        let u = map.u.truncate().dot(p) + map.u.w;
        let v = map.v.truncate().dot(p) + map.v.w;
        let (i, j) = (crate::field::floor_i32(u), crate::field::floor_i32(v));
        let (fx, fy) = (u - i as f32, v - j as f32);
        let (ci, cj) = (i - map.i0, j - map.j0);
        let texel = |di: i32, dj: i32| {
            let (x, y) = (ci + di, cj + dj);
            if x < 0 || y < 0 || x >= map.cols || y >= map.rows {
                [0.0; 4]
            } else {
                map.texels[(y * map.cols + x) as usize]
            }
        };
        let weights = [
            (0, 0, (1.0 - fx) * (1.0 - fy)),
            (1, 0, fx * (1.0 - fy)),
            (0, 1, (1.0 - fx) * fy),
            (1, 1, fx * fy),
        ];
        let mut sum = Vec3::ZERO;
        let mut weight = 0.0;
        for (di, dj, w) in weights {
            if w <= 0.0 {
                continue;
            }
            let t = texel(di, dj);
            if t[3] > 0.0 {
                sum += Vec3::new(t[0], t[1], t[2]) * w;
                weight += w;
            }
        }
        (weight > 0.0).then(|| sum / weight)
    }

    /// Bytes the maps take in memory.
    pub fn bytes(&self) -> u64 {
        let texels: usize = self.maps.iter().map(|m| m.texels.len()).sum();
        (texels * std::mem::size_of::<[f32; 4]>()
            + self.maps.len() * std::mem::size_of::<FlatMap>()
            + self.of_prim.len() * 4) as u64
    }
}
