//! Rims: the stored rays of a subfield beside which a surface begins or
//! ends, and at which depths, where a march must also read the
//! neighbouring rays' samples.

use super::Subfield;
use std::sync::OnceLock;

/// A rim's depths: a bit per band of a subfield's quantised depths.
pub type RimBands = u64;

/// Bands of depth a rim's mask tells apart ([`RimBands`] has a bit each).
const BANDS: u32 = RimBands::BITS;

/// Quantised depth levels per band (the stored levels span `u16`).
const BAND_SHIFT: u32 = 16 - BANDS.trailing_zeros();

/// Per subfield, the rays that are rims and at which depths: a ray is a rim
/// where one of the eight neighbouring rays holds more T-intersections of
/// some surface than this ray does, and its bands are the depths of the
/// neighbours' T-intersections of those surfaces. A ray crossing a surface
/// near its edge or silhouette, in a column whose centre ray passes the
/// surface by, finds the surface only in such a neighbour, at such a
/// depth; away from rims (and at a rim's other depths) every neighbour
/// holds the same surfaces as the ray itself, so a march reads its own
/// column alone. Computed on first use, per subfield (derived from the
/// samples, never stored in a file).
#[derive(Debug, Clone, Default)]
pub struct Rims(Vec<OnceLock<RimMap>>);

impl Rims {
    /// Room for `subfields` subfields, none computed yet.
    pub fn new(subfields: usize) -> Self {
        Rims((0..subfields).map(|_| OnceLock::new()).collect())
    }

    /// The rim bands of stored ray `(i, j)` of subfield `k` (`sub`), found
    /// from `surfaces` (the surface of each primitive) on first use; 0 for
    /// a ray that is no rim or lies outside the stored rectangle.
    #[inline]
    pub fn bands(&self, k: usize, sub: &Subfield, surfaces: &[u32], i: i32, j: i32) -> RimBands {
        match self.0.get(k) {
            Some(cell) => bands_at(cell, sub, surfaces, i, j),
            // (Every stored ray at every depth, where no map is kept.)
            None => match sub.ray(i, j) {
                Some(_) => RimBands::MAX,
                None => 0,
            },
        }
    }
}

/// The rim bands of ray `(i, j)` of `sub`, its map kept in `cell` (found
/// from `surfaces` on first use); 0 outside the stored rectangle.
#[inline]
pub(super) fn bands_at(
    cell: &OnceLock<RimMap>,
    sub: &Subfield,
    surfaces: &[u32],
    i: i32,
    j: i32,
) -> RimBands {
    let (ci, cj) = (i - sub.i0, j - sub.j0);
    if ci < 0 || cj < 0 || ci >= sub.cols as i32 || cj >= sub.rows as i32 {
        return 0;
    }
    let map = cell.get_or_init(|| RimMap::of(sub, surfaces));
    map.bands(cj as usize * sub.cols as usize + ci as usize)
}

/// The bands a march's depths `[lo, hi]` in `sub` overlap (widened by a
/// stored level either side, as [`Subfield::window`] reads them).
#[inline]
pub fn bands_between(sub: &Subfield, lo: f32, hi: f32) -> RimBands {
    let level = |z: f32| (z - sub.depth_min) / sub.depth_step;
    // (Saturating casts: out of range and NaN bounds clamp.)
    let (below, upto) = ((level(lo) - 1.0) as u16, (level(hi) + 1.0) as u16);
    let (a, b) = ((below >> BAND_SHIFT) as u32, (upto >> BAND_SHIFT) as u32);
    if a > b {
        return 0;
    }
    // Bits a..=b.
    (RimBands::MAX >> (BANDS - 1 - (b - a))) << a
}

/// One subfield's rims: a bit per stored ray (row-major, 64 a word), the
/// rims before each word, and each rim's bands in ray order.
#[derive(Debug, Clone, Default)]
pub struct RimMap {
    bits: Vec<u64>,
    before: Vec<u32>,
    bands: Vec<RimBands>,
}

