//! The direction set: the paper's hemicube of line directions, their exact
//! solid-angle weights, orthonormal frames and O(1) look-ups.
//!
//! Owns nothing but directions; the subfields built along them live in `field`.
//!
//! The top face (z = 1) carries an `m x m` grid of vertices `g_i = -1 + i*delta`,
//! `delta = 2 / (m - 1)`; the four side faces carry the same spacing downwards
//! from the top edge to the equator. A vertex is a line direction: `+w` and `-w`
//! both belong to it. Shared edge vertices appear once, and on the equator
//! (odd `m`) only one of each opposite pair is kept. Vertex `(i, j, r)` is the
//! cube point `(g_i, g_j, 1 - r*delta)` where `r = 0` is the top face and
//! `r >= 1` only exists for boundary `(i, j)` (the side faces). The cell of a
//! vertex is the part of the cube surface that rounds to it, so its weight is
//! an exact sum of rectangle solid angles and the weights sum to `2 pi`.

use glam::{Vec2, Vec3};

/// One line direction and its subfield frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Direction {
    /// Unit direction `w` (z >= 0).
    pub w: Vec3,
    /// First axis of the subfield plane (`a`), orthogonal to `w`.
    pub a: Vec3,
    /// Second axis of the subfield plane (`b`), `a x b = w`.
    pub b: Vec3,
    /// Solid angle of the direction's cell (steradians).
    pub weight: f32,
}

/// A direction index with an orientation: `flipped` means the oriented
/// direction is `-w`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Oriented {
    /// Index into the direction set.
    pub index: u32,
    /// Whether the oriented direction is `-w`.
    pub flipped: bool,
}

const FLIP_BIT: u32 = 1 << 31;

/// The hemicube direction set.
#[derive(Debug, Clone)]
pub struct DirectionSet {
    m: u32,
    delta: f32,
    max_row: u32,
    directions: Vec<Direction>,
    /// Dense look-up `(r * m + j) * m + i -> index | FLIP_BIT`, `u32::MAX` where no vertex exists.
    lut: Vec<u32>,
}

impl DirectionSet {
    /// The hemicube with `m x m` vertices on the top face (`m >= 2`).
    pub fn hemicube(m: u32) -> Self {
        assert!(m >= 2, "the hemicube needs m >= 2");
        let delta = 2.0 / (m - 1) as f64;
        // Rows r with z_r = 1 - r*delta >= 0 (to rounding).
        let max_row = (((m - 1) as f64) / 2.0 + 1e-9).floor() as u32;
        let grid = |i: u32| -1.0 + i as f64 * delta;
        let mut directions = Vec::new();
        let mut lut = vec![u32::MAX; (m * m * (max_row + 1)) as usize];
        let slot = |i: u32, j: u32, r: u32| ((r * m + j) * m + i) as usize;
        for r in 0..=max_row {
            let z = if r == max_row && (m - 1).is_multiple_of(2) {
                0.0
            } else {
                1.0 - r as f64 * delta
            };
            for j in 0..m {
                for i in 0..m {
                    let boundary = i == 0 || j == 0 || i == m - 1 || j == m - 1;
                    if r > 0 && !boundary {
                        continue;
                    }
                    let (x, y) = (grid(i), grid(j));
                    if z == 0.0 && !(x > 0.0 || (x == 0.0 && y > 0.0)) {
                        continue; // its opposite is kept; filled in below
                    }
                    let p = [x, y, z];
                    let weight = cell_solid_angle(p, delta, r == 0);
                    let w = Vec3::new(x as f32, y as f32, z as f32).normalize();
                    let (a, b) = w.any_orthonormal_pair();
                    lut[slot(i, j, r)] = directions.len() as u32;
                    directions.push(Direction {
                        w,
                        a,
                        b,
                        weight: weight as f32,
                    });
                }
            }
        }
        // Equator vertices whose opposite was kept map to it, flipped.
        if (m - 1).is_multiple_of(2) {
            let r = max_row;
            for j in 0..m {
                for i in 0..m {
                    let boundary = i == 0 || j == 0 || i == m - 1 || j == m - 1;
                    if boundary && lut[slot(i, j, r)] == u32::MAX {
                        let opposite = lut[slot(m - 1 - i, m - 1 - j, r)];
                        lut[slot(i, j, r)] = opposite | FLIP_BIT;
                    }
                }
            }
        }
        DirectionSet {
            m,
            delta: delta as f32,
            max_row,
            directions,
            lut,
        }
    }

