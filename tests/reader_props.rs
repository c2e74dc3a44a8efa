//! Property tests of the scene readers on stable (the coverage-guided fuzz
//! targets in `fuzz/` need libFuzzer; see docs/reliability.md): the Mitsuba
//! XML loader, the OBJ reader and the PLY reader, on mutated copies of the
//! repository's scene and mesh files and on random bytes. Each input gives
//! an error or a valid scene (a checked mesh), never a panic.
//!
//! `PROPTEST_CASES` sets the cases per property (default 4096, under a second
//! in all with `--release`).

use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use vlf::mitsuba::{self, LoadOptions};
use vlf::scene::Mesh;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(4096)
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The repository's own files ending in `ext` under `dirs`, as seeds.
fn seeds(dirs: &[&str], ext: &str) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for dir in dirs {
        let mut files: Vec<PathBuf> = std::fs::read_dir(repo(dir))
            .unwrap_or_else(|e| panic!("{dir}: {e}"))
            .map(|e| e.expect("directory entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == ext))
            .collect();
        files.sort();
        out.extend(files.iter().map(|f| std::fs::read(f).expect("seed file")));
    }
    assert!(!out.is_empty(), "no .{ext} seeds in {dirs:?}");
    out
}

fn obj_seeds() -> &'static [Vec<u8>] {
    static S: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    S.get_or_init(|| seeds(&["tests/data/mitsuba", "fuzz/meshes"], "obj"))
}

fn ply_seeds() -> &'static [Vec<u8>] {
    static S: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    S.get_or_init(|| seeds(&["tests/data/mitsuba", "fuzz/meshes"], "ply"))
}

fn xml_seeds() -> &'static [Vec<u8>] {
    static S: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    S.get_or_init(|| {
        let mut s = seeds(
            &[
                "scenes",
                "tests/data/mitsuba",
                "tests/data/spectrum",
                "fuzz/meshes",
            ],
            "xml",
        );
        s.push(mitsuba::DEMO_XML.as_bytes().to_vec());
        s
    })
}

/// One edit of a byte string.
#[derive(Debug, Clone)]
enum Edit {
    /// Replace the byte at a position.
    Set(prop::sample::Index, u8),
    /// Insert bytes at a position.
    Insert(prop::sample::Index, Vec<u8>),
    /// Remove up to `n` bytes from a position.
    Remove(prop::sample::Index, usize),
    /// Copy up to `n` bytes from one position to another (repeats a line, a tag).
    Duplicate(prop::sample::Index, prop::sample::Index, usize),
    /// Cut the rest off at a position.
    Truncate(prop::sample::Index),
}

/// Bytes a reader is likely to react to: digits, signs, separators, the
/// names of its keywords, extreme numbers.
fn token() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        prop::collection::vec(any::<u8>(), 1..4),
        prop::sample::select(vec![
            "0",
            "1",
            "-1",
            "3",
            "4294967295",
            "2147483648",
            "1e39",
            "-1e39",
            "nan",
            "inf",
            " ",
            "\n",
            "/",
            "//",
            "v ",
            "vn ",
            "f ",
            "o ",
            "g ",
            "element ",
            "vertex ",
            "face ",
            "property ",
            "list ",
            "uchar ",
            "int ",
            "float ",
            "double ",
            "end_header\n",
            "\"",
            "<",
            ">",
            "/>",
            "$",
            "=",
            ",",
            "<shape type=\"obj\">",
            "<ref id=\"a\"/>",
            "id=\"a\"",
            "value=\"",
            "name=\"",
            "filename",
            "quad.obj",
            "quad_binary.ply",
            "include_part.xml",
            "to_world",
            "<include filename=\"include_part.xml\"/>",
            "<default name=\"reflect\" value=\"0.5\"/>",
            ":",
            "400:0.5, ",
            "830:1e30",
            "<spectrum name=\"reflectance\" value=\"",
            "<spectrum type=\"blackbody\" name=\"radiance\"><float name=\"temperature\" value=\"",
            "<spectrum type=\"regular\" name=\"radiance\">",
            "<string name=\"values\" value=\"",
            "<rfilter type=\"gaussian\"/>",
            "<integer name=\"max_depth\" value=\"",
        ])
        .prop_map(|s| s.as_bytes().to_vec()),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    let at = any::<prop::sample::Index>();
    prop_oneof![
        3 => (at.clone(), any::<u8>()).prop_map(|(a, b)| Edit::Set(a, b)),
        3 => (at.clone(), token()).prop_map(|(a, t)| Edit::Insert(a, t)),
        2 => (at.clone(), 1usize..16).prop_map(|(a, n)| Edit::Remove(a, n)),
        1 => (at.clone(), at.clone(), 1usize..64).prop_map(|(a, b, n)| Edit::Duplicate(a, b, n)),
        1 => at.prop_map(Edit::Truncate),
    ]
}

