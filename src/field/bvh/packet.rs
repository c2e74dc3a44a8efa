//! Packets of coherent rays (a tile of an image's pixels) cast through the
//! hierarchy together: each node is fetched once for every ray of the
//! packet that meets its box, and the rays' box tests run lane by lane
//! over arrays the compiler vectorises.

// `!(x > 0.0)` is meant: it also refuses NaN, which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{safe_inverse, Bvh, CompactKind, Node, STACK};
use crate::intersect::moller_trumbore;
use glam::Vec3;

/// The most rays a packet holds: a tile of 4 x 4 pixels.
pub const PACKET: usize = 16;

/// Where no more than this many of a packet's rays enter a node, each
/// walks its subtree alone.
const ALONE: u32 = 6;

/// One value per ray of a packet.
type Lanes = [f32; PACKET];

/// A packet's rays, component by component, with the inverse directions the
/// box tests use.
struct Rays {
    origin: [Lanes; 3],
    dir: [Lanes; 3],
    inverse: [Lanes; 3],
}

impl Rays {
    fn of(rays: &[(Vec3, Vec3)]) -> Rays {
        let mut packet = Rays {
            origin: [[0.0; PACKET]; 3],
            dir: [[0.0; PACKET]; 3],
            inverse: [[1.0; PACKET]; 3],
        };
        for (i, (o, d)) in rays.iter().enumerate() {
            let inv = safe_inverse(*d);
            for axis in 0..3 {
                packet.origin[axis][i] = o[axis];
                packet.dir[axis][i] = d[axis];
                packet.inverse[axis][i] = inv[axis];
            }
        }
        packet
    }

    /// The rays among `mask` that meet `node`'s box before their
    /// `t_best`, and the nearest entry distance among them (the same test
    /// as the single ray's, lane by lane, with comparisons the compiler
    /// turns into vector minima: no lane is NaN, the inverse directions
    /// being finite).
    #[inline(always)]
    fn enter(&self, node: &Node, t_best: &Lanes, mask: u32) -> (u32, f32) {
        let lesser = |a: f32, b: f32| if a < b { a } else { b };
        let greater = |a: f32, b: f32| if a > b { a } else { b };
        let mut near = [f32::INFINITY; PACKET];
        let mut bits = [0u32; PACKET];
        for i in 0..PACKET {
            let mut lo = 0.0f32;
            let mut hi = t_best[i];
            for axis in 0..3 {
                let o = self.origin[axis][i];
                let inv = self.inverse[axis][i];
                let t0 = (node.lo[axis] - o) * inv;
                let t1 = (node.hi[axis] - o) * inv;
                lo = greater(lo, lesser(t0, t1));
                hi = lesser(hi, greater(t0, t1));
            }
            let meets = lo <= hi * (1.0 + 4.0 * f32::EPSILON) && mask >> i & 1 == 1;
            near[i] = if meets { lo } else { f32::INFINITY };
            bits[i] = (meets as u32) << i;
        }
        let hit = bits.iter().fold(0, |a, b| a | b);
        (hit, near.iter().fold(f32::INFINITY, |a, &b| lesser(a, b)))
    }
}

/// A packet's rays and the nearest crossing each has met so far.
struct Nearest<'a> {
    rays: &'a [(Vec3, Vec3)],
    t_min: f32,
    /// Per ray, the distance of its nearest crossing so far.
    t_best: Lanes,
    /// Per ray, the primitive of that crossing (in the leaves' order), or
    /// `u32::MAX`.
    best: [u32; PACKET],
}

impl Nearest<'_> {
    /// Meets the rays among `mask` with the primitives of leaf `node`: a
    /// triangle or a parallelogram lane by lane over the whole packet, a
    /// sphere ray by ray.
    #[inline]
    fn leaf(&mut self, bvh: &Bvh, packet: &Rays, node: &Node, mask: u32) {
        let start = node.offset as usize;
        for p in start..start + node.count as usize {
            let test = &bvh.tests[p];
            if test.kind == CompactKind::Sphere {
                let mut m = mask;
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let (o, d) = self.rays[i];
                    if let Some(c) = test.intersect(o, d, self.t_min, self.t_best[i]) {
                        self.t_best[i] = c.t;
                        self.best[i] = p as u32;
                    }
                }
                continue;
            }
            let triangle = test.kind == CompactKind::Tri;
            for i in 0..PACKET {
                let lane = |v: &[Lanes; 3]| Vec3::new(v[0][i], v[1][i], v[2][i]);
                let (o, d) = (lane(&packet.origin), lane(&packet.dir));
                let m = moller_trumbore(test.a, test.e1, test.e2, o, d);
                let met = m.within(self.t_min, self.t_best[i], triangle) && mask >> i & 1 == 1;
                if met {
                    self.t_best[i] = m.t;
                    self.best[i] = p as u32;
                }
            }
        }
    }

    /// Walks each ray among `mask` alone through the subtree of node
    /// `index`.
    #[inline]
    fn alone(&mut self, bvh: &Bvh, index: u32, mask: u32) {
        let mut m = mask;
        while m != 0 {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            let (o, d) = self.rays[i];
            let best = &mut self.best[i];
            bvh.traverse_from(
                index,
                o,
                d,
                (self.t_min, &mut self.t_best[i]),
                |_, _| true,
                |p, _, _, _| {
                    *best = p as u32;
                    false
                },
            );
        }
    }
}

