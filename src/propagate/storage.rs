//! How the transport holds radiance in memory and in the file: half-float
//! RGB triples, the specular slots of a subfield's T-intersections, the
//! propagated radiance, and what they cost.

use super::statics::GlassSources;
use crate::field::specular::{Half3, Slots};
use crate::field::FieldGeometry;
use glam::Vec3;
use rayon::prelude::*;

/// The propagated radiance of a field.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Radiance {
    /// Total irradiance received by each element over all cycles (emission excluded).
    pub irradiance: Vec<Vec3>,
    /// Per subfield, the slot of each T-intersection in `specular`.
    pub slots: Vec<Slots>,
    /// Per subfield, total specular radiance leaving each slotted T-intersection.
    pub specular: Vec<Vec<Half3>>,
}

impl Radiance {
    /// No light yet, shaped for `geo`: what a field holds before propagation.
    pub fn zero(geo: &FieldGeometry) -> Self {
        let slots = specular_slots(geo);
        let specular = slots
            .iter()
            .map(|s| vec![Half3::default(); s.len()])
            .collect();
        Radiance {
            irradiance: vec![Vec3::ZERO; geo.elements.len()],
            slots,
            specular,
        }
    }
}

/// Assigns specular slots to the T-intersections of specular objects.
pub fn specular_slots(geo: &FieldGeometry) -> Vec<Slots> {
    geo.subfields
        .par_iter()
        .map(|sub| Slots::from_mask(sub.prim_mask(|p| geo.material_of(p).is_specular())))
        .collect()
}

/// Bytes the radiance state needs during propagation for `tints`
/// T-intersections of which `specular_share` belong to specular objects
/// and `glass_share` to glass, with `elements` elements.
pub fn propagation_bytes(tints: u64, specular_share: f64, glass_share: f64, elements: u64) -> u64 {
    // Slot bits and ranks: 0.19 bytes per T-intersection.
    let slots = tints / 5;
    // Per specular T-intersection: total, unshot and next radiance (half
    // floats, 6 bytes each) and a share of the mirror sources (dense for
    // ideal mirrors, none for glossy slots): 20 bytes as measured at the
    // peak on paper_a_front (n = 40 to 300), whose specular slots are mostly
    // ideal mirrors.
    let specular = (20.0 * specular_share * tints as f64) as u64;
    // Per glass slot: its two sources and the refracted share, found once,
    // and 12 bytes more than the 20 above, as measured at the peak on
    // tests/data/glass/glass_box.xml (n = 300, m = 16: 1.22 GiB, where 20
    // bytes per slot alone estimated 1.16).
    let glass_slot = std::mem::size_of::<GlassSources>() as f64 + 12.0;
    let glass = (glass_slot * glass_share * tints as f64) as u64;
    // Per element: total, unshot and next irradiance, étendue and hemisphere,
    // the gather's exact sums (four 16-byte values) and their totals.
    let elems = elements * (12 * 3 + 12 + 64 + 16);
    slots + specular + glass + elems
}

/// Values converted per batch by the slice helpers below (a multiple of 3).
pub(super) const HALF_BATCH: usize = 768;

/// Calls `f` with the values of `values` as single floats, a batch at a
/// time (`3 * n` floats for `n` values): the conversions run vectorised
/// instead of one call per channel.
pub(super) fn for_each_batch(values: &[Half3], mut f: impl FnMut(&[f32])) {
    use half::slice::HalfFloatSliceExt;
    let halves: &[half::f16] = bytemuck::cast_slice(values);
    let mut buf = [0.0f32; HALF_BATCH];
    for chunk in halves.chunks(HALF_BATCH) {
        let out = &mut buf[..chunk.len()];
        chunk.convert_to_f32_slice(out);
        f(out);
    }
}

/// The sum of `values` in order (as `values.iter().map(Half3::get).sum()`).
pub(super) fn sum_half3(values: &[Half3]) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for_each_batch(values, |b| {
        for c in b.chunks_exact(3) {
            sum += Vec3::new(c[0], c[1], c[2]);
        }
    });
    sum
}

/// `total[i] += add[i]` for every `i`, rounded to half floats.
pub(super) fn add_half3(total: &mut [Half3], add: &[Half3]) {
    use half::slice::HalfFloatSliceExt;
    let totals: &mut [half::f16] = bytemuck::cast_slice_mut(total);
    let mut at = 0;
    for_each_batch(add, |b| {
        let t = &mut totals[at..at + b.len()];
        let mut sum = [0.0f32; HALF_BATCH];
        let sum = &mut sum[..b.len()];
        t.convert_to_f32_slice(sum);
        for (s, a) in sum.iter_mut().zip(b) {
            *s += a;
        }
        t.convert_from_f32_slice(sum);
        at += b.len();
    });
}
