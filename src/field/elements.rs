//! The diffuse elements: the T-intersections nearest each surface point's
//! normal, the tables that find them on a plane, and their bilinear
//! footprint.

use super::directions::DirectionSet;
use super::geometry::surface_of;
use super::primitive::Primitive;
use super::subfield::Subfield;
use super::{floor_i32, Grid, NO_ELEMENT};
use glam::{Vec2, Vec3};

/// The diffuse elements: T-intersections that lie on the ray nearest to the
/// surface normal at their point. Each stands for a patch of about
/// `h^2 / |n . w|` of surface and carries the irradiance accumulator.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Elements {
    /// Subfield of each element.
    pub subfield: Vec<u32>,
    /// Index of the element's T-intersection within its subfield.
    pub tint: Vec<u32>,
    /// World position.
    pub position: Vec<Vec3>,
    /// Shading normal (front side).
    pub normal: Vec<Vec3>,
    /// Primitive.
    pub prim: Vec<u32>,
}

impl Elements {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.tint.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.tint.is_empty()
    }
}

/// The four cells around cell coordinates `u` (already less half a cell,
/// so that cell `(i, j)` is centred on `(i, j)`) and their bilinear weights.
#[inline]
pub fn bilinear_footprint(u: Vec2) -> [(i32, i32, f32); 4] {
    let (i, j) = (floor_i32(u.x), floor_i32(u.y));
    let fr = u - Vec2::new(i as f32, j as f32);
    [
        (i, j, (1.0 - fr.x) * (1.0 - fr.y)),
        (i + 1, j, fr.x * (1.0 - fr.y)),
        (i, j + 1, (1.0 - fr.x) * fr.y),
        (i + 1, j + 1, fr.x * fr.y),
    ]
}

/// The elements of one planar primitive by cell of its element subfield.
pub(super) struct ElementTable {
    pub(super) i0: i32,
    pub(super) j0: i32,
    pub(super) cols: i32,
    pub(super) rows: i32,
    pub(super) ids: Vec<u32>,
}

impl ElementTable {
    /// The element at cell `(i, j)`, or [`NO_ELEMENT`].
    #[inline]
    pub(super) fn get(&self, i: i32, j: i32) -> u32 {
        let (ci, cj) = (i - self.i0, j - self.j0);
        if ci < 0 || cj < 0 || ci >= self.cols || cj >= self.rows {
            return NO_ELEMENT;
        }
        self.ids[(cj * self.cols + ci) as usize]
    }
}

/// Per primitive, the table of its elements by cell if it is planar (its
/// element direction is `plane_direction[prim]`, not `u32::MAX`).
pub(super) fn planar_element_tables(
    grid: &Grid,
    dirs: &DirectionSet,
    plane_direction: &[u32],
    elements: &Elements,
    prim_count: usize,
) -> Vec<Option<ElementTable>> {
    let mut cells: Vec<Vec<(i32, i32, u32)>> = vec![Vec::new(); prim_count];
    for e in 0..elements.len() {
        let prim = elements.prim[e] as usize;
        let kn = plane_direction[prim];
        if kn == u32::MAX {
            continue;
        }
        let f = grid.to_frame(dirs.get(kn as usize), elements.position[e]);
        cells[prim].push((
            floor_i32(grid.cell_coord(f.x)),
            floor_i32(grid.cell_coord(f.y)),
            e as u32,
        ));
    }
    cells
        .into_iter()
        .map(|list| {
            let i0 = list.iter().map(|c| c.0).min()?;
            let j0 = list.iter().map(|c| c.1).min()?;
            let cols = list.iter().map(|c| c.0).max()? - i0 + 1;
            let rows = list.iter().map(|c| c.1).max()? - j0 + 1;
            let mut ids = vec![NO_ELEMENT; (cols * rows) as usize];
            for (i, j, e) in list {
                ids[((j - j0) * cols + (i - i0)) as usize] = e;
            }
            Some(ElementTable {
                i0,
                j0,
                cols,
                rows,
                ids,
            })
        })
        .collect()
}

