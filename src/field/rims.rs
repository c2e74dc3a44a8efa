//! Rims: the stored rays of a subfield beside which a surface begins or
//! ends, where a march must also read the neighbouring rays' samples.

use super::Subfield;
use std::sync::OnceLock;

/// Per subfield, a bit per stored ray (row-major over its rectangle, 64 per
/// word): set where one of the eight neighbouring rays holds more
/// T-intersections of some surface than this ray does. A ray crossing a
/// surface near its edge or silhouette, in a column whose centre ray passes
/// the surface by, finds the surface only in such a neighbour; away from
/// rims every neighbour holds the same surfaces as the ray itself, so a
/// march reads its own column alone. Computed on first use, per subfield
/// (derived from the samples, never stored in a file).
#[derive(Debug, Clone, Default)]
pub struct Rims(Vec<OnceLock<Vec<u64>>>);

impl Rims {
    /// Room for `subfields` subfields, none computed yet.
    pub fn new(subfields: usize) -> Self {
        Rims((0..subfields).map(|_| OnceLock::new()).collect())
    }

    /// Whether stored ray `(i, j)` of subfield `k` (`sub`) is a rim, its
    /// bits computed from `surfaces` (the surface of each primitive) on
    /// first use. `false` outside the stored rectangle.
    #[inline]
    pub fn is_rim(&self, k: usize, sub: &Subfield, surfaces: &[u32], i: i32, j: i32) -> bool {
        match self.0.get(k) {
            Some(cell) => rim_at(cell, sub, surfaces, i, j),
            // (Every stored ray, where no bits are kept.)
            None => sub.ray(i, j).is_some(),
        }
    }
}

/// Whether stored ray `(i, j)` of `sub` is a rim, its bits kept in `cell`
/// (found from `surfaces` on first use). `false` outside the stored
/// rectangle.
#[inline]
pub(super) fn rim_at(
    cell: &OnceLock<Vec<u64>>,
    sub: &Subfield,
    surfaces: &[u32],
    i: i32,
    j: i32,
) -> bool {
    let (ci, cj) = (i - sub.i0, j - sub.j0);
    if ci < 0 || cj < 0 || ci >= sub.cols as i32 || cj >= sub.rows as i32 {
        return false;
    }
    let bits = cell.get_or_init(|| rim_bits(sub, surfaces));
    let r = cj as usize * sub.cols as usize + ci as usize;
    bits[r >> 6] & (1 << (r & 63)) != 0
}

/// Distinct surfaces a ray may hold before it counts as a rim anyway.
const TALLY: usize = 16;

/// The rim bits of `sub` (see [`Rims`]).
fn rim_bits(sub: &Subfield, surfaces: &[u32]) -> Vec<u64> {
    let (cols, rows) = (sub.cols as usize, sub.rows as usize);
    // The surface of each T-intersection, read once.
    let surface: Vec<u32> = (0..sub.len())
        .map(|t| {
            surfaces
                .get(sub.primitive(t) as usize)
                .copied()
                .unwrap_or(u32::MAX)
        })
        .collect();
    let starts: Vec<usize> = (0..=cols * rows).map(|r| sub.ray_start(r)).collect();
    let list = |ci: usize, cj: usize| {
        let r = cj * cols + ci;
        &surface[starts[r]..starts[r + 1]]
    };
    let mut bits = vec![0u64; (cols * rows).div_ceil(64)];
    let mut mark = |ci: usize, cj: usize| {
        let r = cj * cols + ci;
        bits[r >> 6] |= 1 << (r & 63);
    };
    // Each pair of neighbours once: east, south-west, south, south-east.
    for cj in 0..rows {
        for ci in 0..cols {
            let own = list(ci, cj);
            let east = (ci + 1 < cols).then(|| (ci + 1, cj));
            let below = |di: isize| {
                let ni = ci.checked_add_signed(di)?;
                (ni < cols && cj + 1 < rows).then_some((ni, cj + 1))
            };
            for (ni, nj) in [east, below(-1), below(0), below(1)].into_iter().flatten() {
                let other = list(ni, nj);
                // (Most neighbours hold the very same list.)
                if other == own {
                    continue;
                }
                if lacks_some_of(own, other) {
                    mark(ci, cj);
                }
                if lacks_some_of(other, own) {
                    mark(ni, nj);
                }
            }
        }
    }
    bits
}

/// Whether ray list `other` holds more T-intersections of some surface
/// than `own` (lists of surfaces; a long list counts as lacking).
fn lacks_some_of(own: &[u32], other: &[u32]) -> bool {
    if other.len() > TALLY || own.len() > TALLY {
        return true;
    }
    let count = |list: &[u32], s: u32| list.iter().filter(|&&x| x == s).count();
    other
        .iter()
        .enumerate()
        // (Each surface once: at its first place in `other`.)
        .filter(|&(i, s)| !other[..i].contains(s))
        .any(|(_, &s)| count(own, s) < count(other, s))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 x 1 subfield whose rays hold `prims` (one list per ray).
    fn row(lists: &[&[u32]]) -> Subfield {
        let mut offsets = vec![0u32];
        let mut prims = Vec::new();
        let mut depths = Vec::new();
        for list in lists {
            for (i, &p) in list.iter().enumerate() {
                prims.push(p);
                depths.push(100 * i as u16);
            }
            offsets.push(prims.len() as u32);
        }
        Subfield::from_parts(
            (0, 0, lists.len() as u32, 1),
            &offsets,
            depths,
            1.0,
            &prims,
            Vec::new(),
        )
    }

    #[test]
    fn rims_lie_beside_where_a_surface_begins_or_gains_a_layer() {
        // Surfaces: primitive 0 and 1 are one surface, 2 another.
        let surfaces = [0, 0, 1];
        let sub = row(&[&[], &[0], &[1], &[1, 2], &[2, 1], &[2, 1]]);
        let rims = Rims::new(1);
        let rim: Vec<bool> = (0..6)
            .map(|i| rims.is_rim(0, &sub, &surfaces, i, 0))
            .collect();
        // Ray 0 is empty beside ray 1's surface; rays 1 and 2 hold one
        // layer of surface 0 (primitives 0 and 1 are one surface), and
        // ray 2 lacks ray 3's surface 1; rays 3-5 hold the same.
        assert_eq!(rim, [true, false, true, false, false, false]);
        assert!(
            !rims.is_rim(0, &sub, &surfaces, 6, 0),
            "outside the rectangle"
        );
    }
}