    /// The `m` this set was built with.
    pub fn m(&self) -> u32 {
        self.m
    }

    /// Number of line directions.
    pub fn len(&self) -> usize {
        self.directions.len()
    }

    /// Whether the set is empty (never, for a built hemicube).
    pub fn is_empty(&self) -> bool {
        self.directions.is_empty()
    }

    /// All directions.
    pub fn directions(&self) -> &[Direction] {
        &self.directions
    }

    /// Direction `k`.
    pub fn get(&self, k: usize) -> &Direction {
        &self.directions[k]
    }

    /// Face coordinates of `d` (unit, any orientation): `(flipped, top_face, (u, v))`
    /// where for the top face `(u, v) = (x, y) / z` and for a side face `u` runs
    /// along the face and `v = z / max(|x|, |y|)`; plus which side face.
    fn face_coords(&self, d: Vec3) -> (bool, FacePoint) {
        let flipped = d.z < 0.0 || (d.z == 0.0 && !(d.x > 0.0 || (d.x == 0.0 && d.y > 0.0)));
        let d = if flipped { -d } else { d };
        let (ax, ay) = (d.x.abs(), d.y.abs());
        let fp = if d.z >= ax && d.z >= ay {
            FacePoint::Top(Vec2::new(d.x / d.z, d.y / d.z))
        } else if ax >= ay {
            FacePoint::SideX {
                positive: d.x > 0.0,
                y: d.y / ax,
                z: d.z / ax,
            }
        } else {
            FacePoint::SideY {
                positive: d.y > 0.0,
                x: d.x / ay,
                z: d.z / ay,
            }
        };
        (flipped, fp)
    }

    // Rounding by truncation of a non-negative value (no libm call).
    #[inline]
    fn round_grid(&self, c: f32) -> u32 {
        ((((c + 1.0) / self.delta) + 0.5).max(0.0) as u32).min(self.m - 1)
    }

    #[inline]
    fn round_row(&self, z: f32) -> u32 {
        ((((1.0 - z) / self.delta) + 0.5).max(0.0) as u32).min(self.max_row)
    }

    fn entry(&self, i: u32, j: u32, r: u32, flipped: bool) -> Oriented {
        let e = self.lut[((r * self.m + j) * self.m + i) as usize];
        debug_assert!(e != u32::MAX);
        Oriented {
            index: e & !FLIP_BIT,
            flipped: flipped ^ (e & FLIP_BIT != 0),
        }
    }

    /// The line direction nearest to unit vector `d`, with the orientation of `d`. O(1).
    #[inline]
    pub fn nearest(&self, d: Vec3) -> Oriented {
        let (flipped, fp) = self.face_coords(d);
        let last = self.m - 1;
        match fp {
            FacePoint::Top(p) => self.entry(self.round_grid(p.x), self.round_grid(p.y), 0, flipped),
            FacePoint::SideX { positive, y, z } => {
                let i = if positive { last } else { 0 };
                self.entry(i, self.round_grid(y), self.round_row(z), flipped)
            }
            FacePoint::SideY { positive, x, z } => {
                let j = if positive { last } else { 0 };
                self.entry(self.round_grid(x), j, self.round_row(z), flipped)
            }
        }
    }

