//! Unsigned values packed at the bit width the largest needs, in 64-bit
//! words: what a partitioned build holds per glossy lobe sample that reads
//! another process's subfield (its source's element, about 17 bits).

/// Values of `u32` below `u32::MAX`, or `u32::MAX` ("none"), each stored in
/// the bits the largest of them needs (none is stored as 0, every other
/// value as itself plus 1).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(super) struct Packed {
    bits: u32,
    len: usize,
    words: Vec<u64>,
}

impl Packed {
    /// `values` packed.
    pub(super) fn of(values: &[u32]) -> Packed {
        let stored = |v: u32| v.wrapping_add(1) as u64;
        let largest = values.iter().map(|&v| stored(v)).max().unwrap_or(0);
        let bits = 64 - largest.leading_zeros();
        let mut words = vec![0u64; (values.len() * bits as usize).div_ceil(64)];
        // (All none: no bits, no words.)
        for (i, &v) in values.iter().enumerate().filter(|_| bits > 0) {
            let bit = i * bits as usize;
            let (w, off) = (bit / 64, bit % 64);
            words[w] |= stored(v) << off;
            if off + bits as usize > 64 {
                words[w + 1] |= stored(v) >> (64 - off);
            }
        }
        Packed {
            bits,
            len: values.len(),
            words,
        }
    }

    /// Value `i` (`u32::MAX` past the end).
    #[inline]
    pub(super) fn get(&self, i: usize) -> u32 {
        if i >= self.len || self.bits == 0 {
            return u32::MAX;
        }
        let bits = self.bits as usize;
        let bit = i * bits;
        let (w, off) = (bit / 64, bit % 64);
        let mut v = self.words[w] >> off;
        if off + bits > 64 {
            v |= self.words[w + 1] << (64 - off);
        }
        ((v & ((1u64 << bits) - 1)) as u32).wrapping_sub(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_come_back_at_any_width() {
        for values in [
            vec![],
            vec![u32::MAX, u32::MAX],
            vec![0, 1, 2, u32::MAX, 5],
            (0..1000u32).map(|i| i * 131 % 66_207).collect(),
            vec![u32::MAX - 1, 3, u32::MAX, 0],
        ] {
            let p = Packed::of(&values);
            let back: Vec<u32> = (0..values.len()).map(|i| p.get(i)).collect();
            assert_eq!(back, values);
            assert_eq!(p.get(values.len()), u32::MAX);
        }
        assert_eq!(Packed::of(&[66_206; 64]).words.len(), 17);
    }
}
