//! The light field's geometry: parallel subfields, one per direction, each an
//! `n x n` grid of parallel rays holding depth-sorted T-intersections, and the
//! diffuse elements ("the T-intersection nearest the normal").
//!
//! Owns rasterising primitives into the subfields and every look-up that maps
//! a point or a ray to field addresses. Radiance lives in `propagate`.
//!
//! Storage per subfield is CSR: one offset table over the rays of the
//! subfield's bounding rectangle and one array per T-intersection field.

pub mod bvh;
pub mod directions;
pub mod maps;
pub mod primitive;

use crate::field::directions::{Direction, DirectionSet};
use crate::field::primitive::{primitives_of, PrimKind, Primitive};
use crate::scene::{Material, Scene};
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::ops::Range;

mod rims;
pub mod textures;
pub use rims::Rims;

/// Depth tolerance, for cell size `h`, of a look-up of a surface's
/// T-intersection near a point when the ray meets the surface at `cos` to
/// its normal (the surface's depth changes by up to `h tan` across a cell;
/// grazing angles count as 0.05): the one form the transport and the eye
/// share.
#[inline]
pub fn depth_tolerance(h: f32, cos: f32) -> f32 {
    let c = cos.abs().max(0.05);
    h * (1.0 + (1.0 - c * c).sqrt() / c)
}

/// `floor` as an integer without a libm call (the hot look-ups use it),
/// clamped to +-1e9 (far outside any grid), so that a neighbour `i +- 1`
/// never overflows; NaN gives 0.
#[inline]
pub fn floor_i32(x: f32) -> i32 {
    let x = x.clamp(-1.0e9, 1.0e9);
    let i = x as i32;
    i - ((i as f32) > x) as i32
}

/// Direction bit of a T-intersection: light leaving the surface there travels
/// along `+w` ("same"); without it, along `-w` ("opposite").
pub const SAME: u32 = 1 << 31;
/// Marks "no element".
pub const NO_ELEMENT: u32 = u32::MAX;

/// Resolution of a field: `n x n` rays per subfield, `m x m` hemicube vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldParams {
    /// Rays per side of each subfield grid.
    pub n: u32,
    /// Vertices per side of the hemicube's top face.
    pub m: u32,
}

impl FieldParams {
    /// Checks the parameters, saying what is wrong.
    pub fn check(&self) -> Result<(), String> {
        if !(2..=20000).contains(&self.n) {
            return Err(format!("n = {} must lie in 2..=20000", self.n));
        }
        if !(2..=256).contains(&self.m) {
            return Err(format!("m = {} must lie in 2..=256", self.m));
        }
        Ok(())
    }
}

/// The ray grid shared by all subfields: the disk of the bounding sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Centre of the bounding sphere.
    pub center: Vec3,
    /// Radius of the bounding sphere.
    pub radius: f32,
    /// Cells per side.
    pub n: u32,
    /// Cell side `2R / n`.
    pub h: f32,
}

impl Grid {
    /// The grid for `n` cells across the sphere `(center, radius)`.
    pub fn new(center: Vec3, radius: f32, n: u32) -> Self {
        Grid {
            center,
            radius,
            n,
            h: 2.0 * radius / n as f32,
        }
    }

    /// Continuous cell coordinate of plane coordinate `s` (cell `i` spans `[i, i+1)`).
    #[inline]
    pub fn cell_coord(&self, s: f32) -> f32 {
        (s + self.radius) / self.h
    }

    /// Plane coordinate of the centre of cell `i`.
    #[inline]
    pub fn cell_centre(&self, i: i32) -> f32 {
        -self.radius + (i as f32 + 0.5) * self.h
    }

    /// Plane coordinates `(s, t, z)` of point `p` in the frame of `dir`.
    #[inline]
    pub fn to_frame(&self, dir: &Direction, p: Vec3) -> Vec3 {
        let q = p - self.center;
        Vec3::new(q.dot(dir.a), q.dot(dir.b), q.dot(dir.w))
    }

    /// World point of cell `(i, j)` at depth `z` in the frame of `dir`.
    #[inline]
    pub fn point(&self, dir: &Direction, i: i32, j: i32, z: f32) -> Vec3 {
        self.center + dir.a * self.cell_centre(i) + dir.b * self.cell_centre(j) + dir.w * z
    }
}

/// One parallel subfield: the rays of one direction that can meet the scene.
///
/// Held compactly (about 7 bytes per T-intersection plus 1.5 per ray): depths
/// as the 16-bit values the file stores, primitives as indices into a
/// per-subfield palette, ray starts as 8- or 16-bit offsets from a 32-bit base
/// per group of rays. Read it through the accessors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Subfield {
    /// First cell column of the stored rectangle.
    pub i0: i32,
    /// First cell row of the stored rectangle.
    pub j0: i32,
    /// Columns stored.
    pub cols: u32,
    /// Rows stored.
    pub rows: u32,
    /// Where each ray's T-intersections start (CSR over the rectangle).
    starts: RayStarts,
    /// Quantised depth, ascending within a ray: `z = q * depth_step + depth_min`.
    depth_q: Vec<u16>,
    /// Depth of one quantisation step.
    depth_step: f32,
    /// Depth of quantised value 0 (minus the bounding radius).
    depth_min: f32,
    /// Primitive (with [`SAME`]) of each T-intersection.
    prims: PrimColumn,
    /// Global id of the diffuse element each linked T-intersection reads its
    /// irradiance from, in T-intersection order.
    elements: Vec<u32>,
    /// A bit per T-intersection: whether it is linked (only T-intersections
    /// of diffuse surfaces are). Empty when every T-intersection is.
    linked: Vec<u64>,
    /// Linked T-intersections before each 64-bit word of `linked`.
    linked_rank: Vec<u32>,
    /// Depth range `(min, max)` of the T-intersections of each block of
    /// `BLOCK x BLOCK` rays (empty blocks hold `(inf, -inf)`); derived, lets a
    /// marching ray skip cells without touching their T-intersections.
    pub blocks: Vec<(f32, f32)>,
}

/// Side of a depth-range block, in rays.
pub const BLOCK: u32 = 8;

/// Lists up to this long are windowed by [`Subfield::window`] without
/// branching on their depths.
const SHORT_LIST: usize = 8;

/// Largest stored quantised depth.
const DEPTH_LEVELS: f32 = 65535.0;

/// Ray starts of a subfield: a 32-bit base per group of `1 << shift` rays and
/// a small offset from it per ray: one byte when every group of 8 rays holds
/// at most 255 T-intersections (typical), else two bytes with groups of 16
/// rays down to one ray, as the counts need.
#[derive(Debug, Clone, PartialEq)]
enum RayStarts {
    Byte {
        base: Vec<u32>,
        rel: Vec<u8>,
    },
    Short {
        base: Vec<u32>,
        rel: Vec<u16>,
        shift: u32,
    },
}

impl Default for RayStarts {
    fn default() -> Self {
        RayStarts::Byte {
            base: vec![0],
            rel: vec![0],
        }
    }
}

impl RayStarts {
    /// Rays per group in the one-byte form.
    const BYTE_SHIFT: u32 = 3;

    /// From CSR offsets (`rays + 1` ascending values starting at 0).
    fn new(offsets: &[u32]) -> Self {
        let fits = |shift: u32, limit: u32| {
            offsets
                .chunks(1 << shift)
                .all(|g| g[g.len() - 1] - g[0] <= limit)
        };
        let bases =
            |shift: u32| -> Vec<u32> { offsets.iter().step_by(1 << shift).copied().collect() };
        if fits(Self::BYTE_SHIFT, u8::MAX as u32) {
            let base = bases(Self::BYTE_SHIFT);
            let rel = offsets
                .iter()
                .enumerate()
                .map(|(r, &o)| (o - base[r >> Self::BYTE_SHIFT]) as u8)
                .collect();
            return RayStarts::Byte { base, rel };
        }
        let mut shift = 4;
        while shift > 0 && !fits(shift, u16::MAX as u32) {
            shift -= 1;
        }
        let base = bases(shift);
        let rel = offsets
            .iter()
            .enumerate()
            .map(|(r, &o)| (o - base[r >> shift]) as u16)
            .collect();
        RayStarts::Short { base, rel, shift }
    }

