//! The field file: round trip, determinism across thread counts, and damaged,
//! truncated or foreign files reported as such.

mod common;

use vlf::build::{build_field, BuildHooks};
use vlf::field::FieldParams;
use vlf::fieldfile::{FieldFileError, LightField};
use vlf::propagate::{PropagationParams, Transport};

fn build_demo(n: u32, m: u32, transport: Transport) -> LightField {
    build_field(
        &vlf::mitsuba::demo_scene(),
        "demo",
        FieldParams { n, m },
        &PropagationParams {
            transport,
            ..PropagationParams::default()
        },
        &mut BuildHooks {
            phase: &mut |_, _| {},
            tick: &|_| {},
            cycle: &mut |_| {},
        },
    )
}

fn bytes_of(field: &LightField, dir: &std::path::Path, name: &str) -> Vec<u8> {
    let path = dir.join(name);
    field.save(&path).expect("save");
    std::fs::read(&path).expect("read back")
}

#[test]
fn same_bytes_for_one_and_two_threads() {
    let dir = tempfile::tempdir().expect("tempdir");
    for transport in [Transport::Smooth, Transport::Paper] {
        let mut images = Vec::new();
        let mut files = Vec::new();
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let mut field = pool.install(|| build_demo(48, 5, transport));
            field.build.clear_timings();
            files.push(bytes_of(&field, dir.path(), &format!("t{threads}.vlf")));
            let view = field.views[0].clone();
            images.push(pool.install(|| {
                vlf::render::render(&field, &view, &vlf::render::RenderSettings::default())
            }));
        }
        assert!(
            files[0] == files[1],
            "{transport:?}: field bytes differ between 1 and 2 threads"
        );
        assert!(
            images[0] == images[1],
            "{transport:?}: images differ between 1 and 2 threads"
        );
    }
}

#[test]
fn round_trip_and_damage() {
    let dir = tempfile::tempdir().expect("tempdir");
    let field = build_demo(32, 4, Transport::Smooth);
    let bytes = bytes_of(&field, dir.path(), "a.vlf");
    let loaded = LightField::from_bytes(&bytes, "a.vlf").expect("loads");
    assert_eq!(
        bytes_of(&loaded, dir.path(), "b.vlf"),
        bytes,
        "a loaded field saves to the same bytes"
    );
    assert_eq!(loaded.views, field.views);

    // Truncated anywhere: reported as damaged, never half-read.
    for cut in [bytes.len() - 1, bytes.len() / 2, 20] {
        match LightField::from_bytes(&bytes[..cut], "cut.vlf") {
            Err(FieldFileError::Damaged { path, .. }) => assert_eq!(path, "cut.vlf"),
            other => panic!("truncated at {cut}: {other:?}"),
        }
    }
    // One flipped bit in the middle: checksum mismatch.
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    let err = LightField::from_bytes(&flipped, "bit.vlf")
        .unwrap_err()
        .to_string();
    assert!(err.contains("bit.vlf") && err.contains("checksum"), "{err}");
    // Foreign file.
    let err = LightField::from_bytes(b"\x89PNG\r\n\x1a\n0000000000000000", "x.png").unwrap_err();
    assert!(matches!(err, FieldFileError::Foreign { .. }), "{err}");
    // Another version.
    let mut other = bytes.clone();
    other[8] = 99;
    let err = LightField::from_bytes(&other, "v.vlf")
        .unwrap_err()
        .to_string();
    assert!(err.contains("version 99"), "{err}");
}

/// A loaded field equals the field that was saved, part by part.
#[test]
fn loaded_field_equals_the_saved_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let field = build_demo(32, 4, Transport::Smooth);
    let path = dir.path().join("f.vlf");
    field.save(&path).expect("save");
    let loaded = LightField::load(&path).expect("loads");
    let (a, b) = (&field.geometry, &loaded.geometry);
    assert_eq!(a.params, b.params);
    assert_eq!(a.grid, b.grid);
    assert_eq!(a.primitives, b.primitives);
    assert_eq!(a.materials, b.materials);
    assert_eq!(a.subfields.len(), b.subfields.len());
    for (k, (x, y)) in a.subfields.iter().zip(&b.subfields).enumerate() {
        assert!(x == y, "subfield {k} differs");
    }
    assert!(a.elements == b.elements, "elements differ");
    assert_eq!(a.surfaces, b.surfaces);
    assert_eq!(a.planes, b.planes);
    assert_eq!(a.element_directions, b.element_directions);
    assert_eq!(a.spheres, b.spheres);
    assert!(a.mesh == b.mesh, "mesh records differ");
    assert_eq!(a.emitters, b.emitters);
    assert!(field.radiance == loaded.radiance, "radiance differs");
    assert_eq!(field.views, loaded.views);
    assert_eq!(field.build, loaded.build);
    let settings = vlf::render::RenderSettings::default();
    let view = small_view(&field);
    assert!(
        vlf::render::render(&field, &view, &settings)
            == vlf::render::render(&loaded, &view, &settings),
        "the loaded field renders another image"
    );
}

