//! The march: a camera ray's walk through the cells of the subfield nearest
//! its direction, testing exactly the primitives whose samples (the
//! T-intersections of the cells' rays) lie near it, in small named steps:
//! clipping to the field's bounds, the cell walk ([`CellWalk`], a 2D DDA
//! over the subfield's grid), skipping blocks that hold nothing near the
//! ray, the samples of a cell (and at a rim its neighbours'), the exact
//! meeting of a sample's primitive ([`March::meet_sample`]), its acceptance
//! and ties ([`March::consider`]), and the repair at a rectangle's edge
//! ([`nearer_beside`]).

use super::anchors::Met;
use super::cells::CellWalk;
use super::hits::{front_normal, meet, meet_surface};
use super::walk::walk_to_crossing;
use super::FrameCounts;
use crate::field::directions::Direction;
use crate::field::{bands_between, floor_i32, FieldGeometry, Grid, SubRef, SurfaceHit};
use crate::tolerance::{HIT_TIE, TRIANGLE_MARGIN};
use glam::{Vec2, Vec3};

/// The first surface along ray `(o, d)` beyond `t_min` (never `leaving`)
/// that the field holds, and the subfield it was looked up in; the
/// primitives met exactly go to `met`, the work done to `work`.
pub(super) fn march_counting(
    geo: &FieldGeometry,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
    met: &mut Met,
    work: &mut FrameCounts,
) -> (Option<SurfaceHit>, usize) {
    let grid = &geo.grid;
    let k = geo.directions.nearest(d).index as usize;
    let Some((t_in, t_out)) = clip_to_bounds(grid, o, d, t_min) else {
        return (None, k);
    };
    // From far away (an eye at 1e20), walk from where the ray enters the
    // bounding sphere: the walk below is in f32 about the origin, and the
    // cells of a far origin rounded to garbage (billions of them to walk).
    if (o - grid.center).length_squared() > (FAR_RADII * grid.radius).powi(2) {
        let entry = o + d * t_in;
        if (entry - grid.center).length_squared() > (2.0 * grid.radius).powi(2) {
            // Too far for f32 to place the ray near the scene at all.
            return (None, k);
        }
        let (hit, k) = march_counting(geo, entry, d, 0.0, leaving, met, work);
        return (hit.map(|h| SurfaceHit { t: t_in + h.t, ..h }), k);
    }
    let dir = geo.directions.get(k);
    let f0 = grid.to_frame(dir, o);
    let dv = Vec3::new(d.dot(dir.a), d.dot(dir.b), d.dot(dir.w));
    let mut cells = CellWalk::new(grid, f0, dv, t_in);
    let mut march = March::new(geo, k, (o, d), t_min, leaving, (f0, dv), &cells);
    let mut t_enter = t_in;
    loop {
        let t_exit = cells.t_exit();
        let t_exit = if t_exit < t_out { t_exit } else { t_out };
        let jump = if march.outside(cells.cell) {
            if march.moves_away(cells.cell, cells.du) {
                break;
            }
            None
        } else {
            march.visit_cell(&cells, (t_enter, t_exit), met, work)
        };
        if march.best.as_ref().is_some_and(|b| b.t <= t_exit) || t_exit >= t_out {
            break;
        }
        t_enter = t_exit;
        match jump {
            // Nothing in the cells passed over; restart the walk at `to`.
            Some(to) => {
                if to >= t_out || march.best.as_ref().is_some_and(|b| b.t <= to) {
                    break;
                }
                t_enter = to;
                cells.jump_to(to);
            }
            None => cells.step(),
        }
    }
    work.walk_steps += march.walk_steps;
    (march.finish(met), k)
}

/// Where ray `(o, d)` enters and leaves the field's bounding sphere, from
/// `t_min` on (`None`: it misses, or leaves before `t_min`).
fn clip_to_bounds(grid: &Grid, o: Vec3, d: Vec3, t_min: f32) -> Option<(f32, f32)> {
    let (near, far) = crate::intersect::sphere_roots(grid.center, grid.radius, o, d)?;
    let t_in = near.max(t_min);
    (t_in < far).then_some((t_in, far))
}