    #[inline(always)]
    fn get(&self, r: usize) -> usize {
        match self {
            RayStarts::Byte { base, rel } => base[r >> Self::BYTE_SHIFT] as usize + rel[r] as usize,
            RayStarts::Short { base, rel, shift } => base[r >> shift] as usize + rel[r] as usize,
        }
    }

    /// Checks that the starts cover `rays` rays, ascend from 0 and end at `len`.
    fn check(&self, rays: usize, len: usize) -> Result<(), String> {
        let (groups, starts, shift) = match self {
            RayStarts::Byte { base, rel } => (base.len(), rel.len(), Self::BYTE_SHIFT),
            RayStarts::Short { base, rel, shift } => (base.len(), rel.len(), *shift),
        };
        if shift > 4 || starts != rays + 1 || groups != (rays + 1).div_ceil(1 << shift) {
            return Err("ray starts do not cover the rays".into());
        }
        let mut last = 0;
        for r in 0..=rays {
            let s = self.get(r);
            if s < last {
                return Err(format!("ray starts decrease at ray {r}"));
            }
            last = s;
        }
        if self.get(0) != 0 || last != len {
            return Err("ray starts do not span the T-intersections".into());
        }
        Ok(())
    }

    fn bytes(&self) -> usize {
        match self {
            RayStarts::Byte { base, rel } => base.len() * 4 + rel.len(),
            RayStarts::Short { base, rel, .. } => base.len() * 4 + rel.len() * 2,
        }
    }
}

/// Per-T-intersection indices into a primitive palette, as decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum PrimIndex {
    /// One byte each.
    Byte(Vec<u8>),
    /// Two bytes each.
    Short(Vec<u16>),
    /// Four bytes each.
    Word(Vec<u32>),
}

impl PrimIndex {
    /// The largest index, if any.
    pub fn max(&self) -> Option<u32> {
        match self {
            PrimIndex::Byte(v) => v.iter().max().map(|&i| i as u32),
            PrimIndex::Short(v) => v.iter().max().map(|&i| i as u32),
            PrimIndex::Word(v) => v.iter().max().copied(),
        }
    }
}

/// Per-T-intersection primitive ids: indices into a palette of the distinct
/// values in the subfield, one or two bytes each, or the values themselves
/// when a subfield holds more than 65536 distinct ones.
#[derive(Debug, Clone, PartialEq)]
enum PrimColumn {
    Narrow(Vec<u32>, Vec<u8>),
    Mid(Vec<u32>, Vec<u16>),
    Wide(Vec<u32>),
}

impl Default for PrimColumn {
    fn default() -> Self {
        PrimColumn::Narrow(Vec::new(), Vec::new())
    }
}

impl PrimColumn {
    fn new(values: &[u32]) -> Self {
        // Runs of one primitive are long: hash only where the value changes.
        let mut distinct = std::collections::HashSet::new();
        let mut last = None;
        for &v in values {
            if last != Some(v) {
                distinct.insert(v);
                last = Some(v);
            }
        }
        let mut palette: Vec<u32> = distinct.into_iter().collect();
        palette.sort_unstable();
        if palette.len() > 65536 {
            return PrimColumn::Wide(values.to_vec());
        }
        let mut last = (u32::MAX, 0u32);
        let index = values.iter().map(|&v| {
            if v != last.0 {
                last = (
                    v,
                    palette.binary_search(&v).expect("value is in its palette") as u32,
                );
            }
            last.1
        });
        if palette.len() <= 256 {
            let idx = index.map(|i| i as u8).collect();
            PrimColumn::Narrow(palette, idx)
        } else {
            let idx = index.map(|i| i as u16).collect();
            PrimColumn::Mid(palette, idx)
        }
    }

    /// From a sorted palette of distinct values and an index into it per
    /// T-intersection (indices already checked), as wide as the palette
    /// needs: one byte up to 256 values, two up to 65536, else four.
    fn from_palette(palette: Vec<u32>, index: PrimIndex) -> Self {
        match index {
            PrimIndex::Byte(i) => PrimColumn::Narrow(palette, i),
            PrimIndex::Short(i) => PrimColumn::Mid(palette, i),
            PrimIndex::Word(i) => {
                PrimColumn::Wide(i.iter().map(|&v| palette[v as usize]).collect())
            }
        }
    }

    /// The sorted distinct values and each T-intersection's index into them.
    fn palette(&self) -> (Vec<u32>, Vec<u32>) {
        match self {
            PrimColumn::Narrow(p, i) => (p.clone(), i.iter().map(|&v| v as u32).collect()),
            PrimColumn::Mid(p, i) => (p.clone(), i.iter().map(|&v| v as u32).collect()),
            PrimColumn::Wide(v) => {
                let mut p = v.clone();
                p.sort_unstable();
                p.dedup();
                let idx = v
                    .iter()
                    .map(|x| p.binary_search(x).expect("value is in its palette") as u32)
                    .collect();
                (p, idx)
            }
        }
    }

    /// Checks that the column holds `len` values and every index lies in
    /// an ascending palette.
    fn check(&self, len: usize) -> Result<(), String> {
        fn indexed<I: Copy + Into<usize>>(p: &[u32], i: &[I], len: usize) -> Result<(), String> {
            if i.len() != len {
                return Err("primitive indices do not match the T-intersections".into());
            }
            if p.windows(2).any(|w| w[0] >= w[1]) {
                return Err("primitive palette not in ascending order".into());
            }
            if i.iter().any(|&x| x.into() >= p.len()) {
                return Err("primitive index outside the palette".into());
            }
            Ok(())
        }
        match self {
            PrimColumn::Narrow(p, i) => indexed(p, i, len),
            PrimColumn::Mid(p, i) => indexed(p, i, len),
            PrimColumn::Wide(v) if v.len() != len => {
                Err("primitives do not match the T-intersections".into())
            }
            PrimColumn::Wide(_) => Ok(()),
        }
    }

    #[inline(always)]
    fn get(&self, t: usize) -> u32 {
        match self {
            PrimColumn::Narrow(p, i) => p[i[t] as usize],
            PrimColumn::Mid(p, i) => p[i[t] as usize],
            PrimColumn::Wide(v) => v[t],
        }
    }

    fn bytes(&self) -> usize {
        match self {
            PrimColumn::Narrow(p, i) => p.len() * 4 + i.len(),
            PrimColumn::Mid(p, i) => p.len() * 4 + i.len() * 2,
            PrimColumn::Wide(v) => v.len() * 4,
        }
    }
}

impl Subfield {
    /// A subfield of the rectangle `(i0, j0, cols, rows)` from CSR `offsets`
    /// (`cols * rows + 1` values), quantised depths (see
    /// [`Subfield::quantise_depth`]) for a field of bounding radius `radius`,
    /// primitives (with [`SAME`]) and element links (empty: none yet).
    /// Computes the depth-range blocks.
    pub fn from_parts(
        rect: (i32, i32, u32, u32),
        offsets: &[u32],
        depth_q: Vec<u16>,
        radius: f32,
        prims: &[u32],
        elements: Vec<u32>,
    ) -> Self {
        Subfield::with_prims(
            rect,
            offsets,
            depth_q,
            radius,
            PrimColumn::new(prims),
            elements,
        )
    }

    /// As [`Subfield::from_parts`], with the primitives given as a sorted
    /// palette of distinct values and an index into it per T-intersection
    /// (every index `< palette.len()`, as wide as the palette needs).
    pub fn from_palette(
        rect: (i32, i32, u32, u32),
        offsets: &[u32],
        depth_q: Vec<u16>,
        radius: f32,
        palette: Vec<u32>,
        index: PrimIndex,
        elements: Vec<u32>,
    ) -> Self {
        let prims = PrimColumn::from_palette(palette, index);
        Subfield::with_prims(rect, offsets, depth_q, radius, prims, elements)
    }

