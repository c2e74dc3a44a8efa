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

/// The rim bands of ray `(i, j)` of `sub`, its map kept in `cell` (each
/// tile's rims found from `surfaces` on first use); 0 outside the stored
/// rectangle.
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
    let map = cell.get_or_init(|| RimMap::new(sub));
    map.bands(sub, surfaces, ci as usize, cj as usize)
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

/// Stored rays per side of a rim tile: the rims of a tile's rays are found
/// together, when a march first asks for one of them, so a subfield read
/// for a few rays (a mirror's bounce in a field read on first use) finds
/// the rims of a few tiles, not of every ray.
const TILE: usize = 16;

/// Words of a tile's bits.
const TILE_WORDS: usize = TILE * TILE / 64;

/// One subfield's rims, in tiles of `TILE x TILE` stored rays, each found
/// on first use.
#[derive(Debug, Clone, Default)]
pub struct RimMap {
    /// Tiles per row of tiles.
    across: usize,
    tiles: Vec<OnceLock<RimTile>>,
}

/// One tile's rims: a bit per ray (row-major within the tile) and each
/// rim's bands in ray order.
#[derive(Debug, Clone, Default)]
struct RimTile {
    bits: [u64; TILE_WORDS],
    bands: Box<[RimBands]>,
}

impl RimMap {
    /// A map of `sub`'s tiles, none found yet.
    fn new(sub: &Subfield) -> RimMap {
        let across = (sub.cols as usize).div_ceil(TILE);
        let down = (sub.rows as usize).div_ceil(TILE);
        RimMap {
            across,
            tiles: (0..across * down).map(|_| OnceLock::new()).collect(),
        }
    }

    /// The bands of the stored ray in column `ci`, row `cj` of `sub`'s
    /// rectangle (0: no rim), its tile found first if need be.
    #[inline]
    fn bands(&self, sub: &Subfield, surfaces: &[u32], ci: usize, cj: usize) -> RimBands {
        let (ti, tj) = (ci / TILE, cj / TILE);
        let tile = self.tiles[tj * self.across + ti]
            .get_or_init(|| RimTile::of(sub, surfaces, ti * TILE, tj * TILE));
        let r = (cj % TILE) * TILE + ci % TILE;
        let (word, bit) = (tile.bits[r >> 6], 1u64 << (r & 63));
        if word & bit == 0 {
            return 0;
        }
        let before: u32 = tile.bits[..r >> 6].iter().map(|w| w.count_ones()).sum();
        tile.bands[(before + (word & (bit - 1)).count_ones()) as usize]
    }

    /// Bytes the map of a `cols x rows` rectangle holding `len`
    /// T-intersections is expected to take once every tile is found: the
    /// tiles, and a rim per four T-intersections (at most one per ray).
    /// Counted once (a temporary count, not a command of the repository)
    /// over the subfields a default frame reads: 0.035 rims per
    /// T-intersection on paper_a_front and 0.041 on knot_box (n = 300,
    /// m = 16), 0.19 among 1000 small spheres (n = 200, m = 12).
    pub fn expected_bytes(cols: u32, rows: u32, len: u64) -> u64 {
        let tiles = (cols as u64).div_ceil(TILE as u64) * (rows as u64).div_ceil(TILE as u64);
        // (Each tile's bands are one allocation, about 16 bytes of the
        // allocator's besides.)
        let per_tile = std::mem::size_of::<OnceLock<RimTile>>() as u64 + 16;
        let rims = (len / 4).min(cols as u64 * rows as u64);
        tiles * per_tile + rims * std::mem::size_of::<RimBands>() as u64
    }
}