/// How a sample's primitive meets the ray.
enum Meeting {
    /// At `t`, on `prim` (the sample's, or the triangle a walk over its
    /// mesh reached), `beyond_edge` where that lies on a rectangle's plane
    /// beyond its edges.
    Hit {
        prim: u32,
        t: f32,
        beyond_edge: bool,
    },
    /// Not, for a reason that holds for all its samples.
    Refused,
    /// Not from this sample.
    Passed,
}

/// One march in progress: the ray in its subfield's frame, and what it has
/// found so far.
struct March<'a> {
    geo: &'a FieldGeometry,
    k: usize,
    dir: &'a Direction,
    sub: SubRef<'a>,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
    /// The ray's origin and direction in the subfield's frame.
    f0: Vec3,
    dv: Vec3,
    /// 1 / `dv.z`, or 0 for a ray across the subfield's direction.
    inv_dz: f32,
    /// Margins (along the ray, in depth, for steep surfaces' samples).
    margin: f32,
    z_margin: f32,
    steep_margin: f32,
    /// How far along the ray a sample's crossing may lie outside its cell
    /// and still pass the exact hit's test (within a cell of the cell's
    /// edges): where a surface ends (a corner), the column the ray meets it
    /// in may hold no sample of it, its neighbour's does.
    reach: f32,
    /// The stored rectangle of columns, `(ia, ib, ja, jb)`: cells outside
    /// it hold nothing.
    stored: (i32, i32, i32, i32),
    /// The nearest hit so far.
    best: Option<SurfaceHit>,
    /// Per slot of `met` (a bit each: [`MET`](super::anchors::MET) <= 16), whether its primitive's meeting was refused for
    /// a reason that holds for all its samples.
    refused: u16,
    /// Whether `best` lies on a rectangle's plane beyond its edges.
    best_beyond_edge: bool,
    /// The nearest meeting with a rectangle's plane refused just beyond its
    /// edges: its distance and point.
    edge_miss: Option<(f32, Vec3)>,
    /// Mesh triangles its walks visited.
    walk_steps: u64,
}

impl<'a> March<'a> {
    fn new(
        geo: &'a FieldGeometry,
        k: usize,
        (o, d): (Vec3, Vec3),
        t_min: f32,
        leaving: u32,
        (f0, dv): (Vec3, Vec3),
        cells: &CellWalk,
    ) -> Self {
        let grid = &geo.grid;
        let sub = geo.subfield(k);
        let margin = 2.0 * grid.h;
        March {
            geo,
            k,
            dir: geo.directions.get(k),
            sub: sub.clone(),
            o,
            d,
            t_min,
            leaving,
            f0,
            dv,
            inv_dz: if dv.z.abs() > 1e-6 { 1.0 / dv.z } else { 0.0 },
            margin,
            z_margin: 2.0 * grid.h,
            steep_margin: STEEP_DEPTH_CELLS * grid.h,
            reach: cells
                .t_delta
                .x
                .min(cells.t_delta.y)
                .clamp(margin, REACH_CELLS * grid.h),
            stored: (
                sub.i0,
                sub.i0 + sub.cols as i32 - 1,
                sub.j0,
                sub.j0 + sub.rows as i32 - 1,
            ),
            best: None,
            refused: 0,
            best_beyond_edge: false,
            edge_miss: None,
            walk_steps: 0,
        }
    }

    /// Whether `cell` lies outside the stored rectangle.
    #[inline]
    fn outside(&self, cell: (i32, i32)) -> bool {
        let (ia, ib, ja, jb) = self.stored;
        cell.0 < ia || cell.0 > ib || cell.1 < ja || cell.1 > jb
    }

    /// Whether a ray in `cell` (outside the stored rectangle) moving along
    /// `du` never comes back to it.
    #[inline]
    fn moves_away(&self, cell: (i32, i32), du: Vec2) -> bool {
        let (ia, ib, ja, jb) = self.stored;
        (cell.0 < ia && du.x <= 0.0)
            || (cell.0 > ib && du.x >= 0.0)
            || (cell.1 < ja && du.y <= 0.0)
            || (cell.1 > jb && du.y >= 0.0)
    }

