//! One subfield's storage: an `n x n` grid of parallel rays in CSR form,
//! their depth-sorted T-intersections (quantised depth, primitive, element
//! link), the depth-range blocks, and the look-ups along a ray.

use super::{NO_ELEMENT, SAME};
use std::ops::Range;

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
    pub(super) starts: RayStarts,
    /// Quantised depth, ascending within a ray: `z = q * depth_step + depth_min`.
    pub(super) depth_q: Vec<u16>,
    /// Depth of one quantisation step.
    pub(super) depth_step: f32,
    /// Depth of quantised value 0 (minus the bounding radius).
    pub(super) depth_min: f32,
    /// Primitive (with [`SAME`]) of each T-intersection.
    pub(super) prims: PrimColumn,
    /// Global id of the diffuse element each linked T-intersection reads its
    /// irradiance from, in T-intersection order.
    pub(super) elements: Vec<u32>,
    /// A bit per T-intersection: whether it is linked (only T-intersections
    /// of diffuse surfaces are). Empty when every T-intersection is.
    pub(super) linked: Vec<u64>,
    /// Linked T-intersections before each 64-bit word of `linked`.
    pub(super) linked_rank: Vec<u32>,
    /// Depth range `(min, max)` of the T-intersections of each block of
    /// `BLOCK x BLOCK` rays (empty blocks hold `(inf, -inf)`); derived, lets a
    /// marching ray skip cells without touching their T-intersections.
    pub blocks: Vec<(f32, f32)>,
}

/// Side of a depth-range block, in rays.
pub const BLOCK: u32 = 8;

/// Lists up to this long are windowed by [`Subfield::window`] without
/// branching on their depths.
pub(super) const SHORT_LIST: usize = 8;

/// Largest stored quantised depth.
pub(super) const DEPTH_LEVELS: f32 = 65535.0;

/// Ray starts of a subfield: a 32-bit base per group of `1 << shift` rays and
/// a small offset from it per ray: one byte when every group of 8 rays holds
/// at most 255 T-intersections (typical), else two bytes with groups of 16
/// rays down to one ray, as the counts need.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum RayStarts {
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
    pub(super) const BYTE_SHIFT: u32 = 3;

    /// From CSR offsets (`rays + 1` ascending values starting at 0).
    pub(super) fn new(offsets: &[u32]) -> Self {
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
    pub(super) fn get(&self, r: usize) -> usize {
        match self {
            RayStarts::Byte { base, rel } => base[r >> Self::BYTE_SHIFT] as usize + rel[r] as usize,
            RayStarts::Short { base, rel, shift } => base[r >> shift] as usize + rel[r] as usize,
        }
    }

    /// Checks that the starts cover `rays` rays, ascend from 0 and end at `len`.
    pub(super) fn check(&self, rays: usize, len: usize) -> Result<(), String> {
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

    pub(super) fn bytes(&self) -> usize {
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
pub(super) enum PrimColumn {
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
    pub(super) fn new(values: &[u32]) -> Self {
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
    pub(super) fn from_palette(palette: Vec<u32>, index: PrimIndex) -> Self {
        match index {
            PrimIndex::Byte(i) => PrimColumn::Narrow(palette, i),
            PrimIndex::Short(i) => PrimColumn::Mid(palette, i),
            PrimIndex::Word(i) => {
                PrimColumn::Wide(i.iter().map(|&v| palette[v as usize]).collect())
            }
        }
    }

    /// The sorted distinct values and each T-intersection's index into them.
    pub(super) fn palette(&self) -> (Vec<u32>, Vec<u32>) {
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
    pub(super) fn check(&self, len: usize) -> Result<(), String> {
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
    pub(super) fn get(&self, t: usize) -> u32 {
        match self {
            PrimColumn::Narrow(p, i) => p[i[t] as usize],
            PrimColumn::Mid(p, i) => p[i[t] as usize],
            PrimColumn::Wide(v) => v[t],
        }
    }

    pub(super) fn bytes(&self) -> usize {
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

    pub(super) fn with_prims(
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
    pub(super) fn check_links(&self) -> Result<(), String> {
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
    pub(super) fn dequantise(&self, q: u16) -> f32 {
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