    /// The (up to) four directions around `d` with bilinear weights over the
    /// face grid; weights sum to 1. Used to interpolate between subfields.
    pub fn neighbours(&self, d: Vec3) -> [(Oriented, f32); 4] {
        let (flipped, fp) = self.face_coords(d);
        let last = self.m - 1;
        let split = |c: f32| {
            let f = ((c + 1.0) / self.delta).clamp(0.0, last as f32);
            let i0 = (f.floor() as u32).min(last - 1);
            (i0, f - i0 as f32)
        };
        let split_row = |z: f32| {
            let f = ((1.0 - z) / self.delta).clamp(0.0, self.max_row as f32);
            if self.max_row == 0 {
                return (0, 0.0);
            }
            let r0 = (f.floor() as u32).min(self.max_row - 1);
            (r0, f - r0 as f32)
        };
        let corners = |cell: [(u32, u32, u32); 4], fu: f32, fv: f32| {
            let w = [
                (1.0 - fu) * (1.0 - fv),
                fu * (1.0 - fv),
                (1.0 - fu) * fv,
                fu * fv,
            ];
            let mut out = [(self.entry(cell[0].0, cell[0].1, cell[0].2, flipped), 0.0); 4];
            for q in 0..4 {
                out[q] = (self.entry(cell[q].0, cell[q].1, cell[q].2, flipped), w[q]);
            }
            out
        };
        match fp {
            FacePoint::Top(p) => {
                let (i, fu) = split(p.x);
                let (j, fv) = split(p.y);
                corners(
                    [(i, j, 0), (i + 1, j, 0), (i, j + 1, 0), (i + 1, j + 1, 0)],
                    fu,
                    fv,
                )
            }
            FacePoint::SideX { positive, y, z } => {
                let i = if positive { last } else { 0 };
                let (j, fu) = split(y);
                let (r, fv) = split_row(z);
                let r1 = (r + 1).min(self.max_row);
                corners(
                    [(i, j, r), (i, j + 1, r), (i, j, r1), (i, j + 1, r1)],
                    fu,
                    fv,
                )
            }
            FacePoint::SideY { positive, x, z } => {
                let j = if positive { last } else { 0 };
                let (i, fu) = split(x);
                let (r, fv) = split_row(z);
                let r1 = (r + 1).min(self.max_row);
                corners(
                    [(i, j, r), (i + 1, j, r), (i, j, r1), (i + 1, j, r1)],
                    fu,
                    fv,
                )
            }
        }
    }

    /// The oriented unit vector of `o`.
    pub fn vector(&self, o: Oriented) -> Vec3 {
        let w = self.directions[o.index as usize].w;
        if o.flipped {
            -w
        } else {
            w
        }
    }
}

enum FacePoint {
    Top(Vec2),
    SideX { positive: bool, y: f32, z: f32 },
    SideY { positive: bool, x: f32, z: f32 },
}

/// Solid angle of the rectangle `[u0,u1] x [v0,v1]` on a plane at unit distance.
fn rectangle_solid_angle(u0: f64, u1: f64, v0: f64, v1: f64) -> f64 {
    let f = |u: f64, v: f64| (u * v / (1.0 + u * u + v * v).sqrt()).atan();
    f(u1, v1) - f(u0, v1) - f(u1, v0) + f(u0, v0)
}