impl RimMap {
    /// The bands of stored ray `r` (0: no rim).
    #[inline]
    fn bands(&self, r: usize) -> RimBands {
        let (word, bit) = (self.bits[r >> 6], 1u64 << (r & 63));
        if word & bit == 0 {
            return 0;
        }
        let rank = self.before[r >> 6] + (word & (bit - 1)).count_ones();
        self.bands[rank as usize]
    }

    /// Bytes a map of `rays` stored rays holding `len` T-intersections is
    /// expected to take: its bits, and a rim per four T-intersections (at
    /// most one per ray). Counted once (a temporary count, not a command of
    /// the repository) over the subfields a default frame reads:
    /// 0.035 rims per T-intersection on paper_a_front and 0.041 on knot_box
    /// (n = 300, m = 16), 0.19 among 1000 small spheres (n = 200, m = 12).
    pub fn expected_bytes(rays: u64, len: u64) -> u64 {
        let rims = (len / 4).min(rays);
        rays.div_ceil(64) * 12 + rims * std::mem::size_of::<RimBands>() as u64
    }

    /// The rims of `sub` (see [`Rims`]).
    fn of(sub: &Subfield, surfaces: &[u32]) -> RimMap {
        let dense = dense_bands(sub, surfaces);
        let mut map = RimMap {
            bits: vec![0; dense.len().div_ceil(64)],
            before: Vec::with_capacity(dense.len().div_ceil(64)),
            bands: Vec::new(),
        };
        for (w, chunk) in dense.chunks(64).enumerate() {
            map.before.push(map.bands.len() as u32);
            for (b, &bands) in chunk.iter().enumerate() {
                if bands != 0 {
                    map.bits[w] |= 1 << b;
                    map.bands.push(bands);
                }
            }
        }
        map.bands.shrink_to_fit();
        map
    }
}

/// Distinct surfaces a ray may hold before all its neighbours' depths
/// count as lacking anyway.
const TALLY: usize = 16;

/// The rim bands of every stored ray of `sub`, row-major.
fn dense_bands(sub: &Subfield, surfaces: &[u32]) -> Vec<RimBands> {
    let (cols, rows) = (sub.cols as usize, sub.rows as usize);
    // The surface and band of each T-intersection, read once.
    let surface: Vec<u32> = (0..sub.len())
        .map(|t| {
            surfaces
                .get(sub.primitive(t) as usize)
                .copied()
                .unwrap_or(u32::MAX)
        })
        .collect();
    let band: Vec<u8> = sub
        .depth_q
        .iter()
        .map(|&q| (q >> BAND_SHIFT) as u8)
        .collect();
    let starts: Vec<usize> = (0..=cols * rows).map(|r| sub.ray_start(r)).collect();
    let list = |r: usize| {
        (
            &surface[starts[r]..starts[r + 1]],
            &band[starts[r]..starts[r + 1]],
        )
    };
    let mut bands = vec![0 as RimBands; cols * rows];
    // Each pair of neighbours once: east, south-west, south, south-east.
    for cj in 0..rows {
        for ci in 0..cols {
            let r = cj * cols + ci;
            let own = list(r);
            let east = (ci + 1 < cols).then(|| (ci + 1, cj));
            let below = |di: isize| {
                let ni = ci.checked_add_signed(di)?;
                (ni < cols && cj + 1 < rows).then_some((ni, cj + 1))
            };
            for (ni, nj) in [east, below(-1), below(0), below(1)].into_iter().flatten() {
                let n = nj * cols + ni;
                let other = list(n);
                // (Most neighbours hold the very same list.)
                if other.0 == own.0 {
                    continue;
                }
                bands[r] |= lacking_bands(own.0, other);
                bands[n] |= lacking_bands(other.0, own);
            }
        }
    }
    bands
}

