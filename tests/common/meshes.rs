//! Meshes the integration tests build scenes from.

// Each test crate compiles these helpers and uses only some of them.
#![allow(dead_code)]

use glam::{Mat3, Vec3};
use vlf::scene::Mesh;

/// A box of 8 shared vertices and 12 triangles (no normals given, so smooth
/// normals are computed across its sharp edges, as Mitsuba does for such
/// an OBJ), tilted by `tilt` about x and then turned by `turn` about y
/// (radians), so that the eye sees faces meet at edges.
pub fn shared_vertex_box(center: Vec3, half: f32, turn: f32, tilt: f32) -> Mesh {
    let rotate = Mat3::from_rotation_y(turn) * Mat3::from_rotation_x(tilt);
    let positions = (0..8)
        .map(|i| {
            let corner = Vec3::new(
                if i & 1 != 0 { half } else { -half },
                if i & 2 != 0 { half } else { -half },
                if i & 4 != 0 { half } else { -half },
            );
            center + rotate * corner
        })
        .collect();
    // Outward winding, two triangles a face.
    let faces = [
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
    ];
    let triangles = faces
        .iter()
        .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
        .collect();
    smooth(positions, triangles)
}

/// A torus of `rings x segments` quads (two triangles each), major radius
/// `big`, minor `small`, around the y axis at `center`, with shared
/// vertices and no normals.
pub fn torus(center: Vec3, big: f32, small: f32, rings: u32, segments: u32) -> Mesh {
    let tau = std::f32::consts::TAU;
    let mut positions = Vec::new();
    for i in 0..rings {
        let a = tau * i as f32 / rings as f32;
        for j in 0..segments {
            let b = tau * j as f32 / segments as f32;
            let r = big + small * b.cos();
            positions.push(center + Vec3::new(r * a.cos(), small * b.sin(), r * a.sin()));
        }
    }
    let index = |i: u32, j: u32| (i % rings) * segments + (j % segments);
    let mut triangles = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (p, q, r, s) = (
                index(i, j),
                index(i + 1, j),
                index(i + 1, j + 1),
                index(i, j + 1),
            );
            // Outward winding.
            triangles.push([p, s, r]);
            triangles.push([p, r, q]);
        }
    }
    smooth(positions, triangles)
}

/// The mesh of `positions` and `triangles` with normals computed smooth
/// across its shared vertices.
fn smooth(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Mesh {
    let mut mesh = Mesh {
        positions,
        normals: None,
        triangles,
    };
    mesh.compute_smooth_normals();
    mesh
}