    /// Tests the samples of the walk's cell, which the ray spans from
    /// `t_enter` to `t_exit`; where the cell's block holds no surface near
    /// the ray, when the walk may jump on.
    fn visit_cell(
        &mut self,
        cells: &CellWalk,
        (t_enter, t_exit): (f32, f32),
        met: &mut Met,
        work: &mut FrameCounts,
    ) -> Option<f32> {
        let cell = cells.cell;
        let (f0, dv) = (self.f0, self.dv);
        // Depths the ray spans in this cell (with margins), in order.
        let (za, zb) = (
            f0.z + dv.z * (t_enter - self.margin),
            f0.z + dv.z * (t_exit + self.margin),
        );
        let (zlo, zhi) = if dv.z >= 0.0 { (za, zb) } else { (zb, za) };
        let span = (f0.z + dv.z * t_enter, f0.z + dv.z * t_exit);
        // Skip the cell when its block holds no surface near those depths
        // (one small look-up instead of the cell's lists).
        let block = self.sub.block_range(cell.0, cell.1);
        let near =
            block.is_some_and(|(lo, hi)| zhi >= lo - self.z_margin && zlo <= hi + self.z_margin);
        let jump = match (near, block) {
            (false, Some(depths)) => self.past_block(cells, depths, (zlo, zhi), t_exit),
            _ => None,
        };
        work.cells += 1;
        // The ray's own column, then (at a rim) its eight neighbours':
        // where the ray crosses a surface within a cell of that surface's
        // edge or silhouette, the column of the crossing may hold no sample
        // of it (its centre ray passes the surface by), while a
        // neighbouring column's does.
        let columns = match near {
            false => 0,
            true if self.rim_here(cell, zlo, zhi) => NEIGHBOURHOOD.len(),
            true => 1,
        };
        // The mesh surfaces the ray's own column holds near its depths: a
        // neighbour's triangle of one of them, near the same depth, would
        // be walked to where the own column's is.
        let mut own_meshes = [(u32::MAX, 0.0f32); OWN_MESHES];
        let depths = (zlo, zhi, span);
        for (c, &(di, dj)) in NEIGHBOURHOOD[..columns].iter().enumerate() {
            let column = (cell.0 + di, cell.1 + dj);
            let Some(range) = self.sub.ray(column.0, column.1) else {
                continue;
            };
            let window = self
                .sub
                .window(range, zlo - self.steep_margin, zhi + self.steep_margin);
            for t in window {
                let sample = Sample {
                    t,
                    column,
                    own: c == 0,
                };
                let go_on = self.test_sample(
                    &sample,
                    cell,
                    depths,
                    (t_enter, t_exit),
                    &mut own_meshes,
                    met,
                    work,
                );
                if !go_on {
                    break;
                }
            }
        }
        jump
    }

    /// Whether the ray's column `cell` is a rim at the depths `[zlo, zhi]`
    /// its samples are read at (widened as they are).
    #[inline]
    fn rim_here(&self, cell: (i32, i32), zlo: f32, zhi: f32) -> bool {
        let bands = self.geo.rim_bands(self.k, cell.0, cell.1);
        let (lo, hi) = (zlo - self.steep_margin, zhi + self.steep_margin);
        bands != 0 && bands & bands_between(&self.sub, lo, hi) != 0
    }

    /// Where the walk may jump to from a cell whose block holds surfaces
    /// only at `(lo, hi)`, away from the ray's depths `(zlo, zhi)` there.
    fn past_block(
        &self,
        cells: &CellWalk,
        (lo, hi): (f32, f32),
        (zlo, zhi): (f32, f32),
        t_exit: f32,
    ) -> Option<f32> {
        // The depth along the ray is monotone: the next cells of this block
        // fail the same test until the ray's far end reaches the block's
        // depths (a little before, for rounding), or all of them once its
        // near end has passed them. Jump there, or to where the ray leaves
        // the block.
        let (f0z, dvz, zm) = (self.f0.z, self.dv.z, self.z_margin);
        let slack = self.margin + 1e-2 * self.geo.grid.h;
        let until = if dvz > 0.0 && zlo <= hi + zm {
            (lo - zm - f0z) * self.inv_dz - slack
        } else if dvz < 0.0 && zhi >= lo - zm {
            (hi + zm - f0z) * self.inv_dz - slack
        } else {
            f32::INFINITY
        };
        let (ia, _, ja, _) = self.stored;
        let to = until.min(cells.leaves_block(ia, ja));
        (to > t_exit).then_some(to)
    }