fn small_view(field: &LightField) -> vlf::scene::View {
    let mut view = field.views[0].clone();
    view.width = 24;
    view.height = 18;
    view
}

/// Crafting damaged field files that still carry a valid checksum.
mod craft {
    use std::ops::Range;

    /// Where the parts of a saved field lie in its bytes.
    pub struct Layout {
        pub json: Range<usize>,
        pub materials: usize,
        pub prims: usize,
        pub prim_count: u32,
        pub views: usize,
        pub subfields: Vec<Sub>,
        pub elements: usize,
        pub element_count: u32,
    }

    /// One subfield's record: its head (`i0`, `j0`, `cols`, `rows`, `len`,
    /// size) and compressed blob.
    pub struct Sub {
        pub head: usize,
        pub cols: u32,
        pub rows: u32,
        pub len: u32,
        pub blob: Range<usize>,
    }

    pub fn u32_at(b: &[u8], at: usize) -> u32 {
        u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
    }

    pub fn put_u32(b: &mut [u8], at: usize, v: u32) {
        b[at..at + 4].copy_from_slice(&v.to_le_bytes());
    }

    pub fn put_f32(b: &mut [u8], at: usize, v: f32) {
        put_u32(b, at, v.to_bits());
    }

    pub fn layout(b: &[u8]) -> Layout {
        let json_len = u32_at(b, 16) as usize;
        let json = 20..20 + json_len;
        let materials = json.end;
        // Per material 40 bytes, then its coat's kind and values (format 4).
        let mut at = materials + 4;
        for _ in 0..u32_at(b, materials) {
            at += 44 + [0, 4, 24][u32_at(b, at + 40) as usize];
        }
        let prims = at;
        let prim_count = u32_at(b, at);
        at += 4;
        for _ in 0..prim_count {
            at += 12 + [16, 36, 72][u32_at(b, at + 8) as usize];
        }
        let views = at;
        at += 4;
        for _ in 0..u32_at(b, views) {
            at += 64 + u32_at(b, at) as usize;
        }
        let count = u32_at(b, at);
        at += 4;
        let mut subfields = Vec::new();
        for _ in 0..count {
            let size = u32_at(b, at + 20) as usize;
            subfields.push(Sub {
                head: at,
                cols: u32_at(b, at + 8),
                rows: u32_at(b, at + 12),
                len: u32_at(b, at + 16),
                blob: at + 24..at + 24 + size,
            });
            at += 24 + size;
        }
        Layout {
            json,
            materials,
            prims,
            prim_count,
            views,
            subfields,
            elements: at,
            element_count: u32_at(b, at),
        }
    }

    pub use crate::common::field_bytes::restamp;

    /// The bytes with `range` replaced by `with`, restamped.
    pub fn splice(b: &[u8], range: Range<usize>, with: &[u8]) -> Vec<u8> {
        let mut out = b[..range.start].to_vec();
        out.extend_from_slice(with);
        out.extend_from_slice(&b[range.end..]);
        restamp(out)
    }

    /// The decoded (decompressed) encoding of subfield `k`.
    pub fn raw(b: &[u8], sub: &Sub) -> Vec<u8> {
        zstd::bulk::decompress(&b[sub.blob.clone()], 1 << 28).unwrap()
    }

    /// The field with subfield `sub`'s encoding replaced by `raw`, compressed.
    pub fn with_raw(b: &[u8], sub: &Sub, raw: &[u8]) -> Vec<u8> {
        let blob = zstd::bulk::compress(raw, 1).unwrap();
        let mut record = b[sub.head..sub.head + 20].to_vec();
        record.extend_from_slice(&(blob.len() as u32).to_le_bytes());
        record.extend_from_slice(&blob);
        splice(b, sub.head..sub.blob.end, &record)
    }

    /// Offsets of the parts of a subfield's encoding.
    pub struct RawParts {
        pub counts: Range<usize>,
        pub wide: bool,
        pub palette: Range<usize>,
        pub index_width: usize,
        pub elements: Range<usize>,
    }

