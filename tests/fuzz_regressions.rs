//! Regression tests for what fuzzing found (docs/reliability.md, "Fuzzing"):
//! each input under `tests/data/fuzz/` once made a reader panic, abort,
//! hang or exhaust memory; now it gets a clear error, quickly.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;
use vlf::mitsuba::{self, LoadOptions};

fn input(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz")
        .join(name)
}

fn bytes(name: &str) -> Vec<u8> {
    std::fs::read(input(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Runs `f` on another thread and returns its result, failing the test if
/// it takes longer than `seconds` (a hang or a runaway allocation before
/// the fix; the thread is left behind and ends with the test process).
fn within<T: Send + 'static>(seconds: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs(seconds)) {
        Ok(v) => v,
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("did not finish within {seconds} s"),
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("panicked"),
    }
}

/// Loads a one-shape scene whose mesh is the input `name` (of type `kind`).
fn load_mesh_scene(kind: &str, name: &str) -> Result<mitsuba::LoadedScene, mitsuba::MitsubaError> {
    let xml = format!(
        "<scene version=\"3.0.0\">\n<shape type=\"{kind}\"><string name=\"filename\" value=\"{name}\"/></shape>\n</scene>\n"
    );
    let dir = input("");
    mitsuba::load_str(&xml, "fuzz.xml", &dir, &LoadOptions::default())
}

/// A binary PLY whose element has no properties and a count of four
/// billion: the element takes no bytes, so the reader looped (and
/// allocated) four billion times; libFuzzer reported a timeout.
#[test]
fn ply_binary_element_without_properties() {
    let name = "ply_element_without_properties.ply";
    let data = bytes(name);
    let e = within(10, move || mitsuba::read_ply(&mut &data[..]))
        .expect_err("a PLY with a property-less element of four billion entries");
    assert!(
        e.contains("element 'vertex' has 4000000000 entries but no properties"),
        "{e}"
    );
    let e = within(10, move || load_mesh_scene("ply", name))
        .expect_err("the scene refers to the bad PLY")
        .to_string();
    assert!(e.starts_with("fuzz.xml:2:19: mesh file"), "{e}");
    assert!(e.contains("no properties"), "{e}");
    // The same, as the ply target found it (saved as an out-of-memory
    // failure): a face element of 42949672958 entries, its property
    // commented out.
    let data = bytes("ply_element_without_properties_oom.ply");
    let e = within(10, move || mitsuba::read_ply(&mut &data[..])).expect_err("the fuzzer's PLY");
    assert!(
        e.contains("element 'face' has 42949672958 entries but no properties"),
        "{e}"
    );
}

/// Defaults built from defaults, eight references each, twelve deep: the
/// last would be 550 GB ("billion laughs"); the loader allocated until it
/// ran out of memory. Now a substitution longer than 64 KiB is an error at
/// the first default that makes one (p5, line 7).
#[test]
fn xml_parameter_expansion() {
    let path = input("xml_parameter_expansion.xml");
    let e = within(10, move || {
        mitsuba::load_file(&path, &LoadOptions::default())
    })
    .expect_err("a scene whose defaults expand to 550 GB")
    .to_string();
    assert!(
        e.ends_with(
            "xml_parameter_expansion.xml:7:5: <default> attribute 'value': \
             substituting '$p4' makes the value longer than 65536 bytes"
        ),
        "{e}"
    );
}

/// A relative texture coordinate index (-5) reaching before the first (of
/// one): `tobj` turned it into 2^64 - 4 and doubled it, an arithmetic
/// overflow (a panic where overflow checks are on: the fuzz build, a debug
/// build). Now refused before `tobj` sees it.
#[test]
fn obj_relative_index_before_first() {
    let name = "obj_relative_index_before_first.obj";
    let data = bytes(name);
    let e = within(10, move || mitsuba::read_obj(&mut &data[..]))
        .expect_err("a face with texture coordinate -5 of 1");
    assert_eq!(
        e,
        "not a valid OBJ file: line 6: texture coordinate index -5 is out of range \
         (1 texture coordinates before it)"
    );
    let e = within(10, move || load_mesh_scene("obj", name))
        .expect_err("the scene refers to the bad OBJ")
        .to_string();
    assert!(
        e.contains("texture coordinate index -5 is out of range"),
        "{e}"
    );
}

/// A normal index of 6148914691236517207: `tobj`'s offset 3 x (index - 1) + 2
/// wrapped past 2^64 to 4, a panic where overflow checks are on and, in a
/// release build, a mesh whose first vertex took floats 2 to 4 of the
/// normals as its normal. Now refused.
#[test]
fn obj_normal_index_wraps() {
    let data = bytes("obj_normal_index_wraps.obj");
    let e = within(10, move || mitsuba::read_obj(&mut &data[..]))
        .expect_err("a face with normal index 6148914691236517207 of 2");
    assert_eq!(
        e,
        "not a valid OBJ file: line 7: normal index 6148914691236517207 is out of range \
         (2 normals before it)"
    );
}

/// Renders every view of the field file `name` at 8 x 8 with each
/// reconstruction, each frame within `seconds`.
fn render_views(name: &str, seconds: u64) {
    use vlf::fieldfile::LightField;
    use vlf::render::{render, Reconstruction, RenderSettings};
    let field = LightField::from_bytes(&bytes(name), name).expect("the field loads");
    let field = std::sync::Arc::new(field);
    for i in 0..field.views.len() {
        for reconstruction in [
            Reconstruction::Nearest,
            Reconstruction::Interpolated,
            Reconstruction::Lens,
        ] {
            let field = field.clone();
            let image = within(seconds, move || {
                let mut view = field.views[i].clone();
                (view.width, view.height) = (8, 8);
                let settings = RenderSettings {
                    reconstruction,
                    ..RenderSettings::default()
                };
                render(&field, &view, &settings)
            });
            assert_eq!(image.pixels.len(), 64);
            assert!(
                image.pixels.iter().all(|p| p.is_finite()),
                "{reconstruction:?}"
            );
        }
    }
}

/// A field whose view stands 2.3e23 along z (found by the field-file target,
/// its trailer stamped again): the cell of the eye's ray, floored from
/// beyond i32, overflowed (a panic where overflow checks are on).
#[test]
fn field_view_far_away() {
    render_views("field_view_far_away.vlf", 20);
    // The floor saturates rather than wrapping to the far side.
    assert_eq!(vlf::field::floor_i32(-1e30), -1_000_000_000);
    assert_eq!(vlf::field::floor_i32(1e30), 1_000_000_000);
    assert_eq!(vlf::field::floor_i32(-2.5), -3);
    assert_eq!(vlf::field::floor_i32(f32::NAN), 0);
}

/// The same field with its eye at (1e20, 0, 3): the march walked cells
/// rounded to garbage, billions of them (an 8 x 8 frame took minutes).
#[test]
fn field_view_far_hang() {
    render_views("field_view_far_hang.vlf", 20);
}

/// A field whose diffuse sphere has a radius of 1e9 cells or more (found by
/// the field-file target): the side of its irradiance map, a float cast to
/// u32 (saturating) plus one, overflowed (a panic where overflow checks are
/// on; in release it wrapped to 0, so the largest sphere got the smallest
/// map, 2 x 2). Now the largest, 512 x 512 texels of 4 bytes.
#[test]
fn field_sphere_huge_radius() {
    use vlf::fieldfile::LightField;
    let name = "field_sphere_huge_radius.vlf";
    let field = LightField::from_bytes(&bytes(name), name).expect("the field loads");
    let bytes = vlf::render::irradiance_maps(&field).bytes();
    assert!(bytes >= 512 * 512 * 4, "irradiance maps of {bytes} bytes");
    render_views(name, 20);
}
