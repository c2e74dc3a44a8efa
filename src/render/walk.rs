//! The walk over a mesh's adjacency from a triangle the field sampled to the
//! triangle a ray crosses (in a dense mesh that one is often sampled by no
//! ray near the camera ray).

use crate::field::primitive::NO_NEIGHBOUR;
use crate::field::FieldGeometry;
use crate::tolerance::{GRAZING_COS, TRIANGLE_MARGIN};
use glam::Vec3;

/// The most triangles a walk over a mesh visits (with triangles a tenth of
/// a cell across, a walk spans about three cells).
const WALK_STEPS: usize = 32;

/// The triangle of `start`'s mesh that ray `(o, d)` crosses near `start`,
/// and where: from `start`, step across the edge beyond which the ray meets
/// the current triangle's plane (the one it lies furthest beyond, by
/// barycentric weight) until the ray meets a triangle inside its edges, or
/// within [`TRIANGLE_MARGIN`] cells of them where the walk can go no
/// further. `None` where it ends elsewhere (the mesh's boundary, or a step
/// straight back: the ray passes between two triangles' planes, beside a
/// fold or silhouette), where the ray runs parallel to a plane, or after
/// [`WALK_STEPS`] triangles. The ray's parameter is not bounded: callers
/// check it. The triangles visited are added to `steps`.
pub(super) fn walk_to_crossing(
    geo: &FieldGeometry,
    start: u32,
    o: Vec3,
    d: Vec3,
    steps: &mut u64,
) -> Option<(u32, f32)> {
    let (mut current, mut previous) = (start, NO_NEIGHBOUR);
    for _ in 0..WALK_STEPS {
        *steps += 1;
        let triangle = &geo.mesh[current as usize];
        let [a, b, c] = triangle.corners;
        // The plane through the corners, its normal unnormalised.
        let nn = (b - a).cross(c - a);
        let along = nn.dot(d);
        if along * along <= GRAZING_COS * GRAZING_COS * nn.length_squared() {
            return None;
        }
        let t = nn.dot(a - o) / along;
        let p = o + d * t;
        // Barycentric weights of the edges' opposite corners, unnormalised
        // (by twice the area squared): negative beyond the edge.
        let inside = [
            (b - a).cross(p - a).dot(nn),
            (c - b).cross(p - b).dot(nn),
            (a - c).cross(p - c).dot(nn),
        ];
        let (edge, least) = (0..3)
            .map(|e| (e, inside[e]))
            .fold((0, f32::INFINITY), |m, x| if x.1 < m.1 { x } else { m });
        if least >= 0.0 {
            return Some((current, t));
        }
        let next = triangle.neighbours[edge];
        if next == NO_NEIGHBOUR || next == previous {
            // Nowhere further: the ray passes beside the mesh's boundary or
            // between two triangles' planes (beside a fold, a silhouette),
            // or within `TRIANGLE_MARGIN` cells of this triangle.
            let margin = TRIANGLE_MARGIN * geo.grid.h;
            return crate::intersect::triangle_holds(a, b, c, p, margin).then_some((current, t));
        }
        (previous, current) = (current, next);
    }
    None
}