    fn with_prims(
        (i0, j0, cols, rows): (i32, i32, u32, u32),
        offsets: &[u32],
        depth_q: Vec<u16>,
        radius: f32,
        prims: PrimColumn,
        elements: Vec<u32>,
    ) -> Self {
        debug_assert_eq!(offsets.len(), (cols * rows) as usize + 1);
        let mut sub = Subfield {
            i0,
            j0,
            cols,
            rows,
            starts: RayStarts::new(offsets),
            depth_q,
            depth_step: 2.0 * radius / DEPTH_LEVELS,
            depth_min: -radius,
            prims,
            elements: Vec::new(),
            linked: Vec::new(),
            linked_rank: Vec::new(),
            blocks: Vec::new(),
        };
        if !elements.is_empty() {
            sub.set_element_links(elements);
        }
        sub.compute_blocks();
        sub
    }

    /// A bit per T-intersection (64 per word): whether `select` holds for its
    /// primitive (with [`SAME`]); `select` is asked once per distinct value.
    pub fn prim_mask(&self, select: impl Fn(u32) -> bool) -> Vec<u64> {
        let mut mask = vec![0u64; self.len().div_ceil(64)];
        let mut set = |t: usize| mask[t >> 6] |= 1 << (t & 63);
        // Palette forms: ask once per palette entry, then mark by index.
        fn mark<I: Copy + Into<usize>>(
            palette: &[u32],
            index: &[I],
            select: impl Fn(u32) -> bool,
            mut set: impl FnMut(usize),
        ) {
            let flags: Vec<bool> = palette.iter().map(|&v| select(v)).collect();
            for (t, &i) in index.iter().enumerate() {
                if flags[i.into()] {
                    set(t);
                }
            }
        }
        match &self.prims {
            PrimColumn::Narrow(p, idx) => mark(p, idx, select, set),
            PrimColumn::Mid(p, idx) => mark(p, idx, select, set),
            PrimColumn::Wide(v) => v
                .iter()
                .enumerate()
                .filter(|(_, &x)| select(x))
                .for_each(|(t, _)| set(t)),
        }
        mask
    }

    /// Checks that the subfield's arrays agree with one another, whatever
    /// they were made from: ray starts ascending from 0 to the
    /// T-intersection count, depths ascending along each ray, every
    /// primitive index inside an ascending palette, element links held
    /// densely (one per T-intersection) or with a mask and ranks that match
    /// the links kept, and one depth-range block per block of rays. Says
    /// what is wrong. (Primitive and element ids are checked against the
    /// field by its reader.)
    pub fn check(&self) -> Result<(), String> {
        let rays = self.cols as usize * self.rows as usize;
        let len = self.len();
        self.starts.check(rays, len)?;
        for r in 0..rays {
            let depths = &self.depth_q[self.ray_start(r)..self.ray_start(r + 1)];
            if depths.windows(2).any(|w| w[0] > w[1]) {
                return Err(format!("depths out of order along ray {r}"));
            }
        }
        self.prims.check(len)?;
        self.check_links()?;
        let blocks = self.cols.div_ceil(BLOCK) as usize * self.rows.div_ceil(BLOCK) as usize;
        if self.blocks.len() != blocks {
            return Err("depth-range blocks do not match the rays".into());
        }
        Ok(())
    }

    /// Checks the element links' storage (see [`Subfield::check`]).
    fn check_links(&self) -> Result<(), String> {
        let len = self.len();
        if self.linked.is_empty() {
            if self.elements.len() != len || !self.linked_rank.is_empty() {
                return Err("element links do not match the T-intersections".into());
            }
            return Ok(());
        }
        if self.linked.len() != len.div_ceil(64) || self.linked_rank.len() != self.linked.len() {
            return Err("element link mask does not match the T-intersections".into());
        }
        if !len.is_multiple_of(64) && self.linked[self.linked.len() - 1] >> (len % 64) != 0 {
            return Err("element link mask marks T-intersections past the last".into());
        }
        let mut count = 0usize;
        for (m, &rank) in self.linked.iter().zip(&self.linked_rank) {
            if rank as usize != count {
                return Err("element link ranks do not count the mask".into());
            }
            count += m.count_ones() as usize;
        }
        if count != self.elements.len() {
            return Err("element link mask does not match the links kept".into());
        }
        Ok(())
    }

