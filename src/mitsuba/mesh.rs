//! Mesh sources for the Mitsuba loader: OBJ and PLY files, and the tessellated
//! built-in shapes (`cube`, `disk`, `cylinder`), all in object space.
//!
//! Placing meshes in the world (transforms, `flip_normals`) is the parent's job.

use crate::scene::Mesh;
use glam::{Vec2, Vec3};
use ply_rs_bw::ply::{DefaultElement, Payload, Property};
use std::io::Read;
use std::path::Path;

/// Segments around a tessellated disk or cylinder.
pub(super) const SEGMENTS: u32 = 128;

/// Reads an OBJ file; all its objects and groups become one mesh. With it,
/// its per-vertex uvs (empty if it has none).
pub(super) fn load_obj(path: &Path) -> Result<(Mesh, Vec<Vec2>), String> {
    let mut file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    read_obj_uv(&mut file)
}

/// Reads an OBJ mesh from `reader` (the bytes of a file); all its objects and
/// groups become one mesh, in object space. `mtllib` lines are not followed
/// (materials come from the scene). The error says what is wrong, without
/// the file's name.
pub fn read_obj(reader: &mut impl Read) -> Result<Mesh, String> {
    read_obj_uv(reader).map(|(mesh, _)| mesh)
}

/// [`read_obj`], with the per-vertex uvs of the `vt` lines (empty if there
/// are none), `v` turned into `1 - v` as Mitsuba's OBJ reader turns it (an
/// object without `vt` among others gets uv 0).
pub fn read_obj_uv(reader: &mut impl Read) -> Result<(Mesh, Vec<Vec2>), String> {
    let options = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut bytes = Vec::new();
    reader
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read: {e}"))?;
    check_face_indices(&bytes)?;
    let no_materials = |_: &Path| Ok((Vec::new(), Default::default()));
    let (models, _materials) = tobj::load_obj_buf(&mut &bytes[..], &options, no_materials)
        .map_err(|e| format!("not a valid OBJ file: {e}"))?;
    let mut mesh = Mesh {
        positions: Vec::new(),
        normals: Some(Vec::new()),
        triangles: Vec::new(),
    };
    let mut uvs = Vec::new();
    let textured = models.iter().any(|m| !m.mesh.texcoords.is_empty());
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        let count = m.positions.len() / 3;
        if m.positions.len() % 3 != 0 || m.indices.len() % 3 != 0 {
            return Err(format!(
                "object '{}' has malformed vertex or face data",
                model.name
            ));
        }
        mesh.positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        if textured {
            if m.texcoords.len() == 2 * count {
                uvs.extend(
                    m.texcoords
                        .chunks_exact(2)
                        .map(|t| Vec2::new(t[0], 1.0 - t[1])),
                );
            } else {
                uvs.resize(uvs.len() + count, Vec2::ZERO);
            }
        }
        if m.normals.len() == m.positions.len() {
            if let Some(n) = mesh.normals.as_mut() {
                n.extend(
                    m.normals
                        .chunks_exact(3)
                        .map(|p| Vec3::new(p[0], p[1], p[2])),
                );
            }
        } else {
            mesh.normals = None;
        }
        for tri in m.indices.chunks_exact(3) {
            if let Some(&bad) = tri.iter().find(|&&i| i as usize >= count) {
                return Err(format!(
                    "object '{}': a face refers to vertex {} but there are only {count} vertices",
                    model.name,
                    bad + 1
                ));
            }
            mesh.triangles
                .push([base + tri[0], base + tri[1], base + tri[2]]);
        }
    }
    check(&mesh)?;
    if !uvs.iter().all(|uv| uv.is_finite()) {
        return Err("a texture coordinate is not finite".into());
    }
    Ok((mesh, uvs))
}