/// Solid angle of the cell of cube vertex `p` (on the top face if `top`).
fn cell_solid_angle(p: [f64; 3], delta: f64, top: bool) -> f64 {
    let h = delta / 2.0;
    let clip = |c: f64| ((c - h).max(-1.0), (c + h).min(1.0));
    let mut total = 0.0;
    let (z0, z1) = if top {
        (1.0 - h, 1.0)
    } else {
        (p[2] - h, (p[2] + h).min(1.0))
    };
    if top {
        let (x0, x1) = clip(p[0]);
        let (y0, y1) = clip(p[1]);
        total += rectangle_solid_angle(x0, x1, y0, y1);
    }
    // Side faces x = +-1 (coordinates y, z) and y = +-1 (coordinates x, z).
    if p[0].abs() == 1.0 {
        let (y0, y1) = clip(p[1]);
        total += rectangle_solid_angle(y0, y1, z0, z1);
    }
    if p[1].abs() == 1.0 {
        let (x0, x1) = clip(p[0]);
        total += rectangle_solid_angle(x0, x1, z0, z1);
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fibonacci_sphere(count: usize) -> Vec<Vec3> {
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        (0..count)
            .map(|i| {
                let y = 1.0 - 2.0 * (i as f32 + 0.5) / count as f32;
                let r = (1.0 - y * y).sqrt();
                let phi = golden * i as f32;
                Vec3::new(r * phi.cos(), y, r * phi.sin())
            })
            .collect()
    }

    #[test]
    fn weights_sum_to_two_pi() {
        for m in [2, 3, 4, 5, 8, 16, 17] {
            let set = DirectionSet::hemicube(m);
            let sum: f64 = set.directions().iter().map(|d| d.weight as f64).sum();
            assert!(
                (sum - 2.0 * std::f64::consts::PI).abs() < 1e-4,
                "m={m}: {sum}"
            );
        }
    }

    #[test]
    fn counts_and_no_duplicate_lines() {
        for m in [2u32, 3, 8, 16, 17] {
            let set = DirectionSet::hemicube(m);
            let rows = (m - 1) / 2;
            let mut expected = m * m + rows * 4 * (m - 1);
            if (m - 1).is_multiple_of(2) {
                expected -= 2 * (m - 1); // half the equator ring is dropped
            }
            assert_eq!(set.len() as u32, expected, "m={m}");
            for (a, da) in set.directions().iter().enumerate() {
                for db in &set.directions()[a + 1..] {
                    assert!(
                        da.w.dot(db.w).abs() < 1.0 - 1e-6,
                        "duplicate line direction"
                    );
                }
                assert!((da.a.cross(da.b) - da.w).length() < 1e-5);
            }
        }
    }

    #[test]
    fn nearest_agrees_with_brute_force() {
        // The O(1) look-up rounds on the cube face; brute force maximises
        // |cos| over all line directions. They agree wherever the nearest is
        // unambiguous; everywhere the angular error is bounded by the cell.
        for m in [3u32, 8, 16] {
            let set = DirectionSet::hemicube(m);
            let max_cell = (set.delta * 0.5 * 2f32.sqrt()).atan() * 1.01;
            let mut agree = 0;
            let probes = fibonacci_sphere(4000);
            for d in &probes {
                let o = set.nearest(*d);
                let v = set.vector(o);
                assert!(v.dot(*d) > 0.0, "orientation lost");
                let best = set
                    .directions()
                    .iter()
                    .enumerate()
                    .max_by(|x, y| x.1.w.dot(*d).abs().total_cmp(&y.1.w.dot(*d).abs()))
                    .unwrap();
                if best.0 as u32 == o.index {
                    agree += 1;
                }
                assert!(v.dot(*d).clamp(-1.0, 1.0).acos() <= max_cell, "m={m} d={d}");
            }
            // Cube rounding is not the angular Voronoi partition; the two
            // differ near cell borders, more so on coarse grids.
            let share = if m <= 3 { 0.75 } else { 0.9 };
            assert!(agree as f32 > share * probes.len() as f32, "m={m}: {agree}");
        }
    }

    #[test]
    fn every_direction_is_its_own_nearest() {
        let set = DirectionSet::hemicube(16);
        for (k, d) in set.directions().iter().enumerate() {
            assert_eq!(
                set.nearest(d.w),
                Oriented {
                    index: k as u32,
                    flipped: false
                }
            );
            assert_eq!(
                set.nearest(-d.w),
                Oriented {
                    index: k as u32,
                    flipped: true
                }
            );
        }
    }

    #[test]
    fn neighbour_weights_sum_to_one_and_include_nearest() {
        let set = DirectionSet::hemicube(16);
        for d in fibonacci_sphere(2000) {
            let nb = set.neighbours(d);
            let sum: f32 = nb.iter().map(|x| x.1).sum();
            assert!((sum - 1.0).abs() < 1e-5);
            for (o, _) in nb {
                assert!(set.vector(o).dot(d) > 0.8);
            }
        }
    }
}