    /// The cell `(i, j)` of the ray holding T-intersection `t`, if there is one.
    pub fn ray_of(&self, t: usize) -> Option<(i32, i32)> {
        if t >= self.len() {
            return None;
        }
        // The last ray starting at or before `t` (starts ascend).
        let (mut lo, mut hi) = (0, self.cols as usize * self.rows as usize);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.ray_start(mid) <= t {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let cols = self.cols as usize;
        Some((self.i0 + (lo % cols) as i32, self.j0 + (lo / cols) as i32))
    }

    /// The largest primitive id (bit [`SAME`] cleared) any T-intersection
    /// refers to, if there are any.
    pub fn max_prim_id(&self) -> Option<u32> {
        match &self.prims {
            PrimColumn::Narrow(p, _) | PrimColumn::Mid(p, _) => p.iter().map(|v| v & !SAME).max(),
            PrimColumn::Wide(v) => v.iter().map(|v| v & !SAME).max(),
        }
    }

    /// The primitives as a sorted palette of distinct values and an index
    /// into it per T-intersection.
    pub fn prim_palette(&self) -> (Vec<u32>, Vec<u32>) {
        self.prims.palette()
    }

    /// The 16-bit value depth `z` in `[-radius, radius]` is stored as.
    #[inline]
    pub fn quantise_depth(z: f32, radius: f32) -> u16 {
        (((z + radius) / (2.0 * radius)).clamp(0.0, 1.0) * DEPTH_LEVELS).round() as u16
    }

    /// Depth of T-intersection `t` along `w` from the grid centre.
    #[inline(always)]
    pub fn depth(&self, t: usize) -> f32 {
        self.dequantise(self.depth_q[t])
    }

    /// The depth quantised value `q` stands for.
    #[inline(always)]
    fn dequantise(&self, q: u16) -> f32 {
        q as f32 * self.depth_step + self.depth_min
    }

    /// The stored (quantised) depths.
    pub fn quantised_depths(&self) -> &[u16] {
        &self.depth_q
    }

    /// Primitive of T-intersection `t`, with [`SAME`] set when light leaves along `+w`.
    #[inline(always)]
    pub fn prim(&self, t: usize) -> u32 {
        self.prims.get(t)
    }

    /// Primitive of T-intersection `t` (its [`SAME`] bit cleared).
    #[inline(always)]
    pub fn primitive(&self, t: usize) -> u32 {
        self.prim(t) & !SAME
    }

    /// Whether light leaving the surface at T-intersection `t` travels
    /// along `+w` (its [`SAME`] bit).
    #[inline(always)]
    pub fn along_w(&self, t: usize) -> bool {
        self.prim(t) & SAME != 0
    }

    /// Element T-intersection `t` reads its irradiance from ([`NO_ELEMENT`] if none).
    #[inline(always)]
    pub fn element(&self, t: usize) -> u32 {
        if self.linked.is_empty() {
            return self.elements[t];
        }
        let (word, bit) = (t >> 6, t & 63);
        let m = self.linked[word];
        if (m >> bit) & 1 == 0 {
            NO_ELEMENT
        } else {
            self.elements
                [(self.linked_rank[word] + (m & ((1u64 << bit) - 1)).count_ones()) as usize]
        }
    }

    /// The stored element links in order: every T-intersection's (with
    /// [`NO_ELEMENT`]) when held densely, else the linked ones only.
    pub fn linked_elements(&self) -> &[u32] {
        &self.elements
    }

    /// Sets the element links, one per T-intersection ([`NO_ELEMENT`] for
    /// none); where many are unlinked only the linked ones are kept.
    pub fn set_element_links(&mut self, mut links: Vec<u32>) {
        assert_eq!(
            links.len(),
            self.len(),
            "one element link per T-intersection"
        );
        // Dense (one link per T-intersection, NO_ELEMENT included) while the
        // unlinked ones cost no more than the bit mask and ranks would (3/16
        // of a byte per T-intersection): one load per look-up instead of three.
        let unlinked = links.iter().filter(|&&e| e == NO_ELEMENT).count();
        if unlinked * 4 * 16 <= links.len() * 3 {
            self.elements = links;
            self.linked = Vec::new();
            self.linked_rank = Vec::new();
            return;
        }
        // Compact the linked ones in place and note which they are.
        let mut linked = vec![0u64; links.len().div_ceil(64)];
        let mut kept = 0;
        for t in 0..links.len() {
            let e = links[t];
            if e != NO_ELEMENT {
                linked[t >> 6] |= 1 << (t & 63);
                links[kept] = e;
                kept += 1;
            }
        }
        links.truncate(kept);
        links.shrink_to_fit();
        let mut rank = Vec::with_capacity(linked.len());
        let mut count = 0u32;
        for m in &linked {
            rank.push(count);
            count += m.count_ones();
        }
        self.elements = links;
        self.linked = linked;
        self.linked_rank = rank;
    }

    /// Index of the first T-intersection of stored ray `r` (row-major over the
    /// rectangle; `r = cols * rows` gives the total).
    #[inline(always)]
    pub fn ray_start(&self, r: usize) -> usize {
        self.starts.get(r)
    }

    /// Bytes this subfield's arrays occupy in memory, by part: ray starts,
    /// depths, primitives, element links, depth-range blocks.
    pub fn byte_parts(&self) -> [usize; 5] {
        [
            self.starts.bytes(),
            self.depth_q.len() * 2,
            self.prims.bytes(),
            self.elements.len() * 4 + self.linked.len() * 8 + self.linked_rank.len() * 4,
            self.blocks.len() * 8,
        ]
    }

    /// Number of T-intersections.
    pub fn len(&self) -> usize {
        self.depth_q.len()
    }

    /// Computes [`Subfield::blocks`] from the depths (a block's range also
    /// covers the rays bordering it).
    pub fn compute_blocks(&mut self) {
        let bc = self.cols.div_ceil(BLOCK);
        let br = self.rows.div_ceil(BLOCK);
        let mut blocks = vec![(f32::INFINITY, f32::NEG_INFINITY); (bc * br) as usize];
        let mut start = 0;
        for cj in 0..self.rows {
            for ci in 0..self.cols {
                let r = (cj * self.cols + ci) as usize;
                let end = self.ray_start(r + 1);
                if end > start {
                    let (lo, hi) = (self.depth(start), self.depth(end - 1));
                    // Into its own block and any block a neighbouring ray
                    // lies in: a march reading a rim's neighbours
                    // (`Rims`) skips no block that holds them.
                    let span = |c: u32, last: u32| {
                        (c.saturating_sub(1) / BLOCK)..=((c + 1).min(last) / BLOCK)
                    };
                    for bj in span(cj, self.rows - 1) {
                        for bi in span(ci, self.cols - 1) {
                            let b = &mut blocks[(bj * bc + bi) as usize];
                            b.0 = b.0.min(lo);
                            b.1 = b.1.max(hi);
                        }
                    }
                }
                start = end;
            }
        }
        self.blocks = blocks;
    }

    /// The depth range of the block holding cell `(i, j)` (`None` outside the rectangle).
    #[inline]
    pub fn block_range(&self, i: i32, j: i32) -> Option<(f32, f32)> {
        let (ci, cj) = (i - self.i0, j - self.j0);
        if ci < 0 || cj < 0 || ci >= self.cols as i32 || cj >= self.rows as i32 {
            return None;
        }
        let bc = self.cols.div_ceil(BLOCK);
        Some(self.blocks[((cj as u32 / BLOCK) * bc + ci as u32 / BLOCK) as usize])
    }

    /// Whether the subfield holds no T-intersections.
    pub fn is_empty(&self) -> bool {
        self.depth_q.is_empty()
    }

    /// Index range of the T-intersections of cell `(i, j)`, if stored.
    #[inline(always)]
    pub fn ray(&self, i: i32, j: i32) -> Option<Range<usize>> {
        let (ci, cj) = (i - self.i0, j - self.j0);
        if ci < 0 || cj < 0 || ci >= self.cols as i32 || cj >= self.rows as i32 {
            return None;
        }
        let r = (cj as u32 * self.cols + ci as u32) as usize;
        Some(self.ray_start(r)..self.ray_start(r + 1))
    }

    /// The T-intersections of `range` (one ray) whose depths may lie in
    /// `[lo, hi]`: all of them, and a few either side (callers test depths
    /// themselves).
    #[inline]
    pub fn window(&self, range: Range<usize>, lo: f32, hi: f32) -> Range<usize> {
        // The bounds in stored levels, widened by a level for rounding
        // (saturating casts: out of range and NaN bounds clamp).
        let level = |z: f32| (z - self.depth_min) / self.depth_step;
        let (below, upto) = ((level(lo) - 1.0) as u16, (level(hi) + 1.0) as u16);
        let len = range.len();
        // A short list (most are) is counted without branching on its
        // depths, whose order of windows a march cannot predict: eight
        // levels read at once, those beyond the list masked off.
        if len <= SHORT_LIST {
            if let Some(levels) = self.depth_q.get(range.start..range.start + SHORT_LIST) {
                let (mut a, mut b) = (0, 0);
                for (i, &q) in levels.iter().enumerate() {
                    let inside = i < len;
                    a += (inside & (q < below)) as usize;
                    b += (inside & (q <= upto)) as usize;
                }
                return range.start + a..range.start + b.max(a);
            }
        }
        let depths = &self.depth_q[range.clone()];
        let (a, b) = (
            depths.partition_point(|&q| q < below),
            depths.partition_point(|&q| q <= upto),
        );
        range.start + a..range.start + b.max(a)
    }

    /// The first T-intersection of `range` (one ray) deeper than `z`.
    #[inline]
    pub fn first_deeper(&self, range: Range<usize>, z: f32) -> Option<usize> {
        let depths = &self.depth_q[range.clone()];
        // An eye outside everything the ray meets (the usual view) needs
        // one read, however many surfaces lie behind.
        if depths.first().is_some_and(|&q| self.dequantise(q) > z) {
            return Some(range.start);
        }
        let i = depths.partition_point(|&q| self.dequantise(q) <= z);
        (i < depths.len()).then_some(range.start + i)
    }

    /// The last T-intersection of `range` (one ray) shallower than `z`.
    #[inline]
    pub fn last_shallower(&self, range: Range<usize>, z: f32) -> Option<usize> {
        let depths = &self.depth_q[range.clone()];
        if depths.last().is_some_and(|&q| self.dequantise(q) < z) {
            return Some(range.end - 1);
        }
        let i = depths.partition_point(|&q| self.dequantise(q) < z);
        (i > 0).then(|| range.start + i - 1)
    }

    /// Iterates `(i, j, range)` over all stored rays.
    pub fn rays(&self) -> impl Iterator<Item = (i32, i32, Range<usize>)> + '_ {
        (0..self.rows).flat_map(move |cj| {
            (0..self.cols).map(move |ci| {
                let r = (cj * self.cols + ci) as usize;
                (
                    self.i0 + ci as i32,
                    self.j0 + cj as i32,
                    self.ray_start(r)..self.ray_start(r + 1),
                )
            })
        })
    }

    /// The segment partner of T-intersection `t` within ray `range`: the next
    /// one if light leaves along `+w`, the previous one otherwise. `None` if
    /// the light leaves the scene.
    #[inline]
    pub fn partner(&self, t: usize, range: &Range<usize>) -> Option<usize> {
        if self.along_w(t) {
            (t + 1 < range.end).then_some(t + 1)
        } else {
            (t > range.start).then(|| t - 1)
        }
    }
}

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