fn apply(mut b: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        let len = b.len();
        match e {
            Edit::Set(a, v) if len > 0 => {
                let i = a.index(len);
                b[i] = *v;
            }
            Edit::Insert(a, t) => {
                let i = a.index(len + 1);
                b.splice(i..i, t.iter().copied());
            }
            Edit::Remove(a, n) if len > 0 => {
                let i = a.index(len);
                b.drain(i..(i + n).min(len));
            }
            Edit::Duplicate(from, to, n) if len > 0 => {
                let i = from.index(len);
                let piece = b[i..(i + n).min(len)].to_vec();
                let j = to.index(len + 1);
                b.splice(j..j, piece);
            }
            Edit::Truncate(a) => b.truncate(a.index(len + 1)),
            _ => {}
        }
    }
    b
}

/// A seed (picked by `which`) with `edits` applied.
fn mutated(seeds: &[Vec<u8>], which: &prop::sample::Index, edits: &[Edit]) -> Vec<u8> {
    apply(seeds[which.index(seeds.len())].clone(), edits)
}

/// What a mesh reader returns must be what the loader relies on.
fn assert_checked(mesh: &Mesh) {
    let count = mesh.positions.len();
    assert!(!mesh.triangles.is_empty(), "a mesh without triangles");
    assert!(
        mesh.triangles
            .iter()
            .flatten()
            .all(|&v| (v as usize) < count),
        "a triangle refers to a vertex past the {count} vertices"
    );
    assert!(mesh.positions.iter().all(|p| p.is_finite()));
    if let Some(n) = &mesh.normals {
        assert_eq!(n.len(), count, "one normal per vertex");
        assert!(n.iter().all(|p| p.is_finite()));
    }
}

fn check_obj(bytes: &[u8]) {
    match mitsuba::read_obj(&mut &bytes[..]) {
        Ok(mesh) => assert_checked(&mesh),
        Err(e) => assert!(!e.is_empty()),
    }
}

fn check_ply(bytes: &[u8]) {
    match mitsuba::read_ply(&mut &bytes[..]) {
        Ok(mesh) => assert_checked(&mesh),
        Err(e) => assert!(!e.is_empty()),
    }
}

/// Loads `bytes` as a scene (strict and approximating) with relative paths
/// resolved in `fuzz/meshes`, whose OBJ, PLY and XML files the seeds name.
fn check_xml(bytes: &[u8]) {
    let xml = String::from_utf8_lossy(bytes);
    let base = repo("fuzz/meshes");
    for approximate in [false, true] {
        match mitsuba::load_str(
            &xml,
            "mutated.xml",
            &base,
            &LoadOptions {
                approximate,
                ..LoadOptions::default()
            },
        ) {
            Ok(loaded) => {
                loaded.scene.validate().expect("a loaded scene is valid");
            }
            Err(e) => assert!(!e.to_string().is_empty()),
        }
    }
}

/// Every seed itself reads (or fails) cleanly; the mesh seeds of
/// `fuzz/meshes` read into meshes.
#[test]
fn seeds_read() {
    for s in obj_seeds() {
        check_obj(s);
    }
    for s in ply_seeds() {
        check_ply(s);
    }
    for s in xml_seeds() {
        check_xml(s);
    }
    for f in [
        "quad.obj",
        "block.obj",
        "icosphere.obj",
        "quad_normals.ply",
        "quad_binary.ply",
        "quad_big_endian.ply",
    ] {
        let bytes = std::fs::read(repo("fuzz/meshes").join(f)).expect("mesh");
        let mesh = if f.ends_with(".obj") {
            mitsuba::read_obj(&mut &bytes[..])
        } else {
            mitsuba::read_ply(&mut &bytes[..])
        };
        assert_checked(&mesh.unwrap_or_else(|e| panic!("{f}: {e}")));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    /// A mutated OBJ file reads into a checked mesh or an error.
    #[test]
    fn mutated_obj_never_panics(
        which in any::<prop::sample::Index>(),
        edits in prop::collection::vec(edit(), 1..8),
    ) {
        check_obj(&mutated(obj_seeds(), &which, &edits));
    }

    /// A mutated PLY file (ASCII, binary little or big endian) reads into a
    /// checked mesh or an error.
    #[test]
    fn mutated_ply_never_panics(
        which in any::<prop::sample::Index>(),
        edits in prop::collection::vec(edit(), 1..8),
    ) {
        check_ply(&mutated(ply_seeds(), &which, &edits));
    }

    /// A mutated scene loads into a valid scene or an error at a place.
    #[test]
    fn mutated_xml_never_panics(
        which in any::<prop::sample::Index>(),
        edits in prop::collection::vec(edit(), 1..8),
    ) {
        check_xml(&mutated(xml_seeds(), &which, &edits));
    }

    /// Random bytes, and random bytes after a valid start, are refused or read.
    #[test]
    fn random_bytes_never_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..512),
        start in prop::sample::select(vec![
            "", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "ply\nformat ascii 1.0\n",
            "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
            "<scene version=\"3.0.0\">",
        ]),
    ) {
        let mut b = start.as_bytes().to_vec();
        b.extend_from_slice(&bytes);
        check_obj(&b);
        check_ply(&b);
        check_xml(&b);
    }
}