/// The bands of the T-intersections of ray list `other` (surfaces and
/// bands) of each surface it holds more of than `own` does (every one of
/// them where either list is long).
fn lacking_bands(own: &[u32], (other, other_bands): (&[u32], &[u8])) -> RimBands {
    let bit = |b: u8| 1 << b;
    if other.len() > TALLY || own.len() > TALLY {
        return other_bands.iter().fold(0, |m, &b| m | bit(b));
    }
    let count = |list: &[u32], s: u32| list.iter().filter(|&&x| x == s).count();
    let mut bands = 0;
    for (i, &s) in other.iter().enumerate() {
        // (Each surface once: at its first place in `other`.)
        if other[..i].contains(&s) || count(own, s) >= count(other, s) {
            continue;
        }
        for (&x, &b) in other[i..].iter().zip(&other_bands[i..]) {
            if x == s {
                bands |= bit(b);
            }
        }
    }
    bands
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A subfield of one row whose rays hold `lists` (per ray, primitives
    /// and their quantised depths), in a bounding sphere of radius 1.
    fn row(lists: &[&[(u32, u16)]]) -> Subfield {
        let mut offsets = vec![0u32];
        let (mut prims, mut depths) = (Vec::new(), Vec::new());
        for list in lists {
            for &(p, q) in list.iter() {
                prims.push(p);
                depths.push(q);
            }
            offsets.push(prims.len() as u32);
        }
        let rect = (0, 0, lists.len() as u32, 1);
        Subfield::from_parts(rect, &offsets, depths, 1.0, &prims, Vec::new())
    }

    #[test]
    fn rims_lie_beside_where_a_surface_begins_or_gains_a_layer() {
        // Surfaces: primitive 0 and 1 are one surface, 2 another.
        let surfaces = [0, 0, 1];
        let sub = row(&[
            &[],
            &[(0, 0)],
            &[(1, 100)],
            &[(1, 0), (2, 100)],
            &[(2, 0), (1, 100)],
            &[(2, 0), (1, 100)],
        ]);
        let rims = Rims::new(1);
        let rim: Vec<bool> = (0..6)
            .map(|i| rims.bands(0, &sub, &surfaces, i, 0) != 0)
            .collect();
        // Ray 0 is empty beside ray 1's surface; rays 1 and 2 hold one
        // layer of surface 0 (primitives 0 and 1 are one surface), and
        // ray 2 lacks ray 3's surface 1; rays 3-5 hold the same.
        assert_eq!(rim, [true, false, true, false, false, false]);
        assert_eq!(
            rims.bands(0, &sub, &surfaces, 6, 0),
            0,
            "outside the rectangle"
        );
    }

    #[test]
    fn a_rims_bands_are_the_depths_of_what_its_neighbours_hold_more_of() {
        // Ray 0 and ray 1 both hold surface 0 near the front; only ray 1
        // holds surface 1, deep behind it.
        let (front, deep) = (1000u16, 60000u16);
        let sub = row(&[&[(0, front)], &[(0, front), (1, deep)]]);
        let rims = Rims::new(1);
        let bands = rims.bands(0, &sub, &[0, 1], 0, 0);
        assert_eq!(bands, 1 << (deep >> BAND_SHIFT), "only surface 1's depth");
        assert_eq!(rims.bands(0, &sub, &[0, 1], 1, 0), 0);
        // A march near the front skips the neighbours; one at the depth
        // of surface 1 (or spanning it) reads them.
        let z = |q: u16| sub.dequantise(q);
        assert_eq!(
            bands & bands_between(&sub, z(front) - 0.01, z(front) + 0.01),
            0
        );
        assert_ne!(
            bands & bands_between(&sub, z(deep) - 0.001, z(deep) + 0.001),
            0
        );
        assert_ne!(bands & bands_between(&sub, z(front), z(deep) + 0.5), 0);
        assert_ne!(
            bands & bands_between(&sub, -5.0, 5.0),
            0,
            "clamped to the levels"
        );
    }

    #[test]
    fn bands_between_covers_exactly_the_bands_of_its_levels() {
        let sub = row(&[&[(0, 0)]]);
        let z = |q: u16| sub.dequantise(q);
        let per_band = 1u16 << BAND_SHIFT;
        // Levels 3 * per_band + 5 .. 5 * per_band - 5 lie in bands 3 and 4.
        let m = bands_between(&sub, z(3 * per_band + 5), z(5 * per_band - 5));
        assert_eq!(m, 0b11000);
        assert_eq!(bands_between(&sub, z(0), z(u16::MAX)), RimBands::MAX);
        assert_eq!(bands_between(&sub, 1.0, -1.0), 0, "an empty range");
    }
}
