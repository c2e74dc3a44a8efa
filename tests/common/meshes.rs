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
    let mut mesh = Mesh {
        positions,
        normals: None,
        triangles,
    };
    mesh.compute_smooth_normals();
    mesh
}