    pub fn raw_parts(raw: &[u8], sub: &Sub) -> RawParts {
        let wide = raw[0] != 0;
        let cells = (sub.cols * sub.rows) as usize;
        let len = sub.len as usize;
        let counts = 1..1 + cells * if wide { 4 } else { 1 };
        let p = counts.end + 2 * len;
        let palette_len = u32_at(raw, p) as usize;
        let palette = p + 4..p + 4 + 4 * palette_len;
        let index_width = match palette_len {
            0..=256 => 1,
            257..=65536 => 2,
            _ => 4,
        };
        let e = palette.end + index_width * len;
        RawParts {
            counts,
            wide,
            palette,
            index_width,
            elements: e..e + 4 * len,
        }
    }
}

/// The bytes of a small saved demo field, built once.
fn saved_field() -> &'static [u8] {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| {
        let dir = tempfile::tempdir().expect("tempdir");
        bytes_of(&build_demo(24, 3, Transport::Smooth), dir.path(), "s.vlf")
    })
}

/// Loading `bytes` fails as damaged, naming the file and `what`.
fn assert_damaged(bytes: &[u8], what: &str) {
    match LightField::from_bytes(bytes, "crafted.vlf") {
        Err(FieldFileError::Damaged { path, problem }) => {
            assert_eq!(path, "crafted.vlf");
            assert!(problem.contains(what), "{problem:?} does not say {what:?}");
        }
        Err(other) => panic!("expected damage ({what}), got {other}"),
        Ok(_) => panic!("a crafted file ({what}) loaded"),
    }
}

/// The subfield holding the most T-intersections.
fn fullest(layout: &craft::Layout) -> &craft::Sub {
    layout
        .subfields
        .iter()
        .max_by_key(|s| s.len)
        .expect("subfields")
}

#[test]
fn crafted_files_restamped_still_load() {
    // The tools below change nothing by themselves.
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    assert_eq!(craft::restamp(bytes.to_vec()), bytes);
    let sub = fullest(&layout);
    let again = craft::with_raw(bytes, sub, &craft::raw(bytes, sub));
    LightField::from_bytes(&again, "again.vlf").expect("re-compressed subfield loads");
    // Elements, then the textures section (its length and, without
    // textures, three zero counts), the lights section (its length and,
    // without lights, a zero count and a zero environment kind), then the
    // trailer.
    assert_eq!(
        layout.elements + 4 + 48 * layout.element_count as usize + 4 + 12 + 4 + 8 + 16,
        bytes.len()
    );
}

#[test]
fn palette_primitive_past_the_primitives() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let sub = fullest(&layout);
    let mut raw = craft::raw(bytes, sub);
    let parts = craft::raw_parts(&raw, sub);
    let last = parts.palette.end - 4;
    let same = craft::u32_at(&raw, last) & (1 << 31);
    craft::put_u32(&mut raw, last, layout.prim_count | same);
    assert_damaged(&craft::with_raw(bytes, sub, &raw), "primitive");
}

#[test]
fn palette_index_past_the_palette() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let sub = fullest(&layout);
    let mut raw = craft::raw(bytes, sub);
    let parts = craft::raw_parts(&raw, sub);
    assert_eq!(parts.index_width, 1);
    raw[parts.elements.start - 1] = 255;
    assert_damaged(&craft::with_raw(bytes, sub, &raw), "palette");
}

#[test]
fn element_link_past_the_elements() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let sub = fullest(&layout);
    let mut raw = craft::raw(bytes, sub);
    let parts = craft::raw_parts(&raw, sub);
    // The first T-intersection has no predictor: its delta is its link.
    craft::put_u32(&mut raw, parts.elements.start, layout.element_count);
    assert_damaged(&craft::with_raw(bytes, sub, &raw), "element");
}

#[test]
fn ray_counts_that_overrun_the_subfield() {
    // The file stores per-ray counts: ray offsets are their running sum, so
    // a count too large is what a decreasing or overrunning offset becomes.
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let sub = fullest(&layout);
    let mut raw = craft::raw(bytes, sub);
    let parts = craft::raw_parts(&raw, sub);
    assert!(!parts.wide);
    raw[parts.counts.start] = raw[parts.counts.start].wrapping_add(1);
    assert_damaged(&craft::with_raw(bytes, sub, &raw), "ray counts");
}

