//! A ray's walk over the cells of a subfield's grid: the 2D DDA the march
//! steps, jumps and leaves blocks with.

use crate::field::{floor_i32, Grid, BLOCK};
use glam::{Vec2, Vec3};

/// A ray's walk over the cells of a subfield's grid (a 2D DDA in cell
/// units, one division for all): the cell it is in, and when it leaves it.
pub(super) struct CellWalk {
    /// Where the ray enters the field, in cell units.
    u0: Vec2,
    /// Its direction, in cell units per unit of `t`.
    pub(super) du: Vec2,
    /// The cell it is in.
    pub(super) cell: (i32, i32),
    /// The cell step along each axis (+1 or -1).
    step: (i32, i32),
    /// Time per cell along each axis, signed (0 for an axis the ray keeps).
    inv: Vec2,
    /// When it crosses the next cell boundary along each axis.
    t_next: Vec2,
    /// Time per cell along each axis (infinite for an axis the ray keeps).
    pub(super) t_delta: Vec2,
    /// The ray's parameter at `u0`.
    t_in: f32,
}

impl CellWalk {
    /// The walk of the ray at frame position `f0` with frame direction `dv`,
    /// from `t_in`.
    pub(super) fn new(grid: &Grid, f0: Vec3, dv: Vec3, t_in: f32) -> Self {
        let inv_h = 1.0 / grid.h;
        let u0 = Vec2::new(
            (f0.x + dv.x * t_in + grid.radius) * inv_h,
            (f0.y + dv.y * t_in + grid.radius) * inv_h,
        );
        let du = Vec2::new(dv.x, dv.y) * inv_h;
        let per_axis = |du: f32, v: f32| if du != 0.0 { v } else { 0.0 };
        let inv = Vec2::new(per_axis(du.x, grid.h / dv.x), per_axis(du.y, grid.h / dv.y));
        let infinite_unless = |du: f32, v: f32| if du != 0.0 { v } else { f32::INFINITY };
        let t_delta = Vec2::new(
            infinite_unless(du.x, inv.x.abs()),
            infinite_unless(du.y, inv.y.abs()),
        );
        let mut walk = CellWalk {
            u0,
            du,
            cell: (floor_i32(u0.x), floor_i32(u0.y)),
            step: (
                if du.x >= 0.0 { 1 } else { -1 },
                if du.y >= 0.0 { 1 } else { -1 },
            ),
            inv,
            t_next: Vec2::INFINITY,
            t_delta,
            t_in,
        };
        walk.t_next = walk.next_crossings(f32::INFINITY);
        walk
    }

    /// When the ray next crosses a cell boundary along each axis, from its
    /// cell (`otherwise` for an axis it keeps).
    #[inline]
    fn next_crossings(&self, otherwise: f32) -> Vec2 {
        let next_boundary = |c: i32, s: i32| (c + (s > 0) as i32) as f32;
        Vec2::new(
            if self.du.x != 0.0 {
                self.t_in + (next_boundary(self.cell.0, self.step.0) - self.u0.x) * self.inv.x
            } else {
                otherwise
            },
            if self.du.y != 0.0 {
                self.t_in + (next_boundary(self.cell.1, self.step.1) - self.u0.y) * self.inv.y
            } else {
                otherwise
            },
        )
    }

    /// When the ray leaves its cell.
    #[inline]
    pub(super) fn t_exit(&self) -> f32 {
        if self.t_next.x < self.t_next.y {
            self.t_next.x
        } else {
            self.t_next.y
        }
    }

    /// Into the next cell.
    #[inline]
    pub(super) fn step(&mut self) {
        if self.t_next.x < self.t_next.y {
            self.cell.0 += self.step.0;
            self.t_next.x += self.t_delta.x;
        } else {
            self.cell.1 += self.step.1;
            self.t_next.y += self.t_delta.y;
        }
    }

    /// To the cell the ray is in at `to`.
    pub(super) fn jump_to(&mut self, to: f32) {
        let u = self.u0 + self.du * (to - self.t_in);
        self.cell = (floor_i32(u.x), floor_i32(u.y));
        let next = self.next_crossings(0.0);
        if self.du.x != 0.0 {
            self.t_next.x = next.x;
        }
        if self.du.y != 0.0 {
            self.t_next.y = next.y;
        }
        // Rounding may land in a cell the ray leaves before `to`: walk
        // on, so that every jump ends strictly later than the last.
        while self.t_next.x.min(self.t_next.y) <= to {
            self.step();
        }
    }

    /// When the ray leaves the block (of `BLOCK` x `BLOCK` cells, counted
    /// from cell `(ia, ja)`) its cell lies in.
    pub(super) fn leaves_block(&self, ia: i32, ja: i32) -> f32 {
        let bs = BLOCK as i32;
        let edge = |c: i32, a: i32, s: i32| {
            let first = a + (c - a) / bs * bs;
            (first + if s > 0 { bs } else { 0 }) as f32
        };
        let leave_x = if self.du.x != 0.0 {
            self.t_in + (edge(self.cell.0, ia, self.step.0) - self.u0.x) * self.inv.x
        } else {
            f32::INFINITY
        };
        let leave_y = if self.du.y != 0.0 {
            self.t_in + (edge(self.cell.1, ja, self.step.1) - self.u0.y) * self.inv.y
        } else {
            f32::INFINITY
        };
        leave_x.min(leave_y)
    }
}
