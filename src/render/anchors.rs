//! Anchors: the surfaces neighbouring pixels met, and the look-up of a
//! pixel's radiance from the nearest anchors on the same surface.

use super::hits::{meet_surface, plane_distance};
use crate::field::{FieldGeometry, SurfaceHit};
use crate::fieldfile::LightField;
use crate::tolerance::HIT_TIE;
use glam::Vec3;

/// What an anchor pixel's march found.
pub(super) struct Anchor {
    /// What its march met.
    pub(super) met: Met,
    /// The surface it hit.
    pub(super) hit: Option<SurfaceHit>,
    /// What its mirror bounce's march met.
    pub(super) bounce: Met,
    pub(super) radiance: Vec3,
}

/// How many primitives a march records meeting (a march keeps a bit per
/// slot in a `u16`). Among many small objects a march meets seven or more
/// (1000 spheres: 7.4 on average); a record that overflows cannot stand for
/// its pixel, so the pixels between anchors and the edge rays march.
pub(super) const MET: usize = 12;
const _: () = assert!(MET <= 16);

/// The primitives whose samples a march tested against its ray, in order,
/// without repeats; `overflow` when there were more than [`MET`]; `hit`
/// when it hit one.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Met {
    pub(super) prims: [u32; MET],
    pub(super) len: u8,
    pub(super) overflow: bool,
    pub(super) hit: bool,
}

/// How a mirror bounce's ray finds its surface.
pub(super) enum Bounce<'a> {
    /// Marched.
    March,
    /// Marched, recording what the march met.
    Record(&'a mut Met),
    /// Among the primitives the bounces of neighbouring rays met.
    Among(&'a Met),
}

impl Met {
    /// Records `prim`, saying where it is held (`None` once overflowed).
    #[inline]
    pub(super) fn add(&mut self, prim: u32) -> Option<usize> {
        let len = self.len as usize;
        if let Some(slot) = self.prims[..len].iter().position(|&p| p == prim) {
            return Some(slot);
        }
        if len == MET {
            self.overflow = true;
            None
        } else {
            self.prims[len] = prim;
            self.len += 1;
            Some(len)
        }
    }

    /// Moves `prim` to the front, keeping the others' order (or puts it
    /// there, where there is room).
    pub(super) fn lead(&mut self, prim: u32) {
        let len = self.len as usize;
        match self.prims[..len].iter().position(|&p| p == prim) {
            Some(i) => self.prims[..=i].rotate_right(1),
            None if len < MET => {
                self.prims[..=len].rotate_right(1);
                self.prims[0] = prim;
                self.len += 1;
            }
            None => {}
        }
    }

    pub(super) fn as_slice(&self) -> &[u32] {
        &self.prims[..self.len as usize]
    }

    /// What all of `mets` met together (`None` when too much).
    pub(super) fn union<'a>(mets: impl IntoIterator<Item = &'a Met>) -> Option<Met> {
        let mut all = Met::default();
        for m in mets {
            if m.overflow {
                return None;
            }
            all.hit |= m.hit;
            for &p in m.as_slice() {
                all.add(p);
            }
        }
        (!all.overflow).then_some(all)
    }
}

/// The first surface along ray `(o, d)` beyond `t_min` among the primitives
/// of `met`, met exactly (`Some(None)`: nothing, as the rays that met them
/// saw nothing), or `None` where a march must tell: none of them is hit
/// although one of those rays hit something.
pub(super) fn nearest_among(
    geo: &FieldGeometry,
    met: &Met,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
) -> Option<Option<SurfaceHit>> {
    let mut best: Option<SurfaceHit> = None;
    for &seed in met.as_slice().iter().filter(|&&p| p != leaving) {
        // A triangle of the surface already met, whose plane the ray meets
        // within a cell beyond that hit, would be walked to the same place
        // (one met before it may be a face across an edge, nearer).
        if best.is_some_and(|b| {
            geo.surfaces[b.prim as usize] == geo.surfaces[seed as usize]
                && !geo.mesh[seed as usize].alone()
                && plane_distance(geo, seed, o, d)
                    .is_some_and(|t| t >= b.t - HIT_TIE && t - b.t < geo.grid.h)
        }) {
            continue;
        }
        // Ties (a ray along two surfaces' edge) go to the first primitive.
        let t_max = best.map_or(f32::INFINITY, |b| b.t + HIT_TIE);
        let hit = meet_surface(geo, seed, o, d, t_min, t_max).filter(|&(p, _)| p != leaving);
        if let Some((prim, t)) =
            hit.filter(|&(p, t)| best.is_none_or(|b| t < b.t - HIT_TIE || p < b.prim))
        {
            best = Some(SurfaceHit {
                t,
                point: o + d * t,
                prim,
            });
        }
    }
    match best {
        Some(hit) => Some(Some(hit)),
        None if !met.hit => Some(None),
        None => None,
    }
}