#[test]
fn wrong_depth_order_in_a_ray() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let sub = fullest(&layout);
    let mut raw = craft::raw(bytes, sub);
    let parts = craft::raw_parts(&raw, sub);
    // The first ray holding two or more: its second depth below its first.
    let first = (0..sub.cols * sub.rows)
        .position(|r| raw[parts.counts.start + r as usize] >= 2)
        .expect("a ray with two T-intersections");
    let t: usize = raw[parts.counts.start..parts.counts.start + first]
        .iter()
        .map(|&c| c as usize)
        .sum();
    // Its second T-intersection is predicted by its first (the ray to the
    // left holds fewer): a delta of -1 puts it one level above the first.
    let at = parts.counts.end + 2 * (t + 1);
    raw[at..at + 2].copy_from_slice(&u16::MAX.to_le_bytes());
    assert_damaged(&craft::with_raw(bytes, sub, &raw), "depth");
}

#[test]
fn rectangle_outside_the_grid() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let mut b = bytes.to_vec();
    craft::put_u32(&mut b, layout.subfields[0].head, 24);
    assert_damaged(&craft::restamp(b.clone()), "rectangle");
    craft::put_u32(&mut b, layout.subfields[0].head, u32::MAX - 3);
    assert_damaged(&craft::restamp(b), "rectangle");
}

#[test]
fn element_ids_past_their_arrays() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let e = layout.elements + 4;
    let n = layout.element_count as usize;
    let subfield = craft::u32_at(bytes, e) as usize;
    let sub_len = layout.subfields[subfield].len;
    for (at, value, what) in [
        (e, layout.subfields.len() as u32, "subfield"),
        (e + 4 * n, sub_len, "T-intersection"),
        (e + 8 * n, layout.prim_count, "primitive"),
        (e + 8 * n, u32::MAX, "primitive"),
    ] {
        let mut b = bytes.to_vec();
        craft::put_u32(&mut b, at, value);
        assert_damaged(&craft::restamp(b), what);
    }
}

#[test]
fn element_off_its_t_intersection() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let triples = layout.elements + 4 + 12 * layout.element_count as usize;
    for (offset, value) in [(0, f32::NAN), (4, 1e30), (24, f32::INFINITY)] {
        let mut b = bytes.to_vec();
        craft::put_f32(&mut b, triples + offset, value);
        assert_damaged(&craft::restamp(b), "element 0");
    }
}

#[test]
fn bad_views() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let name_len = craft::u32_at(bytes, layout.views + 4) as usize;
    let v = layout.views + 8 + name_len;
    // origin 0, forward 12, up 24, fov 36, axis 40, width 44, height 48,
    // aperture 52, focus 56.
    for (offset, value) in [
        (12, 0),
        (36, 0f32.to_bits()),
        (36, f32::NAN.to_bits()),
        (44, 0),
        (48, 1 << 20),
        (52, (-1f32).to_bits()),
        (56, f32::INFINITY.to_bits()),
    ] {
        let mut b = bytes.to_vec();
        craft::put_u32(&mut b, v + offset, value);
        if offset == 12 {
            // forward = (0, 0, 0)
            for c in 0..3 {
                craft::put_u32(&mut b, v + 12 + 4 * c, 0);
            }
        }
        assert_damaged(&craft::restamp(b), "view 0");
    }
}

#[test]
fn bad_materials_and_primitives() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let mut b = bytes.to_vec();
    craft::put_f32(&mut b, layout.materials + 4, 2.0); // kd.x of object 0
    assert_damaged(&craft::restamp(b), "material 0");
    // Object 0's coat (format 4): an unknown kind, a dielectric of index
    // <= 0, a conductor of negative extinction.
    let coat = layout.materials + 4 + 40;
    let mut b = bytes.to_vec();
    craft::put_u32(&mut b, coat, 7);
    assert_damaged(&craft::restamp(b), "material 0: unknown coat kind 7");
    let words = |w: &[u32]| w.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>();
    let b = craft::splice(bytes, coat..coat + 4, &words(&[1, (-1.5f32).to_bits()]));
    assert_damaged(&b, "material 0: coat index eta -1.5");
    let mut conductor = vec![2];
    conductor.extend([0.2f32, 0.9, 1.1, 3.9, -2.0, 2.1].map(f32::to_bits));
    let b = craft::splice(bytes, coat..coat + 4, &words(&conductor));
    assert_damaged(&b, "material 0: conductor k");
    let b = craft::splice(bytes, coat..coat + 4, &words(&[1, 1.5f32.to_bits()]));
    let field = vlf::fieldfile::LightField::from_bytes(&b, "coated.vlf").expect("a valid coat");
    assert!(matches!(
        field.geometry.materials[0].coat,
        vlf::scene::Coat::Dielectric(d) if d.eta() == 1.5
    ));
    let mut b = bytes.to_vec();
    craft::put_f32(&mut b, layout.prims + 4 + 12, f32::NAN); // first coordinate
    assert_damaged(&craft::restamp(b), "primitive 0");
    let mut b = bytes.to_vec();
    craft::put_u32(&mut b, layout.prims + 4 + 4, 7); // flipped
    assert_damaged(&craft::restamp(b), "primitive 0");
}