/// The rays among `mask` whose nearest crossing so far lies beyond
/// `entry`: those a node entered at `entry` may still serve.
#[inline]
fn still_open(mask: u32, entry: f32, t_best: &Lanes) -> u32 {
    let mut open = 0;
    let mut m = mask;
    while m != 0 {
        let i = m.trailing_zeros();
        m &= m - 1;
        if entry <= t_best[i as usize] {
            open |= 1 << i;
        }
    }
    open
}

impl Bvh {
    /// The nearest crossing beyond `t_min` of each of `rays` (at most
    /// [`PACKET`]): the primitive's index (as a [`super::Hit`]'s
    /// `primitive`) and `t`, written to `found` in the rays' order. The same
    /// crossings as [`Self::nearest_accepted`] accepting all, found by one
    /// walk of the tree for the whole packet, front to back by the
    /// packet's nearest entry: a node is visited for the rays that meet its
    /// box before their nearest crossing so far, and skipped when none
    /// does. A crossing at exactly the same distance on two primitives
    /// (a shared edge) may be reported on the other one.
    pub fn nearest_of_packet(
        &self,
        rays: &[(Vec3, Vec3)],
        t_min: f32,
        found: &mut [Option<(u32, f32)>],
    ) {
        assert!(rays.len() <= PACKET && found.len() == rays.len());
        found.fill(None);
        if self.nodes.is_empty() || rays.is_empty() {
            return;
        }
        let packet = Rays::of(rays);
        let mut nearest = Nearest {
            rays,
            t_min,
            t_best: [f32::INFINITY; PACKET],
            best: [u32::MAX; PACKET],
        };
        let all = (1u32 << rays.len()) - 1;
        let (mut mask, _) = packet.enter(&self.nodes[0], &nearest.t_best, all);
        let mut stack = [(0u32, 0u32, 0f32); STACK];
        let mut top = 0usize;
        let mut index = 0u32;
        while mask != 0 {
            let node = &self.nodes[index as usize];
            if mask.count_ones() <= ALONE {
                // Too few rays left to share the node's tests: each goes on
                // alone through the subtree.
                nearest.alone(self, index, mask);
            } else if node.count > 0 {
                nearest.leaf(self, &packet, node, mask);
            } else {
                let (left, right) = (index + 1, node.offset);
                let (in_left, near_left) =
                    packet.enter(&self.nodes[left as usize], &nearest.t_best, mask);
                let (in_right, near_right) =
                    packet.enter(&self.nodes[right as usize], &nearest.t_best, mask);
                match (in_left != 0, in_right != 0) {
                    (true, true) => {
                        let (first, second) = if near_right < near_left {
                            ((right, in_right), (left, in_left, near_left))
                        } else {
                            ((left, in_left), (right, in_right, near_right))
                        };
                        stack[top] = second;
                        top += 1;
                        (index, mask) = first;
                        continue;
                    }
                    (true, false) => {
                        (index, mask) = (left, in_left);
                        continue;
                    }
                    (false, true) => {
                        (index, mask) = (right, in_right);
                        continue;
                    }
                    (false, false) => {}
                }
            }
            mask = 0;
            while top > 0 {
                top -= 1;
                let (next, lanes, entry) = stack[top];
                let open = still_open(lanes, entry, &nearest.t_best);
                if open != 0 {
                    (index, mask) = (next, open);
                    break;
                }
            }
        }
        for (i, out) in found.iter_mut().enumerate() {
            if nearest.best[i] != u32::MAX {
                let primitive = self.refs[nearest.best[i] as usize].primitive;
                *out = Some((primitive, nearest.t_best[i]));
            }
        }
    }
}
