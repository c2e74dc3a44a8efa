//! Order-independent sums: each `f32` term converted to a 128-bit fixed
//! point value (exactly, but for what lies below [`RESOLUTION`]), added as
//! integers and converted back once. An integer sum does not depend on the
//! order of its terms, so the gathers give the same bytes whatever splits
//! them: any number of threads, any number of processes holding any
//! contiguous run of subfields each ([`totals_across`] adds the processes'
//! parts).

use super::share::{range_of, Share};

/// Bits of a fixed point value below the unit.
const FRACTION_BITS: i32 = 60;

/// The smallest magnitude a term keeps: smaller parts are dropped (about
/// 8.7e-19; radiance and étendue terms are many orders above it).
pub const RESOLUTION: f64 = 1.0 / (1u64 << FRACTION_BITS) as f64;

/// The largest left shift of a term's 24-bit significand: a term is at
/// most 2^(24 + 70 - 60) = 2^34 (about 1.7e10, larger ones are held at
/// that), so 2^32 terms sum without overflow within 127 bits.
const MAX_SHIFT: i32 = 70;

/// `x` in fixed point, truncated towards zero below [`RESOLUTION`];
/// infinities are held at the largest term, NaN is 0.
#[inline]
pub fn to_fixed(x: f32) -> i128 {
    let bits = x.to_bits();
    let exponent = ((bits >> 23) & 0xff) as i32;
    if exponent == 0 {
        // Zero and the subnormals (below 1.2e-38, far below the resolution).
        return 0;
    }
    if exponent == 0xff && bits & 0x7f_ffff != 0 {
        return 0;
    }
    let significand = ((bits & 0x7f_ffff) | 0x80_0000) as i128;
    // x = significand * 2^(exponent - 150).
    let shift = exponent - 150 + FRACTION_BITS;
    let magnitude = if shift > MAX_SHIFT {
        0xff_ffff << MAX_SHIFT
    } else if shift >= 0 {
        significand << shift
    } else if shift > -24 {
        significand >> -shift
    } else {
        0
    };
    if bits >> 31 == 1 {
        -magnitude
    } else {
        magnitude
    }
}

/// A fixed point sum as the nearest `f32` (through `f64`, whose 53 bits
/// round once more only below `f32`'s own precision).
#[inline]
pub fn to_f32(v: i128) -> f32 {
    (v as f64 * RESOLUTION) as f32
}

/// Every value's sum over the processes of `share` (each passing its own
/// part of every value, all the same length), as `f32`, on every process.
/// Each process adds the parts of its own range of the values
/// (all-to-all) and every process gathers the totals: a process receives
/// about 20 bytes per value whatever the number of processes.
pub fn totals_across(share: &dyn Share, mine: &[i128]) -> Vec<f32> {
    let ranks = share.ranks();
    if ranks <= 1 {
        return mine.iter().map(|&v| to_f32(v)).collect();
    }
    let n = mine.len();
    let own = range_of(n, share.rank(), ranks);
    // Its own part stays here (sent to itself as nothing).
    let to: Vec<Vec<u8>> = (0..ranks)
        .map(|p| match p == share.rank() {
            true => Vec::new(),
            false => bytemuck::cast_slice::<i128, u8>(&mine[range_of(n, p, ranks)]).to_vec(),
        })
        .collect();
    let parts = share.all_to_all(&to);
    drop(to);
    let mut totals = mine[own].to_vec();
    for part in &parts {
        // Unaligned bytes: read each value whole.
        for (total, value) in totals.iter_mut().zip(part.chunks_exact(16)) {
            *total += i128::from_le_bytes(value.try_into().expect("16 bytes"));
        }
    }
    let own_totals: Vec<f32> = totals.into_iter().map(to_f32).collect();
    let all = share.all_gather(bytemuck::cast_slice(&own_totals));
    let mut out = Vec::with_capacity(n);
    for bytes in &all {
        out.extend(
            bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes"))),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_convert_exactly_above_the_resolution() {
        for x in [1.0f32, -1.0, 0.5, 3.25, 1e-10, -7.5e6, 1.0e10, 0.0, -0.0] {
            assert_eq!(to_f32(to_fixed(x)), x, "{x}");
        }
        // Below the resolution nothing is kept; beyond the range, held.
        assert_eq!(to_fixed(1e-20), 0);
        assert_eq!(to_fixed(f32::NAN), 0);
        assert_eq!(to_fixed(1e30), to_fixed(f32::INFINITY));
        assert!(to_f32(to_fixed(1e30)) > 1.7e10);
    }

    #[test]
    fn a_sum_does_not_depend_on_the_order_of_its_terms() {
        // Terms over nine orders of magnitude, whose f32 sum depends on
        // the order.
        let terms: Vec<f32> = (0..10_000u32)
            .map(|i| {
                let h = i.wrapping_mul(0x9e37_79b9) >> 8;
                (h as f32 / (1 << 24) as f32 - 0.3) * 10f32.powi((i % 9) as i32 - 4)
            })
            .collect();
        let forward: f32 = terms.iter().sum();
        let backward: f32 = terms.iter().rev().sum();
        assert_ne!(forward, backward, "the f32 sums agree: a weak test");
        let exact =
            |order: &mut dyn Iterator<Item = &f32>| -> i128 { order.map(|&x| to_fixed(x)).sum() };
        let a = exact(&mut terms.iter());
        let b = exact(&mut terms.iter().rev());
        let c = exact(
            &mut terms
                .iter()
                .step_by(2)
                .chain(terms.iter().skip(1).step_by(2)),
        );
        assert_eq!(a, b);
        assert_eq!(a, c);
        // And it is the sum, to f32 precision.
        let f64_sum: f64 = terms.iter().map(|&x| x as f64).sum();
        assert!((to_f32(a) as f64 - f64_sum).abs() <= 1e-6 * f64_sum.abs().max(1.0));
    }
}