/// What the four anchors around image point `(px, py)` (in pixels) met
/// together (`None` where that is too much to hold): at an image's border,
/// the nearest anchors.
pub(super) fn anchors_met_around(anchors: &[Vec<Anchor>], px: f32, py: f32) -> Option<Met> {
    // Anchor (a, b) is pixel (2a, 2b), its ray through that pixel's centre.
    let bracket = |p: f32, n: usize| {
        let a = ((p - 0.5) / 2.0).floor();
        let last = n.saturating_sub(1) as f32;
        (
            a.clamp(0.0, last) as usize,
            (a + 1.0).clamp(0.0, last) as usize,
        )
    };
    let (b0, b1) = bracket(py, anchors.len());
    let (a0, a1) = bracket(px, anchors.first().map_or(0, Vec::len));
    let (row0, row1) = (anchors.get(b0)?, anchors.get(b1)?);
    Met::union([
        &row0.get(a0)?.met,
        &row0.get(a1)?.met,
        &row1.get(a0)?.met,
        &row1.get(a1)?.met,
    ])
}

/// The anchors around pixel `(x, y)` (left-right, above-below or the four
/// corners; two are repeated to fill four), or `None` at the image's edge
/// where one is missing.
pub(super) fn anchors_around<'a>(
    anchor: &impl Fn(u32, u32) -> &'a Anchor,
    (x, y): (u32, u32),
    (w, h): (u32, u32),
) -> Option<[&'a Anchor; 4]> {
    let (x0, x1) = if x % 2 == 0 { (x, x) } else { (x - 1, x + 1) };
    let (y0, y1) = if y % 2 == 0 { (y, y) } else { (y - 1, y + 1) };
    (x1 < w && y1 < h).then(|| {
        [
            anchor(x0, y0),
            anchor(x1, y0),
            anchor(x0, y1),
            anchor(x1, y1),
        ]
    })
}

/// The paper's look-up: nearest direction, nearest ray through the eye, and
/// the radiance of the T-intersection that sends light towards it.
pub fn nearest_radiance(field: &LightField, o: Vec3, d: Vec3) -> Vec3 {
    let geo = &field.geometry;
    let oriented = geo.directions.nearest(d);
    let k = oriented.index as usize;
    let w = geo.directions.get(k).w;
    // The ray's address: where it crosses the subfield's base plane (through
    // the grid centre, normal to w), rounded to the nearest ray.
    let z = (o - geo.grid.center).dot(w);
    let cross = o - d * (z / d.dot(w));
    let (i, j) = geo.nearest_cell(k, cross);
    let sub = geo.subfield(k);
    let Some(range) = sub.ray(i, j) else {
        return geo.lights.escaped(d);
    };
    // Depths ascend along the ray: a bisection, so that deep rays (many
    // objects) cost only a few reads more.
    let found = if !oriented.flipped {
        sub.first_deeper(range, z)
    } else {
        sub.last_shallower(range, z)
    };
    match found {
        // It must send light back along the ray, towards the eye.
        Some(t) if sub.along_w(t) == oriented.flipped => field.radiance_out(k, t),
        Some(_) => Vec3::ZERO,
        None => geo.lights.escaped(d),
    }
}
