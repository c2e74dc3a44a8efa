//! The rasteriser: each primitive drawn into a subfield's ray grid by 2D
//! scan conversion, its T-intersections sorted by depth along each ray.

use super::directions::Direction;
use super::primitive::{PrimKind, Primitive};
use super::subfield::Subfield;
use super::{floor_i32, Grid, SAME};
use glam::{Vec2, Vec3};

/// Maps an f32 to a u32 whose unsigned order is the float order.
#[inline]
pub(super) fn ordered_bits(z: f32) -> u32 {
    let b = z.to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// The geometric normal of each planar primitive (zero for spheres): what
/// tells the rasteriser which way a flat surface faces in every subfield,
/// found once for all of them.
pub fn planar_normals(prims: &[Primitive]) -> Vec<Vec3> {
    prims
        .iter()
        .map(|prim| match prim.kind {
            PrimKind::Sphere { .. } => Vec3::ZERO,
            PrimKind::Quad { origin, .. } => prim.geometric_normal(origin),
            PrimKind::Triangle { corners, .. } => prim.geometric_normal(corners[0]),
        })
        .collect()
}

/// Rasterises all primitives into the subfield of direction `dir`;
/// `normals` are their [`planar_normals`].
pub fn rasterise_subfield(
    grid: &Grid,
    dir: &Direction,
    prims: &[Primitive],
    normals: &[Vec3],
    bounds: (Vec3, Vec3),
) -> Subfield {
    // The stored rectangle: the projection of the scene's bounding box.
    let (lo, hi) = bounds;
    let (mut smin, mut smax) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
    for c in 0..8 {
        let p = Vec3::new(
            if c & 1 == 0 { lo.x } else { hi.x },
            if c & 2 == 0 { lo.y } else { hi.y },
            if c & 4 == 0 { lo.z } else { hi.z },
        );
        let f = grid.to_frame(dir, p);
        smin = smin.min(f.truncate());
        smax = smax.max(f.truncate());
    }
    let n = grid.n as i32;
    let i0 = (grid.cell_coord(smin.x).floor() as i32).clamp(0, n - 1);
    let j0 = (grid.cell_coord(smin.y).floor() as i32).clamp(0, n - 1);
    let i1 = (grid.cell_coord(smax.x).floor() as i32).clamp(0, n - 1);
    let j1 = (grid.cell_coord(smax.y).floor() as i32).clamp(0, n - 1);
    let cols = (i1 - i0 + 1) as u32;
    let rows = (j1 - j0 + 1) as u32;
    let mut raster = Raster {
        grid,
        i0,
        j0,
        i1,
        j1,
        cols,
        entries: Vec::new(),
    };
    for (id, (prim, &normal)) in prims.iter().zip(normals).enumerate() {
        raster.primitive(dir, id as u32, prim, normal);
    }
    let unsorted = raster.entries;
    let mut offsets = vec![0u32; (cols * rows) as usize + 1];
    for &(key, _) in &unsorted {
        offsets[(key >> 32) as usize + 1] += 1;
    }
    for r in 0..(cols * rows) as usize {
        offsets[r + 1] += offsets[r];
    }
    // Bucket by ray (counting sort), then sort each ray's few entries by
    // depth (and primitive): the order a full sort would give, in linear time.
    let mut entries = vec![(0u64, 0u32); unsorted.len()];
    let mut next: Vec<u32> = offsets[..offsets.len() - 1].to_vec();
    for e in unsorted {
        let r = (e.0 >> 32) as usize;
        entries[next[r] as usize] = e;
        next[r] += 1;
    }
    for w in offsets.windows(2) {
        entries[w[0] as usize..w[1] as usize].sort_unstable();
    }
    let depth_q = entries
        .iter()
        .map(|&(key, _)| Subfield::quantise_depth(unordered(key as u32), grid.radius))
        .collect();
    let prims: Vec<u32> = entries.iter().map(|&(_, p)| p).collect();
    drop(entries);
    Subfield::from_parts(
        (i0, j0, cols, rows),
        &offsets,
        depth_q,
        grid.radius,
        &prims,
        Vec::new(),
    )
}

#[inline]
pub(super) fn unordered(b: u32) -> f32 {
    f32::from_bits(if b & 0x8000_0000 != 0 {
        b & 0x7fff_ffff
    } else {
        !b
    })
}

pub(super) struct Raster<'a> {
    pub(super) grid: &'a Grid,
    pub(super) i0: i32,
    pub(super) j0: i32,
    pub(super) i1: i32,
    pub(super) j1: i32,
    pub(super) cols: u32,
    /// `(cell << 32 | ordered depth, prim | SAME)`; sorting puts "opposite"
    /// before "same" at equal depth (two-sided surfaces).
    pub(super) entries: Vec<(u64, u32)>,
}