/// Refuses the face indices whose arithmetic overflows in `tobj` (a panic in
/// a debug build, a wrong vertex in a release one): a relative (negative)
/// index reaching before the first position, texture coordinate or normal,
/// or an index past `u32`. `tobj` reports every other bad index itself.
/// Lines are split and keyed as `tobj` splits and keys them.
fn check_face_indices(bytes: &[u8]) -> Result<(), String> {
    const KINDS: [(&str, &str); 3] = [
        ("vertex", "vertices"),
        ("texture coordinate", "texture coordinates"),
        ("normal", "normals"),
    ];
    // Positions, texture coordinates and normals so far.
    let mut counts = [0i64; 3];
    for (n, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let Ok(line) = std::str::from_utf8(line) else {
            continue;
        };
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => counts[0] += 1,
            Some("vt") => counts[1] += 1,
            Some("vn") => counts[2] += 1,
            Some("f") | Some("l") => {
                for word in words {
                    for (k, part) in word.split('/').enumerate().take(3) {
                        let Ok(i) = part.parse::<i64>() else {
                            continue;
                        };
                        if i < -counts[k] || i > u32::MAX as i64 {
                            let (kind, kinds) = KINDS[k];
                            return Err(format!(
                                "not a valid OBJ file: line {}: {kind} index {i} is out of \
                                 range ({} {kinds} before it)",
                                n + 1,
                                counts[k]
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Reads an ASCII or binary PLY file (`vertex` x/y/z[/nx/ny/nz], `face` vertex_indices).
pub(super) fn load_ply(path: &Path) -> Result<(Mesh, Vec<Vec2>), String> {
    let mut file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    read_ply_uv(&mut file)
}

/// Reads an ASCII or binary PLY mesh from `reader` (the bytes of a file):
/// `vertex` x/y/z[/nx/ny/nz] and `face` vertex_indices, in object space.
/// The error says what is wrong, without the file's name.
pub fn read_ply(reader: &mut impl Read) -> Result<Mesh, String> {
    read_ply_uv(reader).map(|(mesh, _)| mesh)
}

/// [`read_ply`], with the per-vertex uvs of the `u`, `v` (or `s`, `t`, or
/// `texture_u`, `texture_v`) vertex properties, as Mitsuba reads them (no
/// flip); empty if the vertices have none.
pub fn read_ply_uv(reader: &mut impl Read) -> Result<(Mesh, Vec<Vec2>), String> {
    let payload = read_ply_payload(reader)?;
    let vertices = payload.get("vertex").ok_or("has no 'vertex' element")?;
    let (positions, normals, uvs) = ply_vertices(vertices)?;
    let faces = payload.get("face").ok_or("has no 'face' element")?;
    let triangles = ply_triangles(faces, positions.len())?;
    let mesh = Mesh {
        positions,
        normals,
        triangles,
    };
    check(&mesh)?;
    Ok((mesh, uvs.unwrap_or_default()))
}

/// The elements of a PLY file, refusing binary elements without properties.
fn read_ply_payload(reader: &mut impl Read) -> Result<Payload<DefaultElement>, String> {
    use ply_rs_bw::parser::{Parser, Reader};
    use ply_rs_bw::ply::Encoding;
    let invalid = |e: ply_rs_bw::parser::ParseError| format!("not a valid PLY file: {e}");
    let parser = Parser::<DefaultElement>::new();
    let mut reader = Reader::new(std::io::BufReader::new(reader));
    let header = parser.read_header(&mut reader).map_err(invalid)?;
    // A binary element without properties takes no bytes: nothing in the
    // file bounds its count, and reading a count of billions never ends.
    if header.encoding != Encoding::Ascii {
        if let Some(e) = header
            .elements
            .values()
            .find(|e| e.count > 0 && e.properties.is_empty())
        {
            return Err(format!(
                "not a valid PLY file: element '{}' has {} entries but no properties",
                e.name, e.count
            ));
        }
    }
    parser.read_payload(&mut reader, &header).map_err(invalid)
}

/// A numeric PLY property as `f32`; `None` if absent or a list.
fn ply_scalar(p: Option<&Property>) -> Option<f32> {
    Some(match p? {
        Property::Float(v) => *v,
        Property::Double(v) => *v as f32,
        Property::Char(v) => *v as f32,
        Property::UChar(v) => *v as f32,
        Property::Short(v) => *v as f32,
        Property::UShort(v) => *v as f32,
        Property::Int(v) => *v as f32,
        Property::UInt(v) => *v as f32,
        _ => return None,
    })
}

/// Vertex positions, and per-vertex normals and uvs (`None` unless every vertex has them).
type PlyVertices = (Vec<Vec3>, Option<Vec<Vec3>>, Option<Vec<Vec2>>);

/// The positions of PLY vertices, and their normals and uvs if every vertex has them.
fn ply_vertices(vertices: &[DefaultElement]) -> Result<PlyVertices, String> {
    let mut positions = Vec::with_capacity(vertices.len());
    let mut normals = Some(Vec::with_capacity(vertices.len()));
    let mut uvs = Some(Vec::with_capacity(vertices.len()));
    for (i, v) in vertices.iter().enumerate() {
        let uv = [("u", "v"), ("s", "t"), ("texture_u", "texture_v")]
            .iter()
            .find_map(|(a, b)| Some(Vec2::new(ply_scalar(v.get(*a))?, ply_scalar(v.get(*b))?)));
        match (uv, uvs.as_mut()) {
            (Some(uv), Some(list)) if uv.is_finite() => list.push(uv),
            (Some(_), Some(_)) => return Err(format!("vertex {i} has a non-finite uv")),
            _ => uvs = None,
        }
        let p = match (
            ply_scalar(v.get("x")),
            ply_scalar(v.get("y")),
            ply_scalar(v.get("z")),
        ) {
            (Some(x), Some(y), Some(z)) => Vec3::new(x, y, z),
            _ => return Err(format!("vertex {i} lacks numeric x, y, z")),
        };
        positions.push(p);
        match (
            ply_scalar(v.get("nx")),
            ply_scalar(v.get("ny")),
            ply_scalar(v.get("nz")),
        ) {
            (Some(x), Some(y), Some(z)) => {
                if let Some(n) = normals.as_mut() {
                    n.push(Vec3::new(x, y, z))
                }
            }
            _ => normals = None,
        }
    }
    Ok((positions, normals, uvs))
}

/// The triangles of PLY faces (polygons fanned from their first vertex), checked
/// against the `count` of vertices.
fn ply_triangles(faces: &[DefaultElement], count: usize) -> Result<Vec<[u32; 3]>, String> {
    let mut triangles = Vec::with_capacity(faces.len());
    for (f, face) in faces.iter().enumerate() {
        let list = face
            .get("vertex_indices")
            .or_else(|| face.get("vertex_index"));
        let idx: Vec<i64> = match list {
            Some(Property::ListChar(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListUChar(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListShort(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListUShort(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListInt(v)) => v.iter().map(|&i| i as i64).collect(),
            Some(Property::ListUInt(v)) => v.iter().map(|&i| i as i64).collect(),
            _ => return Err(format!("face {f} has no integer 'vertex_indices' list")),
        };
        if idx.len() < 3 {
            return Err(format!(
                "face {f} has {} vertices (needs at least 3)",
                idx.len()
            ));
        }
        if let Some(&bad) = idx.iter().find(|&&i| i < 0 || i as usize >= count) {
            return Err(format!(
                "face {f} refers to vertex {bad} but there are only {count} vertices"
            ));
        }
        for k in 1..idx.len() - 1 {
            triangles.push([idx[0] as u32, idx[k] as u32, idx[k + 1] as u32]);
        }
    }
    Ok(triangles)
}

/// Rejects empty meshes, non-finite data and out-of-range indices.
pub(super) fn check(mesh: &Mesh) -> Result<(), String> {
    if mesh.triangles.is_empty() {
        return Err("contains no triangles".into());
    }
    if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(format!(
            "vertex {} ({}) is not finite",
            i + 1,
            mesh.positions[i]
        ));
    }
    if let Some(n) = &mesh.normals {
        if let Some(i) = n.iter().position(|p| !p.is_finite()) {
            return Err(format!("normal of vertex {} is not finite", i + 1));
        }
    }
    let count = mesh.positions.len() as u32;
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if let Some(&bad) = tri.iter().find(|&&v| v >= count) {
            return Err(format!(
                "triangle {t} refers to vertex {bad} but there are only {count} vertices"
            ));
        }
    }
    Ok(())
}

/// Whether triangle `t` has (numerically) zero area, by the same test as `Scene::new`.
pub(super) fn is_degenerate(mesh: &Mesh, t: usize) -> bool {
    let [a, b, c] = mesh.corners(t);
    let n = (b - a).cross(c - a);
    let scale = (b - a).length_squared().max((c - a).length_squared());
    n.length_squared() <= 1e-14 * scale * scale || scale == 0.0
}

/// Mitsuba's `cube`: [-1, 1]^3, 24 vertices with per-face normals, outward winding.
pub(super) fn cube() -> Mesh {
    let mut positions = Vec::with_capacity(24);
    let mut normals = Vec::with_capacity(24);
    let mut triangles = Vec::with_capacity(12);
    for axis in 0..3 {
        for sign in [1.0f32, -1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let mut u = Vec3::ZERO;
            let mut v = Vec3::ZERO;
            u[(axis + 1) % 3] = 1.0;
            v[(axis + 2) % 3] = 1.0;
            if sign < 0.0 {
                std::mem::swap(&mut u, &mut v);
            }
            let base = positions.len() as u32;
            for p in [n - u - v, n + u - v, n + u + v, n - u + v] {
                positions.push(p);
                normals.push(n);
            }
            triangles.push([base, base + 1, base + 2]);
            triangles.push([base, base + 2, base + 3]);
        }
    }
    Mesh {
        positions,
        normals: Some(normals),
        triangles,
    }
}

/// The uvs of [`cube`]'s vertices, as Mitsuba's `cube` has them: per face
/// an affine map of the two coordinates across it (checked against
/// Mitsuba 3's cube vertex by vertex).
pub(super) fn cube_uvs() -> Vec<Vec2> {
    let cube = cube();
    let normals = cube.normals.as_ref().expect("the cube has normals");
    let half = |c: f32| 0.5 * (c + 1.0);
    cube.positions
        .iter()
        .zip(normals)
        .map(|(p, n)| match (n.x as i32, n.y as i32, n.z as i32) {
            (1, _, _) => Vec2::new(half(p.y), half(-p.z)),
            (-1, _, _) => Vec2::new(half(p.y), half(p.z)),
            (_, 1, _) => Vec2::new(half(-p.x), half(-p.z)),
            (_, -1, _) => Vec2::new(half(p.z), half(p.x)),
            (_, _, 1) => Vec2::new(half(p.y), half(p.x)),
            _ => Vec2::new(half(-p.y), half(p.x)),
        })
        .collect()
}

/// Mitsuba's `disk`: the unit disk at z = 0 facing +z, as a fan of `SEGMENTS` triangles.
pub(super) fn disk() -> Mesh {
    let mut positions = vec![Vec3::ZERO];
    for i in 0..SEGMENTS {
        let a = i as f32 / SEGMENTS as f32 * std::f32::consts::TAU;
        positions.push(Vec3::new(a.cos(), a.sin(), 0.0));
    }
    let triangles = (0..SEGMENTS)
        .map(|i| [0, i + 1, (i + 1) % SEGMENTS + 1])
        .collect();
    let normals = vec![Vec3::Z; positions.len()];
    Mesh {
        positions,
        normals: Some(normals),
        triangles,
    }
}

/// Mitsuba's `cylinder` in its local frame: radius 1, z in [0, 1], open ends, outward.
pub(super) fn cylinder() -> Mesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for i in 0..SEGMENTS {
        let a = i as f32 / SEGMENTS as f32 * std::f32::consts::TAU;
        let n = Vec3::new(a.cos(), a.sin(), 0.0);
        positions.push(n);
        positions.push(n + Vec3::Z);
        normals.push(n);
        normals.push(n);
    }
    let mut triangles = Vec::new();
    for i in 0..SEGMENTS {
        let j = (i + 1) % SEGMENTS;
        let (a0, b0, a1, b1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
        triangles.push([a0, a1, b1]);
        triangles.push([a0, b1, b0]);
    }
    Mesh {
        positions,
        normals: Some(normals),
        triangles,
    }
}