/// Searches the 3x3 cells around `p` in the subfield nearest the normal (then
/// its neighbouring directions) for the closest element of the same surface
/// (object side): `surfaces` gives each primitive's, `nearest` the subfield
/// nearest the normal where the primitive is planar (its element
/// direction), else `None` and the normal at `p` tells.
#[allow(clippy::too_many_arguments)]
pub(super) fn find_element(
    grid: &Grid,
    dirs: &DirectionSet,
    prim: &Primitive,
    surfaces: &[u32],
    nearest: Option<u32>,
    subfields: &[Subfield],
    own_ids: &[Vec<u32>],
    p: Vec3,
) -> u32 {
    let look = ElementSearch {
        grid,
        dirs,
        surfaces,
        subfields,
        own_ids,
    };
    let surface = surface_of(prim);
    // (A planar primitive's normal is the same everywhere: its element
    // direction is the direction nearest it.)
    let nearest = nearest.unwrap_or_else(|| dirs.nearest(prim.geometric_normal(p)).index);
    let found = look.search(nearest as usize, surface, p);
    if found != NO_ELEMENT {
        return found;
    }
    for (o, _) in dirs.neighbours(prim.geometric_normal(p)) {
        if o.index != nearest {
            let found = look.search(o.index as usize, surface, p);
            if found != NO_ELEMENT {
                return found;
            }
        }
    }
    NO_ELEMENT
}

/// The subfields [`find_element`] searches for the element of `prim` at
/// `p`, in its order (the nearest first, then its neighbours; at most 5).
pub(super) fn element_search_order(
    dirs: &DirectionSet,
    prim: &Primitive,
    nearest: Option<u32>,
    p: Vec3,
) -> Vec<u32> {
    let nearest = nearest.unwrap_or_else(|| dirs.nearest(prim.geometric_normal(p)).index);
    let mut order = vec![nearest];
    for (o, _) in dirs.neighbours(prim.geometric_normal(p)) {
        if o.index != nearest {
            order.push(o.index);
        }
    }
    order
}

/// What [`find_element`] searches: the grid, the directions, each
/// primitive's surface, the subfields and their own elements.
pub(super) struct ElementSearch<'a> {
    pub(super) grid: &'a Grid,
    pub(super) dirs: &'a DirectionSet,
    pub(super) surfaces: &'a [u32],
    pub(super) subfields: &'a [Subfield],
    pub(super) own_ids: &'a [Vec<u32>],
}

impl ElementSearch<'_> {
    /// The element of `surface` nearest `p` among the 3x3 rays around it in
    /// subfield `k` (within 3 cells; the nearest ray's alone when it holds
    /// one within a cell), or [`NO_ELEMENT`].
    #[inline]
    pub(super) fn search(&self, k: usize, surface: u32, p: Vec3) -> u32 {
        let grid = self.grid;
        let limit = 3.0 * grid.h;
        let dir = self.dirs.get(k);
        let sub = &self.subfields[k];
        let f = grid.to_frame(dir, p);
        let (ci, cj) = (
            floor_i32(grid.cell_coord(f.x)),
            floor_i32(grid.cell_coord(f.y)),
        );
        let mut best = (NO_ELEMENT, limit * limit);
        let consider = |ci: i32, cj: i32, best: &mut (u32, f32)| {
            let Some(range) = sub.ray(ci, cj) else { return };
            for t in range {
                let id = self.own_ids[k][t];
                if id != NO_ELEMENT && self.surfaces[sub.primitive(t) as usize] == surface {
                    let d2 = (grid.point(dir, ci, cj, sub.depth(t)) - p).length_squared();
                    if d2 < best.1 {
                        *best = (id, d2);
                    }
                }
            }
        };
        // Fast path: the nearest ray usually holds the element (planar surfaces always do).
        consider(ci, cj, &mut best);
        if best.0 != NO_ELEMENT && best.1 <= grid.h * grid.h {
            return best.0;
        }
        for dj in -1..=1 {
            for di in -1..=1 {
                if di != 0 || dj != 0 {
                    consider(ci + di, cj + dj, &mut best);
                }
            }
        }
        best.0
    }
}
