//! A subfield's specular storage, as the file holds it beside the subfield
//! and the transport fills it: half-float RGB triples ([`Half3`]) and the
//! slots ([`Slots`]) that say which T-intersections (those of specular
//! objects) have one.

use glam::Vec3;

/// Marks a T-intersection without specular storage.
pub const NO_SLOT: u32 = u32::MAX;

/// The specular slots of one subfield: which T-intersections belong to
/// specular objects and, for those, their index into the subfield's specular
/// radiance. A bit per T-intersection plus a running count per 64 bits.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Slots {
    mask: Vec<u64>,
    rank: Vec<u32>,
    count: u32,
}

impl Slots {
    /// Slots for the T-intersections whose bit is set in `mask` (64 per word).
    pub fn from_mask(mask: Vec<u64>) -> Self {
        let mut rank = Vec::with_capacity(mask.len());
        let mut count = 0u32;
        for m in &mask {
            rank.push(count);
            count += m.count_ones();
        }
        Slots { mask, rank, count }
    }

    /// The slot of T-intersection `t`, or [`NO_SLOT`].
    #[inline]
    pub fn get(&self, t: usize) -> u32 {
        let (word, bit) = (t >> 6, t & 63);
        let m = self.mask[word];
        if (m >> bit) & 1 == 0 {
            NO_SLOT
        } else {
            self.rank[word] + (m & ((1u64 << bit) - 1)).count_ones()
        }
    }

    /// The T-intersections that have slots, ascending (slot `i` is the `i`-th).
    pub fn tints(&self) -> impl Iterator<Item = usize> + '_ {
        self.mask.iter().enumerate().flat_map(|(w, &m)| {
            let mut bits = m;
            std::iter::from_fn(move || {
                (bits != 0).then(|| {
                    let b = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    w * 64 + b
                })
            })
        })
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.count as usize
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Bytes used.
    pub fn bytes(&self) -> usize {
        self.mask.len() * 8 + self.rank.len() * 4
    }
}

/// An RGB triple in half floats (6 bytes): how specular radiance is held in
/// memory and in the file.
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(transparent)]
pub struct Half3([half::f16; 3]);

impl Half3 {
    /// Rounds `v` to half floats.
    #[inline]
    pub fn new(v: Vec3) -> Self {
        Half3(v.to_array().map(half::f16::from_f32))
    }
    /// The value as single floats.
    #[inline(always)]
    pub fn get(self) -> Vec3 {
        Vec3::new(self.0[0].to_f32(), self.0[1].to_f32(), self.0[2].to_f32())
    }
    /// The three half floats' bit patterns.
    pub fn bits(self) -> [u16; 3] {
        self.0.map(half::f16::to_bits)
    }
    /// From three half floats' bit patterns.
    pub fn from_bits(bits: [u16; 3]) -> Self {
        Half3(bits.map(half::f16::from_bits))
    }
}
