//! The field file: round trip, determinism across thread counts, and damaged,
//! truncated or foreign files reported as such.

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

fn zero_timings(field: &mut LightField) {
    let b = &mut field.build;
    b.rasterise_seconds = 0.0;
    b.propagate_seconds = 0.0;
    b.peak_bytes = 0;
    for c in &mut b.cycles {
        c.seconds = 0.0;
    }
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
            zero_timings(&mut field);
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
