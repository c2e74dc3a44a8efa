//! The order a frame of a field read on first use shades its pixels in: by
//! the subfield each pixel's shading reads first (its mirror bounce's, or
//! its elements'), so that a cache smaller than the subfields a frame
//! reads decodes each about once a pass.

use super::Tally;
use crate::field::{FieldGeometry, SurfaceHit};
use glam::Vec3;
use rayon::prelude::*;

/// Items shaded between two flushes of a thread's march counts.
const CHUNK: usize = 64;

/// Whether a frame shades its pixels in the order of [`bounce_subfield`]:
/// only where the field is read on first use. A curved mirror's pixels
/// reflect every direction within a few rows, so in the pixels' own order
/// a cache smaller than the subfields they read decodes each many times a
/// pass; a field held in memory has nothing to gain and shades each pixel
/// as soon as its surface is found (the march's cells still in cache).
pub(super) fn ordered(geo: &FieldGeometry) -> bool {
    geo.lazy.is_some()
}

/// The subfield a pixel's shading at `hit` (its ray of direction `d`
/// marched in subfield `k`) reads first beyond its own: for a specular
/// surface the one nearest its mirror direction (a glossy lobe's centre);
/// for a diffuse planar primitive the subfield of its elements (a dense
/// mesh's triangles face every way, and those without an irradiance map
/// read their elements there); else `k`.
pub(super) fn bounce_subfield(
    geo: &FieldGeometry,
    d: Vec3,
    hit: &Option<SurfaceHit>,
    k: usize,
) -> u32 {
    let Some(hit) = hit else {
        return k.min(u32::MAX as usize) as u32;
    };
    if geo.material_of(hit.prim).is_specular() {
        let n = geo.primitives[hit.prim as usize].shading_normal(hit.point);
        return geo.directions.nearest(d - 2.0 * d.dot(n) * n).index;
    }
    match geo.element_directions[hit.prim as usize] {
        u32::MAX => k.min(u32::MAX as usize) as u32,
        element => element,
    }
}

/// Which way a pass runs through the keys: successive passes of a frame
/// alternate, so that each begins with the subfields the one before ended
/// with, still in the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Sweep {
    /// From the lowest key.
    Up,
    /// From the highest key.
    Down,
}

/// `work(i)` for every `i` below `keys.len()`, done in parallel in the
/// order of `keys[i]` (then `i`; the other way round for [`Sweep::Down`]),
/// each thread's march counts flushed into `tally`; the results in the
/// order of `i`. The results do not depend on the order, only the cache's
/// work does.
pub(super) fn in_key_order<T: Send>(
    keys: &[u32],
    sweep: Sweep,
    tally: &Tally,
    work: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    let mut order: Vec<(u32, u32)> = keys.iter().zip(0..).map(|(&k, i)| (k, i)).collect();
    order.sort_unstable();
    if sweep == Sweep::Down {
        order.reverse();
    }
    let done: Vec<(u32, T)> = order
        .par_chunks(CHUNK)
        .flat_map_iter(|chunk| {
            let part: Vec<_> = chunk.iter().map(|&(_, i)| (i, work(i as usize))).collect();
            tally.flush(0, 0);
            part
        })
        .collect();
    let mut slots: Vec<Option<T>> = (0..keys.len()).map(|_| None).collect();
    for (i, t) in done {
        slots[i as usize] = Some(t);
    }
    slots.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_runs_in_key_order_and_results_come_back_in_item_order() {
        let keys = [5, 1, 3, 1, 0];
        let tally = Tally::default();
        let seen = std::sync::Mutex::new(Vec::new());
        let out = in_key_order(&keys, Sweep::Up, &tally, |i| {
            seen.lock().unwrap().push(i);
            10 * i
        });
        assert_eq!(out, [0, 10, 20, 30, 40]);
        // One chunk: one thread, in the keys' order (ties by item).
        assert_eq!(*seen.lock().unwrap(), [4, 1, 3, 2, 0]);
        seen.lock().unwrap().clear();
        let down = in_key_order(&keys, Sweep::Down, &tally, |i| {
            seen.lock().unwrap().push(i);
            10 * i
        });
        assert_eq!(down, out);
        assert_eq!(*seen.lock().unwrap(), [0, 2, 3, 1, 4]);
    }
}