/// The field's geometry: directions, grid, primitives, subfields and elements.
#[derive(Debug, Clone)]
pub struct FieldGeometry {
    /// Resolution.
    pub params: FieldParams,
    /// The ray grid.
    pub grid: Grid,
    /// The hemicube directions.
    pub directions: DirectionSet,
    /// Primitives, indexed by the ids stored in T-intersections.
    pub primitives: Vec<Primitive>,
    /// Materials, indexed by object id.
    pub materials: Vec<Material>,
    /// One subfield per direction.
    pub subfields: Vec<Subfield>,
    /// The diffuse elements.
    pub elements: Elements,
    /// Per primitive, its surface: object and side (`object << 1 | flipped`).
    /// T-intersections of one surface are interchangeable for look-ups.
    pub surfaces: Vec<u32>,
    /// Which stored rays lie beside a surface's edge (derived on first use).
    pub rims: Rims,
    /// Per primitive, the plane of a planar primitive: front normal and
    /// `n . p` (all zero for spheres).
    pub planes: Vec<glam::Vec4>,
    /// Per primitive, the direction its elements lie in if it is planar
    /// (`u32::MAX` for spheres, whose normal varies).
    pub element_directions: Vec<u32>,
    /// Per primitive, a sphere's centre and radius, the radius negative
    /// where its front faces inwards (all zero for other primitives): what
    /// rendering reads of a sphere, 16 bytes apart.
    pub spheres: Vec<glam::Vec4>,
    /// Per primitive, the triangles of its mesh across its edges (see
    /// [`crate::field::primitive::neighbours_of`]) and its corners: what lets the
    /// eye walk a dense mesh from a triangle the field sampled to the one a
    /// ray crosses.
    pub mesh: Vec<crate::field::primitive::MeshTriangle>,
    /// Per primitive, the other side of its surface (see
    /// [`crate::field::primitive::twins_of`]): where light refracted through glass
    /// arrives from.
    pub twins: Vec<u32>,
    /// The primitives that emit light, in id order.
    pub emitters: Vec<u32>,
    /// The textures, the uvs of textured primitives and the elements'
    /// albedos (see [`textures`]).
    pub textures: textures::FieldTextures,
    /// The lights that are no surface (point, spot, directional, the
    /// environment).
    pub lights: crate::scene::lights::Lights,
}

impl FieldGeometry {
    /// The subfield holding the elements of primitive `prim` around `p`.
    #[inline]
    pub fn element_direction(&self, prim: u32, p: Vec3) -> usize {
        match self.element_directions[prim as usize] {
            u32::MAX => self.directions.nearest(self.normal_at(prim, p)).index as usize,
            k => k as usize,
        }
    }

    /// Front normal of primitive `prim` at `p` (cached for planar primitives).
    #[inline]
    pub fn normal_at(&self, prim: u32, p: Vec3) -> Vec3 {
        let n = self.planes[prim as usize].truncate();
        if n != Vec3::ZERO {
            n
        } else {
            self.primitives[prim as usize].geometric_normal(p)
        }
    }
}

/// The element direction of each planar primitive (`u32::MAX` for spheres).
pub fn element_directions_of(primitives: &[Primitive], dirs: &DirectionSet) -> Vec<u32> {
    primitives
        .iter()
        .map(|p| match p.kind {
            PrimKind::Sphere { .. } => u32::MAX,
            _ => dirs.nearest(p.geometric_normal(Vec3::ZERO)).index,
        })
        .collect()
}

/// The planes of planar primitives (zero for spheres).
pub fn planes_of(primitives: &[Primitive]) -> Vec<glam::Vec4> {
    primitives
        .iter()
        .map(|p| match p.kind {
            PrimKind::Sphere { .. } => glam::Vec4::ZERO,
            PrimKind::Quad { origin, .. }
            | PrimKind::Triangle {
                corners: [origin, _, _],
                ..
            } => {
                let n = p.geometric_normal(origin);
                n.extend(n.dot(origin))
            }
        })
        .collect()
}

/// The spheres among primitives (see [`FieldGeometry::spheres`]).
pub fn spheres_of(primitives: &[Primitive]) -> Vec<glam::Vec4> {
    primitives
        .iter()
        .map(|p| match p.kind {
            PrimKind::Sphere { center, radius } => {
                center.extend(if p.flipped { -radius } else { radius })
            }
            _ => glam::Vec4::ZERO,
        })
        .collect()
}

/// The surface id of each primitive (see [`FieldGeometry::surfaces`]).
pub fn surfaces_of(primitives: &[Primitive]) -> Vec<u32> {
    primitives.iter().map(surface_of).collect()
}

#[inline]
fn surface_of(p: &Primitive) -> u32 {
    (p.object << 1) | p.flipped as u32
}

/// A surface point found in the field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// Distance along the query ray.
    pub t: f32,
    /// World position.
    pub point: Vec3,
    /// Primitive id.
    pub prim: u32,
}

/// A rough upper estimate of the bytes a build of `scene` at `params` needs,
/// from the surface area (a surface of area `A` meets `A |cos| / h^2` rays per
/// subfield, `|cos|` averaging 1/2).
pub fn estimate_tints(scene: &Scene, params: FieldParams) -> u64 {
    let (_, radius) = scene.bounding_sphere();
    let h = 2.0 * radius as f64 / params.n as f64;
    let area: f64 = scene
        .objects
        .iter()
        .map(|o| o.shape.area() as f64 * if o.two_sided { 2.0 } else { 1.0 })
        .sum();
    let directions = DirectionSet::hemicube(params.m).len() as f64;
    // A primitive covers the cells its projection touches, not only its
    // area: on all six shared scenes at n = 40 to 300 the rasterised count
    // is 2.8-3.0% above the area's.
    const EDGE_CELLS: f64 = 1.03;
    (EDGE_CELLS * directions * area / (2.0 * h * h)).ceil() as u64
}

/// Bytes per T-intersection while the geometry is built: depth, primitive,
/// ray starts, and while elements are linked two transient 32-bit arrays
/// (which elements a T-intersection is, and its link).
pub const BUILD_BYTES_PER_TINT: u64 = 14;
/// Bytes per T-intersection of the finished geometry (depth 2, primitive 1,
/// element link 4, ray starts and blocks about 1.2), rounded up.
pub const FIELD_BYTES_PER_TINT: u64 = 10;

impl FieldGeometry {
    /// Rasterises every primitive of `scene` into the subfields of a field of
    /// resolution `params`, then finds the diffuse elements and links every
    /// T-intersection to its element. `progress` is called once per subfield
    /// rasterised and once per subfield linked.
    pub fn build(scene: &Scene, params: FieldParams, progress: &(dyn Fn(u64) + Sync)) -> Self {
        let (center, radius) = scene.bounding_sphere();
        let grid = Grid::new(center, radius, params.n);
        let directions = DirectionSet::hemicube(params.m);
        let primitives = primitives_of(scene);
        let bounds = scene.bounds();
        let subfields: Vec<Subfield> = directions
            .directions()
            .par_iter()
            .map(|dir| {
                // Depths as the file stores them: a field read back is the field built.
                let sub = rasterise_subfield(&grid, dir, &primitives, bounds);
                progress(1);
                sub
            })
            .collect();
        let materials = crate::field::primitive::materials_of(scene);
        let mut geometry = FieldGeometry {
            params,
            grid,
            element_directions: element_directions_of(&primitives, &directions),
            directions,
            surfaces: surfaces_of(&primitives),
            rims: Rims::new(subfields.len()),
            planes: planes_of(&primitives),
            spheres: spheres_of(&primitives),
            mesh: crate::field::primitive::mesh_triangles_of(&primitives),
            twins: crate::field::primitive::twins_of(&primitives),
            emitters: crate::field::primitive::emitters_of(&primitives, &materials),
            primitives,
            materials,
            subfields,
            elements: Elements::default(),
            textures: Default::default(),
            lights: scene.lights.clone(),
        };
        geometry.link_elements(progress);
        let textures = textures::FieldTextures::of_scene(scene, &geometry.primitives);
        geometry.attach_textures(textures);
        geometry
    }

    /// Whether stored ray `(i, j)` of subfield `k` lies beside a surface's
    /// edge (see [`Rims`]).
    #[inline]
    pub fn is_rim(&self, k: usize, i: i32, j: i32) -> bool {
        self.rims
            .is_rim(k, &self.subfields[k], &self.surfaces, i, j)
    }

    /// Total number of T-intersections.
    pub fn tint_count(&self) -> u64 {
        self.subfields.iter().map(|s| s.len() as u64).sum()
    }

    /// Total number of stored rays.
    pub fn ray_count(&self) -> u64 {
        self.subfields
            .iter()
            .map(|s| (s.cols * s.rows) as u64)
            .sum()
    }