    /// Tests one sample of the cell's (or a neighbouring) column against
    /// the ray; `false` once the column's samples lie beyond the ray.
    #[allow(clippy::too_many_arguments)]
    fn test_sample(
        &mut self,
        sample: &Sample,
        cell: (i32, i32),
        (zlo, zhi, span): (f32, f32, (f32, f32)),
        (t_enter, t_exit): (f32, f32),
        own_meshes: &mut [(u32, f32); OWN_MESHES],
        met: &mut Met,
        work: &mut FrameCounts,
    ) -> bool {
        // Depths ascend along the list: past the widest window, done.
        work.samples += 1;
        let z = self.sub.depth(sample.t);
        if z > zhi + self.steep_margin {
            return false;
        }
        if z < zlo - self.steep_margin {
            return true;
        }
        // Depth of the camera ray where it would meet this surface sample.
        let tz = if self.inv_dz != 0.0 {
            (z - self.f0.z) * self.inv_dz
        } else {
            t_enter
        };
        let outside = tz < t_enter - self.reach || tz > t_exit + self.reach;
        let prim_id = self.sub.primitive(sample.t);
        if prim_id == self.leaving {
            return true;
        }
        if outside && !steep_sample(self.geo, self.dir, sample.column, z, prim_id, span) {
            return true;
        }
        if self.other_layer(sample.own, prim_id, z, own_meshes) {
            return true;
        }
        // The ray meets a primitive at the same place whichever of its
        // samples led here: once it is the nearest hit, or its meeting has
        // been refused for a reason no sample changes (missed, behind the
        // ray, beyond the nearest), its other samples need no test.
        let slot = met.add(prim_id);
        if self.best.as_ref().is_some_and(|b| b.prim == prim_id)
            || slot.is_some_and(|s| self.refused & (1 << s) != 0)
        {
            return true;
        }
        work.tests += 1;
        match self.meet_sample(prim_id, sample.own, met) {
            Meeting::Hit {
                prim,
                t: th,
                beyond_edge,
            } => self.consider(cell, sample, prim, th, beyond_edge),
            Meeting::Refused => {
                if let Some(s) = slot {
                    self.refused |= 1 << s;
                }
            }
            Meeting::Passed => {}
        }
        true
    }

    /// Whether a neighbouring column's sample of mesh triangle `prim` at
    /// depth `z` is of a mesh surface the own column holds at about that
    /// depth (a walk from the own column's would reach the same place);
    /// the own column's mesh samples are recorded in `own_meshes`.
    #[inline]
    fn other_layer(
        &self,
        own: bool,
        prim: u32,
        z: f32,
        own_meshes: &mut [(u32, f32); OWN_MESHES],
    ) -> bool {
        let geo = self.geo;
        if geo.mesh[prim as usize].alone() {
            return false;
        }
        let surface = geo.surfaces[prim as usize];
        if own {
            if let Some(free) = own_meshes.iter_mut().find(|m| m.0 == u32::MAX) {
                *free = (surface, z);
            }
            return false;
        }
        own_meshes
            .iter()
            .any(|&(s, zo)| s == surface && (z - zo).abs() <= mesh_layer_gap(geo, self.dir, prim))
    }

    /// Where the ray meets primitive `prim` of a sample (`own`: of the
    /// ray's own column), exactly.
    fn meet_sample(&mut self, prim: u32, own: bool, met: &mut Met) -> Meeting {
        let (geo, o, d) = (self.geo, self.o, self.d);
        let plane = geo.planes[prim as usize];
        let met_at = if plane != glam::Vec4::ZERO {
            let n = plane.truncate();
            let th = (plane.w - n.dot(o)) / n.dot(d);
            match geo.primitives[prim as usize].kind {
                crate::field::primitive::PrimKind::Quad {
                    origin,
                    edge_u,
                    edge_v,
                } => match self.meet_rectangle(th, own, (origin, edge_u, edge_v)) {
                    Ok(beyond_edge) => Meeting::Hit {
                        prim,
                        t: th,
                        beyond_edge,
                    },
                    Err(meeting) => return meeting,
                },
                crate::field::primitive::PrimKind::Triangle {
                    corners: [a, b, c], ..
                } => match self.meet_triangle(prim, th, [a, b, c], met) {
                    Some((prim, t)) => Meeting::Hit {
                        prim,
                        t,
                        beyond_edge: false,
                    },
                    None => return Meeting::Refused,
                },
                crate::field::primitive::PrimKind::Sphere { .. } => Meeting::Hit {
                    prim,
                    t: th,
                    beyond_edge: false,
                },
            }
        } else {
            // A sphere: the first crossing along the camera ray (its side
            // need not be the one this subfield's bit records, near the
            // silhouette the two differ).
            match meet(geo, prim, o, d, self.t_min, f32::INFINITY) {
                Some(t) => Meeting::Hit {
                    prim,
                    t,
                    beyond_edge: false,
                },
                None => return Meeting::Refused,
            }
        };
        match met_at {
            Meeting::Hit { t, .. }
                if t.is_nan()
                    || t <= self.t_min
                    || self.best.as_ref().is_some_and(|b| t > b.t + HIT_TIE) =>
            {
                Meeting::Refused
            }
            meeting => meeting,
        }
    }