#[test]
fn header_that_disagrees_with_the_sections() {
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let header: serde_json::Value = serde_json::from_slice(&bytes[layout.json.clone()]).unwrap();
    for (key, value, what) in [
        ("tints", serde_json::json!(1), "T-intersections"),
        // A zip bomb's stated size is refused before anything is decoded.
        (
            "tints",
            serde_json::json!(1u64 << 40),
            "MiB to load, more than the",
        ),
        ("elements", serde_json::json!(3), "elements"),
        ("grid_radius", serde_json::json!(-1.0), "bounding sphere"),
        ("grid_radius", serde_json::json!(1e39), "header"),
        (
            "grid_center",
            serde_json::json!([0.0, f64::MAX, 0.0]),
            "bounding sphere",
        ),
    ] {
        let mut h = header.clone();
        h[key] = value;
        let json = serde_json::to_vec(&h).unwrap();
        let mut with = (json.len() as u32).to_le_bytes().to_vec();
        with.extend_from_slice(&json);
        let b = craft::splice(bytes, layout.json.start - 4..layout.json.end, &with);
        assert_damaged(&b, what);
    }
}

/// An absurd T-intersection count asks for no allocation of its size: the
/// command line reports the damage and exits 1 (under a 6 GiB address
/// space, an allocation of the 80 GB that count implies would abort).
#[cfg(target_os = "linux")]
#[test]
fn absurd_counts_are_reported_by_the_command_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bytes = saved_field();
    let layout = craft::layout(bytes);
    let sub = fullest(&layout);
    let mut cases = Vec::new();
    let mut b = bytes.to_vec();
    craft::put_u32(&mut b, sub.head + 16, 0xFFFF_FFF0); // T-intersections
    cases.push(("len.vlf", craft::restamp(b)));
    let mut b = bytes.to_vec();
    craft::put_u32(&mut b, layout.prims, u32::MAX); // primitives
    cases.push(("prims.vlf", craft::restamp(b)));
    let mut b = bytes.to_vec();
    craft::put_u32(&mut b, layout.elements, u32::MAX / 4); // elements
    cases.push(("elements.vlf", craft::restamp(b)));
    for (name, b) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, b).expect("write");
        let out = std::process::Command::new("bash")
            .arg("-c")
            .arg(format!(
                "ulimit -v 6000000 && exec '{}' info '{}'",
                env!("CARGO_BIN_EXE_vlf"),
                path.display()
            ))
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {stderr}");
        let expected = format!("error: {}: damaged field file: ", path.display());
        assert!(stderr.starts_with(&expected), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    }
}

mod mutated {
    use super::*;
    use proptest::prelude::*;

    /// Cases per property: `PROPTEST_CASES`, else 300 (a second or two).
    fn cases() -> u32 {
        std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|c| c.parse().ok())
            .unwrap_or(300)
    }

    /// Loads `bytes`; what loads must also render a small image.
    fn load_and_render(bytes: &[u8]) {
        if let Ok(field) = LightField::from_bytes(bytes, "mutated.vlf") {
            let view = small_view(&field);
            let settings = vlf::render::RenderSettings::default();
            let _ = vlf::render::render(&field, &view, &settings);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

        /// Random bytes of a saved field changed, the checksum stamped
        /// again: loading says Ok or Err, and never panics.
        #[test]
        fn mutated_file_never_panics(
            changes in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6)
        ) {
            let mut b = saved_field().to_vec();
            let payload = b.len() - 16;
            for (at, value) in &changes {
                b[16 + at.index(payload - 16)] = *value;
            }
            load_and_render(&craft::restamp(b));
        }

        /// The same inside one subfield's encoding before compression, which
        /// byte changes in the compressed blob seldom reach.
        #[test]
        fn mutated_subfield_never_panics(
            which in any::<prop::sample::Index>(),
            changes in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4)
        ) {
            let bytes = saved_field();
            let layout = craft::layout(bytes);
            let sub = &layout.subfields[which.index(layout.subfields.len())];
            let mut raw = craft::raw(bytes, sub);
            for (at, value) in &changes {
                let i = at.index(raw.len());
                raw[i] = *value;
            }
            load_and_render(&craft::with_raw(bytes, sub, &raw));
        }
    }
}