impl RimTile {
    /// The rims of the tile of `sub` whose first ray is `(x0, y0)` (see
    /// [`Rims`]): each ray's lists against its eight neighbours', which
    /// may lie in the tiles around.
    fn of(sub: &Subfield, surfaces: &[u32], x0: usize, y0: usize) -> RimTile {
        let (cols, rows) = (sub.cols as usize, sub.rows as usize);
        let (x1, y1) = ((x0 + TILE).min(cols), (y0 + TILE).min(rows));
        // The tile and a ray around it, their surfaces and bands read once.
        let (nx0, ny0) = (x0.saturating_sub(1), y0.saturating_sub(1));
        let (nx1, ny1) = ((x1 + 1).min(cols), (y1 + 1).min(rows));
        let width = nx1 - nx0;
        let mut starts = vec![0usize];
        let (mut surface, mut band) = (Vec::new(), Vec::new());
        for cj in ny0..ny1 {
            for ci in nx0..nx1 {
                let r = cj * cols + ci;
                for t in sub.ray_start(r)..sub.ray_start(r + 1) {
                    let p = sub.primitive(t) as usize;
                    surface.push(surfaces.get(p).copied().unwrap_or(u32::MAX));
                    band.push((sub.depth_q[t] >> BAND_SHIFT) as u8);
                }
                starts.push(surface.len());
            }
        }
        let list = |ci: usize, cj: usize| {
            let r = (cj - ny0) * width + (ci - nx0);
            let (a, b) = (starts[r], starts[r + 1]);
            (&surface[a..b], &band[a..b])
        };
        let mut tile = RimTile::default();
        let mut bands = Vec::new();
        for cj in y0..y1 {
            for ci in x0..x1 {
                let own = list(ci, cj).0;
                let mut found: RimBands = 0;
                for nj in cj.saturating_sub(1)..(cj + 2).min(rows) {
                    for ni in ci.saturating_sub(1)..(ci + 2).min(cols) {
                        let other = list(ni, nj);
                        // (Most neighbours hold the very same list; the ray
                        // itself is one.)
                        if other.0 != own {
                            found |= lacking_bands(own, other);
                        }
                    }
                }
                if found != 0 {
                    let r = (cj - y0) * TILE + (ci - x0);
                    tile.bits[r >> 6] |= 1 << (r & 63);
                    bands.push(found);
                }
            }
        }
        tile.bands = bands.into_boxed_slice();
        tile
    }
}

/// Distinct surfaces a ray may hold before all its neighbours' depths
/// count as lacking anyway.
const TALLY: usize = 16;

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

    /// The rim bands of every stored ray of `sub`, row-major, each pair of
    /// neighbours compared once (how they were found before tiles): the
    /// reference the tiles are checked against.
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

    /// Rims found tile by tile, whatever tile is asked for first, are the
    /// rims found over the whole subfield at once, at the tiles' borders
    /// too (a rectangle of 41 x 37 rays: tiles cut at 16 and 32 both ways,
    /// the last ones partial).
    #[test]
    fn rims_found_per_tile_are_the_rims_of_the_whole_subfield() {
        let (cols, rows) = (41u32, 37u32);
        let mut seed = 0x9e37_79b9u32;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        let mut offsets = vec![0u32];
        let (mut prims, mut depths) = (Vec::new(), Vec::new());
        for cj in 0..rows {
            for ci in 0..cols {
                // Patches of a few surfaces, so that most neighbours agree.
                let layers = ((ci / 7 + cj / 5) % 4) as usize + (next() % 9 == 0) as usize;
                for l in 0..layers {
                    prims.push((ci / 9 + cj / 11 + l as u32) % 5);
                    depths.push((l as u16) * 9000 + (next() % 4000) as u16);
                }
                offsets.push(prims.len() as u32);
            }
        }
        let sub = Subfield::from_parts((3, 4, cols, rows), &offsets, depths, 1.0, &prims, vec![]);
        let surfaces = [0, 1, 1, 2, 3];
        let dense = dense_bands(&sub, &surfaces);
        assert!(
            dense.iter().filter(|&&b| b != 0).count() > 100,
            "rims to compare"
        );
        let rims = Rims::new(1);
        // From the last ray back, so that tiles are found out of order.
        for r in (0..(cols * rows) as usize).rev() {
            let (ci, cj) = (r % cols as usize, r / cols as usize);
            let got = rims.bands(0, &sub, &surfaces, 3 + ci as i32, 4 + cj as i32);
            assert_eq!(got, dense[r], "ray ({ci}, {cj})");
        }
    }
}