    /// Whether the ray meeting a rectangle's plane at `th` meets the
    /// rectangle: `Ok(beyond its edges)`, within half a cell of them (a
    /// rectangle has no neighbour to hand over to at its edges; only its
    /// own column's samples take it beyond them), or how it does not.
    fn meet_rectangle(
        &mut self,
        th: f32,
        own: bool,
        (origin, edge_u, edge_v): (Vec3, Vec3, Vec3),
    ) -> Result<bool, Meeting> {
        let h = self.geo.grid.h;
        // In units of edge length: rel . e / |e|^2 within
        // [-h / 2|e|, 1 + h / 2|e|], multiplied through by |e|^2.
        let p = self.o + self.d * th;
        let rel = p - origin;
        let (qu, qv) = (edge_u.length_squared(), edge_v.length_squared());
        let (mu, mv) = (0.5 * h * qu.sqrt(), 0.5 * h * qv.sqrt());
        let (au, av) = (rel.dot(edge_u), rel.dot(edge_v));
        let (mu, mv) = if own { (mu, mv) } else { (0.0, 0.0) };
        if au >= -mu && au <= qu + mu && av >= -mv && av <= qv + mv {
            return Ok(au < 0.0 || au > qu || av < 0.0 || av > qv);
        }
        if !own {
            return Err(Meeting::Passed);
        }
        // Just beyond the edge, a corner: the surface the ray meets there
        // may be held by the next column.
        let (nu, nv) = (EDGE_CELLS * mu, EDGE_CELLS * mv);
        let near_edge = au >= -nu && au <= qu + nu && av >= -nv && av <= qv + nv;
        if near_edge && self.edge_miss.is_none_or(|(t, _)| th < t) {
            self.edge_miss = Some((th, p));
        }
        Err(Meeting::Refused)
    }

    /// The triangle of `prim`'s mesh the ray crosses near `prim` (whose
    /// plane it meets at `th`), and where: `prim` itself within
    /// `TRIANGLE_MARGIN` cells beyond its edges; beyond them, the mesh is
    /// walked to the triangle the ray crosses (in a dense mesh that one is
    /// often sampled by no ray near this one), and a triangle steep to the
    /// subfield (a mesh's silhouette) has its plane reach far beyond it
    /// within one cell. A surface crossed beyond the nearest hit so far by
    /// more than a cell is not walked to.
    fn meet_triangle(
        &mut self,
        prim: u32,
        th: f32,
        [a, b, c]: [Vec3; 3],
        met: &mut Met,
    ) -> Option<(u32, f32)> {
        let h = self.geo.grid.h;
        let p = self.o + self.d * th;
        if crate::intersect::triangle_holds(a, b, c, p, TRIANGLE_MARGIN * h) {
            return Some((prim, th));
        }
        if self.best.as_ref().is_some_and(|b| th > b.t + h) {
            return None;
        }
        let (found, t) = walk_to_crossing(self.geo, prim, self.o, self.d, &mut self.walk_steps)?;
        if found == self.leaving {
            return None;
        }
        met.add(found);
        Some((found, t))
    }