impl Raster<'_> {
    #[inline]
    pub(super) fn push(&mut self, i: i32, j: i32, z: f32, prim: u32) {
        let cell = ((j - self.j0) as u32 * self.cols + (i - self.i0) as u32) as u64;
        self.entries
            .push((cell << 32 | ordered_bits(z) as u64, prim));
    }

    /// Cell range `[a, b]` whose centres lie in `[lo, hi]`, clipped to the rectangle.
    pub(super) fn span(&self, lo: f32, hi: f32, first: i32, last: i32) -> (i32, i32) {
        // (`floor_i32`, not `f32::floor`: the library call the baseline
        // x86-64 target makes of it was a tenth of a dense mesh's
        // rasterisation; the clipping below makes their ranges' ends agree.)
        let a = -floor_i32(0.5 - self.grid.cell_coord(lo));
        let b = floor_i32(self.grid.cell_coord(hi) - 0.5);
        (a.max(first), b.min(last))
    }

    pub(super) fn primitive(&mut self, dir: &Direction, id: u32, prim: &Primitive, normal: Vec3) {
        match prim.kind {
            PrimKind::Sphere { center, radius } => {
                let c = self.grid.to_frame(dir, center);
                let (ia, ib) = self.span(c.x - radius, c.x + radius, self.i0, self.i1);
                let (ja, jb) = self.span(c.y - radius, c.y + radius, self.j0, self.j1);
                // Outward normal at the near root faces -w: "opposite"; far root "same".
                let (near_bit, far_bit) = if prim.flipped { (SAME, 0) } else { (0, SAME) };
                for j in ja..=jb {
                    let dt = self.grid.cell_centre(j) - c.y;
                    for i in ia..=ib {
                        let ds = self.grid.cell_centre(i) - c.x;
                        let d2 = radius * radius - ds * ds - dt * dt;
                        if d2 > 0.0 {
                            let dz = d2.sqrt();
                            self.push(i, j, c.z - dz, id | near_bit);
                            self.push(i, j, c.z + dz, id | far_bit);
                        }
                    }
                }
            }
            PrimKind::Quad {
                origin,
                edge_u,
                edge_v,
            } => {
                let bit = if normal.dot(dir.w) > 0.0 { SAME } else { 0 };
                let p = [
                    origin,
                    origin + edge_u,
                    origin + edge_u + edge_v,
                    origin + edge_v,
                ]
                .map(|q| self.grid.to_frame(dir, q));
                self.triangle(id | bit, [p[0], p[1], p[2]]);
                self.triangle(id | bit, [p[0], p[2], p[3]]);
            }
            PrimKind::Triangle { corners, .. } => {
                // Where the triangle is drawn first, its depths after: most
                // of a dense mesh's triangles hold no ray's centre.
                let q = corners.map(|c| c - self.grid.center);
                let xy = q.map(|q| Vec2::new(q.dot(dir.a), q.dot(dir.b)));
                let Some(cells) = self.cells_of(xy) else {
                    return;
                };
                let bit = if normal.dot(dir.w) > 0.0 { SAME } else { 0 };
                let v = [0, 1, 2].map(|c| xy[c].extend(q[c].dot(dir.w)));
                self.triangle_in(id | bit, v, cells);
            }
        }
    }

    /// Edge-function rasterisation with a consistent tie rule: edge functions
    /// are evaluated in a canonical vertex order so a shared edge gives exactly
    /// opposite values in its two triangles, and a centre exactly on an edge
    /// belongs to the triangle for which the edge is "top-left".
    pub(super) fn triangle(&mut self, prim: u32, v: [Vec3; 3]) {
        if let Some(cells) = self.cells_of([0, 1, 2].map(|c| v[c].truncate())) {
            self.triangle_in(prim, v, cells);
        }
    }

    /// The cells `(ia, ib, ja, jb)` whose centres lie within the bounds of
    /// the projected corners `xy`; `None` where none does (a triangle
    /// smaller than a cell, a dense mesh's, usually).
    #[inline]
    fn cells_of(&self, xy: [Vec2; 3]) -> Option<(i32, i32, i32, i32)> {
        let (lo, hi) = (xy[0].min(xy[1]).min(xy[2]), xy[0].max(xy[1]).max(xy[2]));
        let (ia, ib) = self.span(lo.x, hi.x, self.i0, self.i1);
        let (ja, jb) = self.span(lo.y, hi.y, self.j0, self.j1);
        (ia <= ib && ja <= jb).then_some((ia, ib, ja, jb))
    }

    /// [`Self::triangle`] over `cells`, its [`Self::cells_of`].
    fn triangle_in(&mut self, prim: u32, v: [Vec3; 3], (ia, ib, ja, jb): (i32, i32, i32, i32)) {
        let mut v = v;
        let area = cross2(v[1] - v[0], v[2] - v[0]);
        if area == 0.0 || !area.is_finite() {
            return; // edge-on: no ray of this subfield crosses it
        }
        if area < 0.0 {
            v.swap(1, 2);
        }
        let area = area.abs();
        let edges = [(v[1], v[2]), (v[2], v[0]), (v[0], v[1])];
        let top_left = edges.map(|(a, b)| {
            let d = b - a;
            d.y < 0.0 || (d.y == 0.0 && d.x > 0.0)
        });
        for j in ja..=jb {
            let t = self.grid.cell_centre(j);
            for i in ia..=ib {
                let s = self.grid.cell_centre(i);
                let mut bary = [0.0f32; 3];
                let mut inside = true;
                for e in 0..3 {
                    let f = edge_function(edges[e].0, edges[e].1, s, t);
                    if f < 0.0 || (f == 0.0 && !top_left[e]) {
                        inside = false;
                        break;
                    }
                    bary[e] = f;
                }
                if inside {
                    let z = (bary[0] * v[0].z + bary[1] * v[1].z + bary[2] * v[2].z) / area;
                    self.push(i, j, z, prim);
                }
            }
        }
    }
}

