//! Building the hierarchy: binned surface-area splits over the
//! primitives' centres, deterministic (ties broken by order).

use super::{Node, BINS, MAX_LEAF, SAH_DEPTH};
use glam::Vec3;

fn surface_area(lo: Vec3, hi: Vec3) -> f32 {
    let d = (hi - lo).max(Vec3::ZERO);
    2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
}

/// Builds the subtree over `order` (global offset `base`); returns its node index.
pub(super) fn build_node(
    nodes: &mut Vec<Node>,
    order: &mut [u32],
    base: usize,
    depth: usize,
    bounds: &[(Vec3, Vec3)],
    centers: &[Vec3],
) -> u32 {
    let index = nodes.len() as u32;
    let (lo, hi) = order.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &i| (lo.min(bounds[i as usize].0), hi.max(bounds[i as usize].1)),
    );
    nodes.push(Node {
        lo,
        hi,
        offset: base as u32,
        count: order.len() as u32,
    });
    if order.len() <= MAX_LEAF {
        return index;
    }
    let (clo, chi) = order.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &i| (lo.min(centers[i as usize]), hi.max(centers[i as usize])),
    );
    let extent = chi - clo;
    let bin_of = |axis: usize, c: Vec3| -> usize {
        let f = (c[axis] - clo[axis]) / extent[axis] * BINS as f32;
        (f as usize).min(BINS - 1)
    };

    // Binned SAH over the three axes; keep the cheapest split.
    let mut best: Option<(f32, usize, usize)> = None;
    for axis in 0..3 {
        if !(extent[axis] > 0.0) || depth >= SAH_DEPTH {
            continue;
        }
        let bins = BinnedAxis::of(order, bounds, |i| bin_of(axis, centers[i as usize]));
        if let Some((cost, split)) = bins.cheapest_split(order.len()) {
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, split));
            }
        }
    }

    let mid = match best {
        Some((cost, axis, split)) => {
            let leaf_cost = order.len() as f32 * surface_area(lo, hi);
            if order.len() <= 2 * MAX_LEAF && cost >= leaf_cost {
                return index;
            }
            partition(order, |i| bin_of(axis, centers[i as usize]) < split)
        }
        // All centres coincide, or the tree is deep: split the list in half.
        None => order.len() / 2,
    };
    let (left, right) = order.split_at_mut(mid);
    build_node(nodes, left, base, depth + 1, bounds, centers);
    let right_index = build_node(nodes, right, base + mid, depth + 1, bounds, centers);
    nodes[index as usize].count = 0;
    nodes[index as usize].offset = right_index;
    index
}

/// The primitives of a node binned along one axis by their centres: a
/// count and a bounding box per bin.
struct BinnedAxis {
    counts: [usize; BINS],
    boxes: [(Vec3, Vec3); BINS],
}

impl BinnedAxis {
    /// Bins the primitives of `order` by `bin_of`.
    fn of(order: &[u32], bounds: &[(Vec3, Vec3)], bin_of: impl Fn(u32) -> usize) -> Self {
        let mut counts = [0usize; BINS];
        let mut boxes = [(Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)); BINS];
        for &i in order {
            let b = bin_of(i);
            counts[b] += 1;
            boxes[b].0 = boxes[b].0.min(bounds[i as usize].0);
            boxes[b].1 = boxes[b].1.max(bounds[i as usize].1);
        }
        BinnedAxis { counts, boxes }
    }

    /// The surface-area cost of the cheapest split between bins and the
    /// first bin on its right (the first such split wins a tie); `None`
    /// where every split leaves a side empty (of `total` primitives).
    fn cheapest_split(&self, total: usize) -> Option<(f32, usize)> {
        // Sweep from the right to get the cost of every right part.
        let mut right_cost = [0.0f32; BINS];
        let (mut rlo, mut rhi, mut rn) = (
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
            0usize,
        );
        for b in (1..BINS).rev() {
            rlo = rlo.min(self.boxes[b].0);
            rhi = rhi.max(self.boxes[b].1);
            rn += self.counts[b];
            right_cost[b] = rn as f32 * surface_area(rlo, rhi);
        }
        let (mut llo, mut lhi, mut ln) = (
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
            0usize,
        );
        let mut best: Option<(f32, usize)> = None;
        for b in 0..BINS - 1 {
            llo = llo.min(self.boxes[b].0);
            lhi = lhi.max(self.boxes[b].1);
            ln += self.counts[b];
            if ln == 0 || ln == total {
                continue;
            }
            let cost = ln as f32 * surface_area(llo, lhi) + right_cost[b + 1];
            if best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, b + 1));
            }
        }
        best
    }
}

/// Stable partition: elements satisfying `pred` first; returns their count.
fn partition(order: &mut [u32], pred: impl Fn(u32) -> bool) -> usize {
    let (yes, no): (Vec<u32>, Vec<u32>) = order.iter().partition(|&&i| pred(i));
    let mid = yes.len();
    order[..mid].copy_from_slice(&yes);
    order[mid..].copy_from_slice(&no);
    mid
}