    /// Takes the ray's meeting with `prim` at `th` (from `sample`, tested
    /// in `cell`) as the nearest hit where it lies in (or next to) the
    /// cell's column, near the depth the field recorded there, and before
    /// the nearest so far (a tie, a ray along two surfaces' edge, goes to
    /// the one facing the ray, else to the first primitive, as exact ray
    /// casting).
    fn consider(
        &mut self,
        cell: (i32, i32),
        sample: &Sample,
        prim: u32,
        th: f32,
        beyond_edge: bool,
    ) {
        let (geo, d) = (self.geo, self.d);
        let grid = &geo.grid;
        let p = self.o + d * th;
        let fp = grid.to_frame(self.dir, p);
        if (fp.x - grid.cell_centre(cell.0)).abs() > 1.5 * grid.h
            || (fp.y - grid.cell_centre(cell.1)).abs() > 1.5 * grid.h
        {
            return;
        }
        // |dz| within 1.5 h (1 + 2 tan), multiplied through by cos.
        let ng = front_normal(geo, prim, p);
        let cos = ng.dot(self.dir.w).abs().max(0.05);
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        // (A neighbour's sample lies up to a diagonal further off.)
        let cells = if sample.own { 1.5 } else { 3.0 };
        if (fp.z - self.sub.depth(sample.t)).abs() * cos > cells * grid.h * (cos + 2.0 * sin) {
            return;
        }
        let facing = ng.dot(d) < 0.0;
        let better = match &self.best {
            None => true,
            Some(b) => {
                th < b.t - HIT_TIE
                    || (th - b.t).abs() <= HIT_TIE && {
                        let best_facing = front_normal(geo, b.prim, b.point).dot(d) < 0.0;
                        (facing && !best_facing) || (facing == best_facing && prim < b.prim)
                    }
            }
        };
        if better {
            self.best_beyond_edge = beyond_edge;
            self.best = Some(SurfaceHit {
                t: th,
                point: p,
                prim,
            });
        }
    }

    /// The march's answer: where it is doubtful at a rectangle's edge, the
    /// columns around it tell.
    fn finish(self, met: &mut Met) -> Option<SurfaceHit> {
        let (geo, d) = (self.geo, self.d);
        let around = match &self.best {
            Some(hit) if self.best_beyond_edge => Some(hit.point),
            Some(hit) => self
                .edge_miss
                .filter(|&(t, _)| t < hit.t && front_normal(geo, hit.prim, hit.point).dot(d) >= 0.0)
                .map(|(_, p)| p),
            None => self.edge_miss.map(|(_, p)| p),
        };
        match around {
            Some(p) => nearer_beside(
                geo,
                self.k,
                self.o,
                d,
                self.t_min,
                self.leaving,
                p,
                self.best,
                met,
            ),
            None => self.best,
        }
    }
}

/// A sample read by a march: T-intersection `t` of `column`, the ray's own
/// column or a neighbour's.
struct Sample {
    t: usize,
    column: (i32, i32),
    own: bool,
}

/// The first surface among those the field holds around point `p` (on the
/// ray, at a rectangle's edge) that the ray meets before `best`. A march
/// allows a rectangle's plane half a cell beyond its edges, so that
/// surfaces meeting at a convex edge leave no gap; at a concave edge (two
/// walls' corner) the column the ray crosses may hold only the plane it
/// overshoots, or none it meets, while the next columns hold the wall the
/// ray really meets.
#[allow(clippy::too_many_arguments)]
fn nearer_beside(
    geo: &FieldGeometry,
    k: usize,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
    p: Vec3,
    mut best: Option<SurfaceHit>,
    met: &mut Met,
) -> Option<SurfaceHit> {
    let grid = &geo.grid;
    let dir = geo.directions.get(k);
    let sub = geo.subfield(k);
    let f = grid.to_frame(dir, p);
    let (i, j) = (
        floor_i32(grid.cell_coord(f.x)),
        floor_i32(grid.cell_coord(f.y)),
    );
    // The walls at a corner are often steep to the subfield, their samples
    // in neighbouring columns far apart in depth: as far as a march allows.
    let tolerance = STEEP_DEPTH_CELLS * grid.h;
    for (di, dj) in (-1..=1).flat_map(|a| (-1..=1).map(move |b| (a, b))) {
        let Some(range) = sub.ray(i + di, j + dj) else {
            continue;
        };
        for t in sub.window(range, f.z - tolerance, f.z + tolerance) {
            let prim = sub.primitive(t);
            if best.is_some_and(|b| b.prim == prim)
                || prim == leaving
                || (sub.depth(t) - f.z).abs() > tolerance
            {
                continue;
            }
            let t_max = best.map_or(f32::INFINITY, |b| b.t);
            let met_here = meet_surface(geo, prim, o, d, t_min, t_max);
            // Only the front of a surface (the back of a one-sided wall
            // beyond the corner would be black).
            if let Some((prim, th)) = met_here
                .filter(|&(p, th)| p != leaving && front_normal(geo, p, o + d * th).dot(d) < 0.0)
            {
                met.add(prim);
                best = Some(SurfaceHit {
                    t: th,
                    point: o + d * th,
                    prim,
                });
            }
        }
    }
    best
}