    /// The world point of T-intersection `t` of ray `(i, j)` in subfield `k`.
    #[inline]
    pub fn tint_point(&self, k: usize, i: i32, j: i32, t: usize) -> Vec3 {
        self.grid
            .point(self.directions.get(k), i, j, self.subfields[k].depth(t))
    }

    /// The direction light leaving T-intersection `t` of subfield `k` travels
    /// along: `+w` when its direction bit says "same", else `-w`.
    #[inline]
    pub fn leaving(&self, k: usize, t: usize) -> Vec3 {
        let w = self.directions.get(k).w;
        if self.subfields[k].along_w(t) {
            w
        } else {
            -w
        }
    }

    /// World point and shading normal of T-intersection `t` of ray `(i, j)` in subfield `k`.
    #[inline]
    pub fn surface_at(&self, k: usize, i: i32, j: i32, t: usize) -> (Vec3, Vec3) {
        let x = self.tint_point(k, i, j, t);
        let prim = &self.primitives[self.subfields[k].primitive(t) as usize];
        (x, prim.shading_normal(x))
    }

    /// The material of primitive `prim` (bit [`SAME`] ignored).
    #[inline]
    pub fn material_of(&self, prim: u32) -> &Material {
        &self.materials[self.primitives[(prim & !SAME) as usize].object as usize]
    }

    /// Finds the elements (pass 1) and links every T-intersection to the
    /// element nearest its point on the same surface side (pass 2).
    fn link_elements(&mut self, progress: &(dyn Fn(u64) + Sync)) {
        let grid = self.grid;
        let dirs = &self.directions;
        let prims = &self.primitives;
        // Planar primitives have one normal, so one element direction.
        let plane_direction = &self.element_directions;
        // Only diffuse surfaces receive irradiance: only they get elements.
        let diffuse: Vec<bool> = prims
            .iter()
            .map(|p| self.materials[p.object as usize].kd != Vec3::ZERO)
            .collect();
        let diffuse = &diffuse;
        // Pass 1: which T-intersections are elements (normal rounds to their own direction).
        let own: Vec<Vec<(u32, Vec3, Vec3)>> = self
            .subfields
            .par_iter()
            .enumerate()
            .map(|(k, sub)| {
                let dir = dirs.get(k);
                let mut list = Vec::new();
                for (i, j, range) in sub.rays() {
                    for t in range {
                        let id = sub.primitive(t) as usize;
                        if !diffuse[id] {
                            continue;
                        }
                        let prim = &prims[id];
                        let p = grid.point(dir, i, j, sub.depth(t));
                        let kn = match plane_direction[id] {
                            u32::MAX => dirs.nearest(prim.geometric_normal(p)).index,
                            kn => kn,
                        };
                        if kn as usize == k {
                            list.push((t as u32, p, prim.shading_normal(p)));
                        }
                    }
                }
                list
            })
            .collect();
        let mut elements = Elements::default();
        let mut own_ids: Vec<Vec<u32>> = self
            .subfields
            .iter()
            .map(|s| vec![NO_ELEMENT; s.len()])
            .collect();
        for (k, list) in own.into_iter().enumerate() {
            for (t, p, n) in list {
                own_ids[k][t as usize] = elements.len() as u32;
                elements.subfield.push(k as u32);
                elements.tint.push(t);
                elements.position.push(p);
                elements.normal.push(n);
                elements.prim.push(self.subfields[k].primitive(t as usize));
            }
        }
        // A planar primitive's elements all lie in one subfield, one per cell:
        // a table by cell finds most links without searching the rays.
        let tables = planar_element_tables(&grid, dirs, plane_direction, &elements, prims.len());
        let (tables, positions, h2) = (&tables, &elements.position, grid.h * grid.h);
        // Pass 2: every T-intersection finds its element.
        let subfields = &self.subfields;
        let links: Vec<Vec<u32>> = subfields
            .par_iter()
            .enumerate()
            .map(|(k, sub)| {
                let dir = dirs.get(k);
                let mut link = vec![NO_ELEMENT; sub.len()];
                for (i, j, range) in sub.rays() {
                    for t in range {
                        if own_ids[k][t] != NO_ELEMENT {
                            link[t] = own_ids[k][t];
                            continue;
                        }
                        let id = sub.primitive(t);
                        if !diffuse[id as usize] {
                            continue;
                        }
                        let p = grid.point(dir, i, j, sub.depth(t));
                        if let Some(table) = &tables[id as usize] {
                            let kn = plane_direction[id as usize] as usize;
                            let f = grid.to_frame(dirs.get(kn), p);
                            let e = table.get(
                                floor_i32(grid.cell_coord(f.x)),
                                floor_i32(grid.cell_coord(f.y)),
                            );
                            // The search's first answer when the nearest ray holds
                            // this primitive's element within a cell.
                            if e != NO_ELEMENT && (positions[e as usize] - p).length_squared() <= h2
                            {
                                link[t] = e;
                                continue;
                            }
                        }
                        link[t] = find_element(&grid, dirs, prims, subfields, &own_ids, id, p);
                    }
                }
                progress(1);
                link
            })
            .collect();
        for (sub, link) in self.subfields.iter_mut().zip(links) {
            sub.set_element_links(link);
        }
        self.elements = elements;
    }

    /// The T-intersection of primitive-side `prim` nearest to point `p` on ray
    /// `(i, j)` of subfield `k`, with a depth tolerance.
    #[inline]
    pub fn tint_near(
        &self,
        k: usize,
        i: i32,
        j: i32,
        p: Vec3,
        prim: u32,
        tolerance: f32,
    ) -> Option<usize> {
        let sub = &self.subfields[k];
        let range = sub.ray(i, j)?;
        let z = (p - self.grid.center).dot(self.directions.get(k).w);
        self.tint_at_depth(sub, range, z, prim, tolerance)
    }

    /// The T-intersection of primitive-side `prim`'s surface in `range` (one
    /// ray of `sub`) nearest to depth `z`, within `tolerance`.
    #[inline(always)]
    pub fn tint_at_depth(
        &self,
        sub: &Subfield,
        range: Range<usize>,
        z: f32,
        prim: u32,
        tolerance: f32,
    ) -> Option<usize> {
        let surface = self.surfaces[(prim & !SAME) as usize];
        let mut best = None;
        let mut best_dz = tolerance;
        // Depths are sorted: only the window [z - tolerance, z + tolerance]
        // is visited, so deep rays (many objects) cost no more.
        // Depth is tested before the surface, which costs a look-up; the
        // later one wins a tie.
        for t in sub.window(range, z - tolerance, z + tolerance) {
            let dz = (sub.depth(t) - z).abs();
            if dz <= best_dz && self.surfaces[sub.primitive(t) as usize] == surface {
                best_dz = dz;
                best = Some(t);
            }
        }
        best
    }

    /// The nearest cell `(i, j)` to point `p` in subfield `k`.
    #[inline]
    pub fn nearest_cell(&self, k: usize, p: Vec3) -> (i32, i32) {
        let f = self.grid.to_frame(self.directions.get(k), p);
        (
            floor_i32(self.grid.cell_coord(f.x)),
            floor_i32(self.grid.cell_coord(f.y)),
        )
    }