#[inline]
pub(super) fn cross2(a: Vec3, b: Vec3) -> f32 {
    a.x * b.y - a.y * b.x
}

/// `cross(b - a, p - a)` evaluated in a canonical vertex order, so that the
/// edge `(b, a)` gives exactly the negated value.
#[inline]
pub(super) fn edge_function(a: Vec3, b: Vec3, s: f32, t: f32) -> f32 {
    let swap = (a.x, a.y) > (b.x, b.y);
    let (p, q) = if swap { (b, a) } else { (a, b) };
    let f = (q.x - p.x) * (t - p.y) - (q.y - p.y) * (s - p.x);
    if swap {
        -f
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::{Raster, Vec3};
    use crate::field::Grid;

    fn raster(grid: &Grid) -> Raster<'_> {
        let n = grid.n as i32;
        Raster {
            grid,
            i0: 0,
            j0: 0,
            i1: n - 1,
            j1: n - 1,
            cols: grid.n,
            entries: Vec::new(),
        }
    }

    proptest::proptest! {
        /// The cells whose centres lie in `[lo, hi]` are those the library's
        /// `ceil` and `floor` give, to the cell (bounds on a centre, and far
        /// outside the grid, included).
        #[test]
        fn a_span_is_the_cells_whose_centres_it_holds(
            lo in -3.0f32..3.0,
            width in 0.0f32..1.5,
            n in 1u32..400,
        ) {
            let grid = Grid::new(Vec3::ZERO, 1.0, n);
            let r = raster(&grid);
            let last = n as i32 - 1;
            let by_library = |lo: f32, hi: f32| {
                let a = ((grid.cell_coord(lo) - 0.5).ceil() as i32).max(0);
                let b = ((grid.cell_coord(hi) - 0.5).floor() as i32).min(last);
                (a, b)
            };
            proptest::prop_assert_eq!(r.span(lo, lo + width, 0, last), by_library(lo, lo + width));
            // Bounds on a centre (up to its rounding).
            let c = grid.cell_centre((n / 2) as i32);
            proptest::prop_assert_eq!(r.span(c, c, 0, last), by_library(c, c));
        }
    }

    /// A triangle between four rays' centres (smaller than a cell) holds
    /// none; moved over a centre, it holds that one at its depth there.
    #[test]
    fn a_triangle_smaller_than_a_cell_holds_only_a_centre_it_covers() {
        let grid = Grid::new(Vec3::ZERO, 1.0, 10);
        let mut r = raster(&grid);
        let c = grid.cell_centre(4);
        let h = grid.h;
        let between = [
            Vec3::new(c + 0.1 * h, c + 0.1 * h, 0.5),
            Vec3::new(c + 0.4 * h, c + 0.1 * h, 0.5),
            Vec3::new(c + 0.1 * h, c + 0.4 * h, 0.5),
        ];
        r.triangle(7, between);
        assert!(r.entries.is_empty());
        let over = between.map(|v| v - Vec3::new(0.2 * h, 0.2 * h, 0.0));
        r.triangle(7, over);
        assert_eq!(r.entries.len(), 1);
        assert_eq!(r.entries[0].1, 7);
        assert_eq!(r.entries[0].0 >> 32, 4 * 10 + 4);
    }
}