/// How many mesh samples of its own column a march remembers when it reads
/// a rim's neighbours.
const OWN_MESHES: usize = 8;

/// The most depth between samples of one mesh surface in neighbouring
/// columns, for triangle `prim`'s slope to `dir` (up to [`STEEP_TAN`]).
#[inline]
fn mesh_layer_gap(
    geo: &FieldGeometry,
    dir: &crate::field::directions::Direction,
    prim: u32,
) -> f32 {
    let cos = geo.planes[prim as usize]
        .truncate()
        .dot(dir.w)
        .abs()
        .max(1.0 / (1.0 + STEEP_TAN * STEEP_TAN).sqrt());
    let tan = (1.0 - cos * cos).max(0.0).sqrt() / cos;
    3.0 * geo.grid.h * (1.0 + tan)
}

/// The columns a march reads samples from at each cell near a surface, as
/// offsets from the ray's cell: its own first, then its eight neighbours.
const NEIGHBOURHOOD: [(i32, i32); 9] = [
    (0, 0),
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (1, -1),
    (-1, 1),
    (1, 1),
];

/// How far beyond a rectangle's edges, in cells, a refused meeting with its
/// plane still marks a corner for [`nearer_beside`].
const EDGE_CELLS: f32 = 4.0;

/// The longest stretch of ray, in cells, beyond a cell over which its
/// samples are tested against the ray.
const REACH_CELLS: f32 = 12.0;

/// Beyond this many bounding radii from the centre, a ray is marched from
/// where it enters the bounding sphere ([`march`]).
const FAR_RADII: f32 = 64.0;

/// The most tangent of the angle between a surface's normal and a
/// subfield's direction for which a march accepts the surface's samples by
/// their slope (the ray then meets the surface at about 14 degrees; 8 made
/// no difference on the demo and meshes_lens; 2 left grazing corners dark
/// until [`nearer_beside`] met corners from the neighbouring columns).
const STEEP_TAN: f32 = 4.0;
/// Depth, in cells, within which a sample of the steepest accepted surface
/// may lie off the ray and still mark its crossing in the ray's cell.
const STEEP_DEPTH_CELLS: f32 = 1.5 * (1.0 + 2.0 * STEEP_TAN);

/// Whether the sample at depth `z` on the line of `cell`, of primitive
/// `prim`, may mark a crossing of the ray whose depths in that cell span
/// `span`: a surface steep to the subfield's direction is sampled in depth
/// steps of many cells' width, so its sample on the cell's line can lie well
/// off the ray's depths; it is accepted within the tolerance of its slope
/// there (as the exact hit's own depth test), up to [`STEEP_TAN`].
#[inline(never)]
fn steep_sample(
    geo: &FieldGeometry,
    dir: &crate::field::directions::Direction,
    cell: (i32, i32),
    z: f32,
    prim: u32,
    span: (f32, f32),
) -> bool {
    let h = geo.grid.h;
    let (lo, hi) = if span.0 <= span.1 {
        span
    } else {
        (span.1, span.0)
    };
    let dz = (lo - z).max(z - hi).max(0.0);
    if dz > STEEP_DEPTH_CELLS * h {
        return false;
    }
    let n = geo.planes[prim as usize].truncate();
    let n = if n != Vec3::ZERO {
        n
    } else {
        let p = geo.grid.point(dir, cell.0, cell.1, z);
        // Sample and crossing both lie on a sphere: no further apart than
        // its diameter.
        let sphere = geo.spheres[prim as usize];
        if sphere != glam::Vec4::ZERO && dz > 2.0 * (sphere.w.abs() + h) {
            return false;
        }
        front_normal(geo, prim, p)
    };
    let cos = n
        .dot(dir.w)
        .abs()
        .max(1.0 / (1.0 + STEEP_TAN * STEEP_TAN).sqrt());
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    dz * cos <= 1.5 * h * (cos + 2.0 * sin)
}