    /// Bilinear footprint of point `p` in subfield `k`: the four cells around
    /// it and their weights.
    #[inline]
    pub fn bilinear_cells(&self, k: usize, p: Vec3) -> [(i32, i32, f32); 4] {
        let f = self.grid.to_frame(self.directions.get(k), p);
        let u = Vec2::new(
            self.grid.cell_coord(f.x) - 0.5,
            self.grid.cell_coord(f.y) - 0.5,
        );
        bilinear_footprint(u)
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
struct ElementTable {
    i0: i32,
    j0: i32,
    cols: i32,
    rows: i32,
    ids: Vec<u32>,
}

impl ElementTable {
    /// The element at cell `(i, j)`, or [`NO_ELEMENT`].
    #[inline]
    fn get(&self, i: i32, j: i32) -> u32 {
        let (ci, cj) = (i - self.i0, j - self.j0);
        if ci < 0 || cj < 0 || ci >= self.cols || cj >= self.rows {
            return NO_ELEMENT;
        }
        self.ids[(cj * self.cols + ci) as usize]
    }
}

/// Per primitive, the table of its elements by cell if it is planar (its
/// element direction is `plane_direction[prim]`, not `u32::MAX`).
fn planar_element_tables(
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
/// its neighbouring directions) for the closest element of the same object side.
fn find_element(
    grid: &Grid,
    dirs: &DirectionSet,
    prims: &[Primitive],
    subfields: &[Subfield],
    own_ids: &[Vec<u32>],
    prim_id: u32,
    p: Vec3,
) -> u32 {
    let prim = &prims[prim_id as usize];
    let n = prim.geometric_normal(p);
    let limit = 3.0 * grid.h;
    let search = |k: usize| -> u32 {
        let dir = dirs.get(k);
        let sub = &subfields[k];
        let f = grid.to_frame(dir, p);
        let (ci, cj) = (
            floor_i32(grid.cell_coord(f.x)),
            floor_i32(grid.cell_coord(f.y)),
        );
        let mut best = (NO_ELEMENT, limit * limit);
        let consider = |ci: i32, cj: i32, best: &mut (u32, f32)| {
            let Some(range) = sub.ray(ci, cj) else { return };
            for t in range {
                let id = own_ids[k][t];
                if id != NO_ELEMENT
                    && surface_of(&prims[sub.primitive(t) as usize]) == surface_of(prim)
                {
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
    };
    let nearest = dirs.nearest(n).index;
    let found = search(nearest as usize);
    if found != NO_ELEMENT {
        return found;
    }
    for (o, _) in dirs.neighbours(n) {
        if o.index != nearest {
            let found = search(o.index as usize);
            if found != NO_ELEMENT {
                return found;
            }
        }
    }
    NO_ELEMENT
}

/// Maps an f32 to a u32 whose unsigned order is the float order.
#[inline]
fn ordered_bits(z: f32) -> u32 {
    let b = z.to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// Rasterises all primitives into the subfield of direction `dir`.
pub fn rasterise_subfield(
    grid: &Grid,
    dir: &Direction,
    prims: &[Primitive],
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
    for (id, prim) in prims.iter().enumerate() {
        raster.primitive(dir, id as u32, prim);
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
fn unordered(b: u32) -> f32 {
    f32::from_bits(if b & 0x8000_0000 != 0 {
        b & 0x7fff_ffff
    } else {
        !b
    })
}

struct Raster<'a> {
    grid: &'a Grid,
    i0: i32,
    j0: i32,
    i1: i32,
    j1: i32,
    cols: u32,
    /// `(cell << 32 | ordered depth, prim | SAME)`; sorting puts "opposite"
    /// before "same" at equal depth (two-sided surfaces).
    entries: Vec<(u64, u32)>,
}

impl Raster<'_> {
    #[inline]
    fn push(&mut self, i: i32, j: i32, z: f32, prim: u32) {
        let cell = ((j - self.j0) as u32 * self.cols + (i - self.i0) as u32) as u64;
        self.entries
            .push((cell << 32 | ordered_bits(z) as u64, prim));
    }

    /// Cell range `[a, b]` whose centres lie in `[lo, hi]`, clipped to the rectangle.
    fn span(&self, lo: f32, hi: f32, first: i32, last: i32) -> (i32, i32) {
        let a = (self.grid.cell_coord(lo) - 0.5).ceil() as i32;
        let b = (self.grid.cell_coord(hi) - 0.5).floor() as i32;
        (a.max(first), b.min(last))
    }

    fn primitive(&mut self, dir: &Direction, id: u32, prim: &Primitive) {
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
                let n = prim.geometric_normal(origin);
                let bit = if n.dot(dir.w) > 0.0 { SAME } else { 0 };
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
                let n = prim.geometric_normal(corners[0]);
                let bit = if n.dot(dir.w) > 0.0 { SAME } else { 0 };
                self.triangle(id | bit, corners.map(|q| self.grid.to_frame(dir, q)));
            }
        }
    }

    /// Edge-function rasterisation with a consistent tie rule: edge functions
    /// are evaluated in a canonical vertex order so a shared edge gives exactly
    /// opposite values in its two triangles, and a centre exactly on an edge
    /// belongs to the triangle for which the edge is "top-left".
    fn triangle(&mut self, prim: u32, v: [Vec3; 3]) {
        let mut v = v;
        let area = cross2(v[1] - v[0], v[2] - v[0]);
        if area == 0.0 || !area.is_finite() {
            return; // edge-on: no ray of this subfield crosses it
        }
        if area < 0.0 {
            v.swap(1, 2);
        }
        let area = area.abs();
        let lo = v[0].min(v[1]).min(v[2]);
        let hi = v[0].max(v[1]).max(v[2]);
        let (ia, ib) = self.span(lo.x, hi.x, self.i0, self.i1);
        let (ja, jb) = self.span(lo.y, hi.y, self.j0, self.j1);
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
fn cross2(a: Vec3, b: Vec3) -> f32 {
    a.x * b.y - a.y * b.x
}

/// `cross(b - a, p - a)` evaluated in a canonical vertex order, so that the
/// edge `(b, a)` gives exactly the negated value.
#[inline]
fn edge_function(a: Vec3, b: Vec3, s: f32, t: f32) -> f32 {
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
    use super::*;
    use crate::scene::{Mesh, Object, Shape};

    fn object(shape: Shape) -> Object {
        Object {
            name: "o".into(),
            shape,
            material: Material::default(),
            two_sided: false,
        }
    }

    fn test_scene() -> Scene {
        let mut mesh = Mesh {
            positions: vec![
                Vec3::new(-0.5, -0.5, 0.2),
                Vec3::new(0.6, -0.4, -0.3),
                Vec3::new(0.1, 0.7, 0.4),
                Vec3::new(-0.6, 0.5, -0.5),
            ],
            normals: None,
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        };
        mesh.compute_smooth_normals();
        Scene::new(
            vec![
                object(Shape::Sphere {
                    center: Vec3::new(0.3, 0.2, -0.1),
                    radius: 0.35,
                }),
                object(Shape::Rectangle {
                    origin: Vec3::new(-1.0, -1.0, -1.0),
                    edge_u: Vec3::X * 2.0,
                    edge_v: Vec3::Y * 2.0,
                }),
                object(Shape::Mesh(mesh)),
            ],
            vec![],
        )
        .unwrap()
    }

    /// A window holds every T-intersection of its depth range, and the
    /// depth searches agree with a scan of the list, on every ray.
    #[test]
    fn windows_and_depth_searches_agree_with_a_scan() {
        let scene = test_scene();
        let geo = FieldGeometry::build(&scene, FieldParams { n: 40, m: 4 }, &|_| {});
        let radius = geo.grid.radius;
        let mut state = 7u32;
        let mut next = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * 1.2 * radius
        };
        let mut lists = 0;
        for sub in &geo.subfields {
            for (_, _, range) in sub.rays() {
                lists += (range.len() > 1) as usize;
                for trial in 0..6 {
                    // Bounds anywhere, and bounds on the stored depths
                    // themselves (where rounding would cut a window short).
                    let stored = |x: f32| {
                        let i = ((x / (1.2 * radius) + 1.0) * 0.5 * range.len() as f32) as usize;
                        sub.depth(range.start + i.min(range.len() - 1))
                    };
                    let (mut a, mut b) = (next(), next());
                    if trial >= 2 && !range.is_empty() {
                        (a, b) = (stored(a), stored(b));
                    }
                    let (lo, hi) = (a.min(b), a.max(b));
                    let window = sub.window(range.clone(), lo, hi);
                    assert!(window.start >= range.start && window.end <= range.end);
                    for t in range.clone() {
                        let z = sub.depth(t);
                        assert!(
                            !(lo..=hi).contains(&z) || window.contains(&t),
                            "depth {z} in [{lo}, {hi}] outside window {window:?} of {range:?}"
                        );
                    }
                    let deeper = range.clone().find(|&t| sub.depth(t) > a);
                    assert_eq!(sub.first_deeper(range.clone(), a), deeper);
                    let shallower = range.clone().rev().find(|&t| sub.depth(t) < a);
                    assert_eq!(sub.last_shallower(range.clone(), a), shallower);
                }
            }
        }
        assert!(
            lists > 1000,
            "only {lists} rays hold more than one T-intersection"
        );
    }

    /// Every ray's T-intersection list equals brute-force ray casting against
    /// all primitives (same primitives, same order, same depths).
    #[test]
    fn tints_agree_with_brute_force_ray_casting() {
        let scene = test_scene();
        let geo = FieldGeometry::build(&scene, FieldParams { n: 40, m: 4 }, &|_| {});
        let mut checked = 0;
        let mut mismatched = 0;
        for (k, sub) in geo.subfields.iter().enumerate() {
            let dir = geo.directions.get(k);
            for (i, j, range) in sub.rays() {
                let origin = geo.grid.point(dir, i, j, -2.0 * geo.grid.radius);
                let mut hits: Vec<(f32, u32)> = Vec::new();
                for (id, prim) in geo.primitives.iter().enumerate() {
                    let mut t0 = 0.0;
                    while let Some(t) = prim.intersect(origin, dir.w, t0, 10.0) {
                        hits.push((t - 2.0 * geo.grid.radius, id as u32));
                        t0 = t + 1e-4;
                    }
                }
                hits.sort_by(|a, b| a.0.total_cmp(&b.0));
                let stored: Vec<(f32, u32)> =
                    range.map(|t| (sub.depth(t), sub.primitive(t))).collect();
                // A ray through a primitive's edge may differ by the tie
                // rule (or the ray caster's tolerance); such rays must be rare.
                if stored.len() != hits.len() {
                    mismatched += 1;
                    continue;
                }
                for (a, b) in stored.iter().zip(&hits) {
                    assert_eq!(a.1, b.1, "subfield {k} ray ({i},{j})");
                    assert!(
                        (a.0 - b.0).abs() < 1e-4,
                        "subfield {k} ray ({i},{j}): {} vs {}",
                        a.0,
                        b.0
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 10_000, "{checked}");
        assert!(
            mismatched * 1000 < checked,
            "{mismatched} of {checked} rays disagree"
        );
    }

    /// Built subfields pass their own check, and every T-intersection's
    /// ray is found; a subfield whose arrays disagree fails it.
    #[test]
    fn built_subfields_pass_their_check_and_find_their_rays() {
        let geo = FieldGeometry::build(&test_scene(), FieldParams { n: 40, m: 4 }, &|_| {});
        for sub in &geo.subfields {
            assert_eq!(sub.check(), Ok(()));
            for (i, j, range) in sub.rays() {
                for t in range {
                    assert_eq!(sub.ray_of(t), Some((i, j)));
                }
            }
            assert_eq!(sub.ray_of(sub.len()), None);
        }
        let sub = geo.subfields.iter().max_by_key(|s| s.len()).unwrap();
        let mut fewer_blocks = sub.clone();
        fewer_blocks.blocks.pop();
        assert!(fewer_blocks.check().is_err());
        let mut extra_link = sub.clone();
        extra_link.elements.push(0);
        assert!(extra_link.check().is_err());
        let mut unsorted = sub.clone();
        let r = (0..(sub.cols * sub.rows) as usize)
            .find(|&r| sub.ray_start(r + 1) - sub.ray_start(r) >= 2)
            .unwrap();
        let t = sub.ray_start(r);
        unsorted.depth_q.swap(t, t + 1);
        if unsorted.depth_q[t] != unsorted.depth_q[t + 1] {
            assert!(unsorted
                .check()
                .unwrap_err()
                .contains("depths out of order"));
        }
    }

    #[test]
    fn shared_mesh_edge_is_hit_once() {
        // Two triangles sharing an edge: no ray crosses the quad they form twice or never.
        let mesh = Mesh {
            positions: vec![
                Vec3::new(-0.7, -0.7, 0.0),
                Vec3::new(0.7, -0.7, 0.1),
                Vec3::new(0.7, 0.7, 0.0),
                Vec3::new(-0.7, 0.7, -0.1),
            ],
            normals: None,
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        };
        let scene = Scene::new(vec![object(Shape::Mesh(mesh))], vec![]).unwrap();
        let geo = FieldGeometry::build(&scene, FieldParams { n: 64, m: 5 }, &|_| {});
        for (k, sub) in geo.subfields.iter().enumerate() {
            let dir = geo.directions.get(k);
            for (i, j, range) in sub.rays() {
                assert!(range.len() <= 1, "subfield {k}: double hit");
                let origin = geo.grid.point(dir, i, j, -2.0 * geo.grid.radius);
                let brute = geo
                    .primitives
                    .iter()
                    .filter(|p| p.intersect(origin, dir.w, 0.0, 10.0).is_some())
                    .count();
                if brute == 2 {
                    assert_eq!(range.len(), 1, "shared edge ray lost");
                }
            }
        }
    }

    #[test]
    fn compact_subfield_returns_what_it_was_given() {
        // Ray counts that overflow 16 bits within a group of 16 rays force
        // smaller groups; 300 distinct primitives need 16-bit palette indices;
        // a third of the T-intersections are unlinked.
        // (The second keeps its links densely: only 1 in 50 is unlinked.)
        for (counts, distinct, unlinked_every) in [
            (vec![3u32, 0, 1, 7, 0, 0, 2], 5u32, 3u32),
            (vec![9000; 40], 300, 50),
        ] {
            let (cols, rows) = (counts.len() as u32, 1);
            let mut offsets = vec![0u32];
            for c in &counts {
                offsets.push(offsets.last().unwrap() + c);
            }
            let total = *offsets.last().unwrap() as usize;
            let radius = 2.5;
            let depth_q: Vec<u16> = (0..total).map(|t| (t * 7919 % 65536) as u16).collect();
            let prims: Vec<u32> = (0..total as u32)
                .map(|t| (t * 31 % distinct) | if t % 3 == 0 { SAME } else { 0 })
                .collect();
            let links: Vec<u32> = (0..total as u32)
                .map(|t| {
                    if t % unlinked_every == 1 {
                        NO_ELEMENT
                    } else {
                        t * 5
                    }
                })
                .collect();
            let sub = Subfield::from_parts(
                (0, 0, cols, rows),
                &offsets,
                depth_q.clone(),
                radius,
                &prims,
                links.clone(),
            );
            for (r, w) in offsets.windows(2).enumerate() {
                assert_eq!(sub.ray(r as i32, 0), Some(w[0] as usize..w[1] as usize));
            }
            for t in 0..total {
                assert_eq!(sub.prim(t), prims[t]);
                assert_eq!(sub.element(t), links[t]);
                let z = depth_q[t] as f32 / 65535.0 * 2.0 * radius - radius;
                assert!((sub.depth(t) - z).abs() < 1e-5);
                assert_eq!(Subfield::quantise_depth(sub.depth(t), radius), depth_q[t]);
            }
            let (palette, index) = sub.prim_palette();
            let mut expected = prims.clone();
            expected.sort_unstable();
            expected.dedup();
            assert_eq!(palette, expected);
            assert!((0..total).all(|t| palette[index[t] as usize] == prims[t]));
        }
    }

    #[test]
    fn every_tint_has_an_element_and_partners_face_each_other() {
        let scene = test_scene();
        let geo = FieldGeometry::build(&scene, FieldParams { n: 60, m: 6 }, &|_| {});
        let total = geo.tint_count() as usize;
        let linked: usize = geo
            .subfields
            .iter()
            .map(|s| (0..s.len()).filter(|&t| s.element(t) != NO_ELEMENT).count())
            .sum();
        assert!(linked as f64 > 0.995 * total as f64, "{linked} of {total}");
        // Elements of the rectangle: about area / h^2 * |n.w|.
        let rect_elems = geo
            .elements
            .prim
            .iter()
            .filter(|&&p| geo.primitives[p as usize].object == 1)
            .count();
        let expected = 4.0 / (geo.grid.h * geo.grid.h);
        assert!(
            (rect_elems as f32 / expected - 1.0).abs() < 0.1,
            "{rect_elems} vs {expected}"
        );
    }
}
