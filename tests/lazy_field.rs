//! A field read from its file on first use (`LightField::load_within` with a
//! budget smaller than its subfields): the same images as the field held
//! whole, the cache within its budget, and a block damaged after the load
//! reported, naming the file and the subfield.

mod common;

use vlf::build::build_field_quietly;
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::propagate::PropagationParams;
use vlf::render::{render, Reconstruction, RenderSettings};

/// The demo at `n`, `m`, saved to `dir`: its path and the bytes of its
/// largest subfield decoded.
fn saved_demo(dir: &std::path::Path, n: u32, m: u32) -> (std::path::PathBuf, u64) {
    let field = build_field_quietly(
        &vlf::mitsuba::demo_scene(),
        "demo",
        FieldParams { n, m },
        &PropagationParams::default(),
    );
    let path = dir.join("demo.vlf");
    field.save(&path).expect("save");
    let g = &field.geometry;
    let largest = (0..g.subfield_count())
        .map(|k| {
            let sub = g.subfield(k);
            sub.byte_parts().iter().sum::<usize>() as u64
                + field.radiance.slots[k].bytes() as u64
                + 6 * field.radiance.specular[k].len() as u64
                + vlf::field::RimMap::expected_bytes(sub.cols, sub.rows, sub.len() as u64)
        })
        .max()
        .expect("subfields");
    (path, largest)
}

/// The most decodes a frame per subfield it reads that
/// [`a_frame_decodes_each_subfield_about_once_a_pass`] allows the demo's
/// mirror sphere. Measured on its field and frame (2026-12-25): 2.27 on one
/// thread and 2.51 on two with the pixels shaded in the order of the
/// subfields their bounces read; 3.22 and 3.80 in the pixels' own order.
const MIRROR_BOUND: f64 = 2.9;

/// The same for knot_box: 4.26 and 4.83 in that order, 7.71 and 9.08 in
/// the pixels' own.
const MESH_BOUND: f64 = 6.2;

fn settings(reconstruction: Reconstruction, march_every_pixel: bool) -> RenderSettings {
    RenderSettings {
        reconstruction,
        march_every_pixel,
        ..RenderSettings::default()
    }
}

/// Room for three subfields: every frame reads more than that, so the cache
/// drops and decodes again, and every image is the held field's to the bit.
#[test]
fn a_field_read_on_first_use_renders_the_same_images_within_its_budget() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, largest) = saved_demo(dir.path(), 64, 6);
    let whole = LightField::load(&path).expect("loads");
    let budget = 3 * largest;
    let lazy = LightField::load_within(&path, budget).expect("loads lazily");
    let cache = lazy.geometry.lazy.as_ref().expect("read on first use");
    assert!(whole.geometry.lazy.is_none());
    assert_eq!(lazy.geometry.tint_count(), whole.geometry.tint_count());
    assert_eq!(lazy.geometry.ray_count(), whole.geometry.ray_count());
    assert_eq!(
        cache.stats().decodes,
        0,
        "nothing decoded on load but to check"
    );
    let mut view = whole.views[0].clone();
    (view.width, view.height) = (96, 96);
    for s in [
        settings(Reconstruction::Interpolated, false),
        settings(Reconstruction::Interpolated, true),
        settings(Reconstruction::Nearest, false),
        settings(Reconstruction::Lens, false),
    ] {
        let a = render(&whole, &view, &s);
        let b = render(&lazy, &view, &s);
        assert!(a == b, "{:?}: the images differ", s.reconstruction);
    }
    assert!(lazy.read_error().is_none());
    let stats = cache.stats();
    let count = lazy.geometry.subfield_count() as u64;
    assert!(stats.evictions > 0 && stats.decodes > stats.distinct as u64);
    // The cache keeps within its budget but for the subfield it has just
    // decoded and one that another thread was reading at the instant the
    // clock's hand passed it.
    assert!(
        stats.held <= budget + largest && stats.peak <= budget + 2 * largest,
        "{stats:?}"
    );
    assert!(stats.distinct as u64 <= count);
    // A budget the subfields fit in holds them whole, as `load` does.
    let held = LightField::load_within(&path, u64::MAX).expect("loads");
    assert!(held.geometry.lazy.is_none());
}

/// A frame reads only the subfields it needs: a narrow view of the box's
/// back wall decodes fewer subfields than the field has.
#[test]
fn a_frame_decodes_only_the_subfields_it_reads() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, largest) = saved_demo(dir.path(), 48, 6);
    let lazy = LightField::load_lazily(&path, 1000 * largest).expect("loads lazily");
    let mut view = lazy.views[0].clone();
    (view.width, view.height, view.fov_deg) = (32, 32, 5.0);
    let s = RenderSettings {
        reconstruction: Reconstruction::Nearest,
        ..RenderSettings::default()
    };
    render(&lazy, &view, &s);
    let stats = lazy.geometry.lazy.as_ref().expect("lazy").stats();
    assert!(
        stats.distinct > 0 && stats.distinct < stats.subfields / 4,
        "{stats:?}"
    );
}

/// Decodes of the second frame of `field` (saved in `dir`) at 160 x 160,
/// read on first use with room for a quarter of its subfields, per
/// subfield the frame reads (the first frame also makes the irradiance
/// maps).
fn decodes_a_frame_per_subfield(dir: &std::path::Path, field: &LightField) -> f64 {
    let path = dir.join("field.vlf");
    field.save(&path).expect("save");
    let g = &field.geometry;
    let bytes = |k: usize| {
        let sub = g.subfield(k);
        sub.byte_parts().iter().sum::<usize>() as u64
            + field.radiance.slots[k].bytes() as u64
            + 6 * field.radiance.specular[k].len() as u64
    };
    let total: u64 = (0..g.subfield_count()).map(bytes).sum();
    let lazy = LightField::load_within(&path, total / 4).expect("loads lazily");
    let mut view = lazy.views[0].clone();
    (view.width, view.height) = (160, 160);
    let s = RenderSettings::default();
    let cache = lazy.geometry.lazy.as_ref().expect("read on first use");
    let whole = render(&lazy, &view, &s);
    let before = cache.stats();
    assert!(render(&lazy, &view, &s) == whole);
    let after = cache.stats();
    assert!(
        after.evictions > 0,
        "the budget holds less than a frame reads"
    );
    let decodes = after.decodes - before.decodes;
    decodes as f64 / after.distinct as f64
}

/// A frame of a field read on first use shades its pixels in the order of
/// the subfields their first bounce or their elements lie in: with room
/// for a quarter of the subfields, a mirror sphere's bounces (which
/// reflect every direction) and the shared knot_box's 200 000
/// triangles (which face every way, and read their elements in the
/// subfield nearest their normal) decode each subfield the frame reads about once per pass over
/// the pixels, not once every few pixels.
#[test]
fn a_frame_decodes_each_subfield_about_once_a_pass() {
    let dir = tempfile::tempdir().expect("tempdir");
    let params = FieldParams { n: 96, m: 8 };
    let prop = PropagationParams::default();
    let demo = vlf::mitsuba::demo_scene();
    let mirror = build_field_quietly(&demo, "demo", params, &prop);
    let knot = common::shared("scenes/knot_box.xml");
    let loaded = vlf::mitsuba::load_file(&knot, &vlf::mitsuba::LoadOptions::default())
        .expect("shared scene loads");
    let mesh = build_field_quietly(&loaded.scene, "knot_box", params, &prop);
    for (what, field, bound) in [
        ("mirror sphere", &mirror, MIRROR_BOUND),
        ("knot_box's dense mesh", &mesh, MESH_BOUND),
    ] {
        let ratio = decodes_a_frame_per_subfield(dir.path(), field);
        eprintln!("{what}: {ratio:.2} decodes a frame per subfield read");
        assert!(
            ratio <= bound,
            "{what}: {ratio:.2} decodes a frame per subfield read"
        );
    }
}

/// A block changed after the load is found when it is first read: the
/// frame completes, and the field reports the file and the subfield; the
/// load of the changed file refuses it by its checksum.
#[test]
fn a_block_damaged_after_the_load_is_reported_naming_file_and_subfield() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, largest) = saved_demo(dir.path(), 48, 5);
    let lazy = LightField::load_within(&path, 2 * largest).expect("loads lazily");
    assert!(lazy.geometry.lazy.is_some());
    let mut bytes = std::fs::read(&path).expect("read");
    // The subfields' blocks are most of the file: damage the middle of it.
    let at = bytes.len() / 2;
    for b in &mut bytes[at..at + 64] {
        *b ^= 0x5A;
    }
    std::fs::write(&path, &bytes).expect("write");
    let mut view = lazy.views[0].clone();
    (view.width, view.height) = (64, 64);
    render(&lazy, &view, &RenderSettings::default());
    let e = lazy.read_error().expect("the damage is found");
    let name = path.display().to_string();
    assert!(
        e.starts_with(&format!("{name}: damaged field file: subfield ")),
        "{e}"
    );
    let again = LightField::load_within(&path, 2 * largest).unwrap_err();
    assert!(again.to_string().contains("checksum mismatch"), "{again}");
}

/// A file damaged with a valid checksum is refused on load, read on first
/// use as when read whole: at every place tried, both refuse it (or both
/// load it), and neither panics.
#[test]
fn a_damaged_block_is_refused_on_load_as_the_full_read_refuses_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, largest) = saved_demo(dir.path(), 40, 4);
    let good = std::fs::read(&path).expect("read");
    let mut refused = 0;
    for i in 1..40 {
        let mut b = good.clone();
        let at = b.len() * i / 40;
        b[at] ^= 0xA5;
        let damaged = dir.path().join(format!("d{i}.vlf"));
        std::fs::write(&damaged, common::field_bytes::restamp(b)).expect("write");
        let whole = LightField::load(&damaged);
        let lazy = LightField::load_lazily(&damaged, 2 * largest);
        assert_eq!(whole.is_ok(), lazy.is_ok(), "byte {at}");
        if let Err(e) = lazy {
            let e = e.to_string();
            assert!(e.contains("damaged field file"), "{e}");
            refused += 1;
        }
    }
    assert!(refused > 20, "only {refused} of 39 refused");
}

/// A budget below the largest subfield is refused before any block is
/// decoded, as a budget too small (saying what it needs), not as damage.
#[test]
fn a_budget_below_the_largest_subfield_is_refused_saying_what_it_needs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, _) = saved_demo(dir.path(), 40, 4);
    let err = match LightField::load_lazily(&path, 100) {
        Ok(_) => panic!("a 100-byte budget is not refused"),
        Err(e) => e.to_string(),
    };
    assert!(!err.contains("damaged"), "{err}");
    assert!(err.contains("a memory budget of 100 B"), "{err}");
    assert!(err.contains("cannot hold its largest subfield"), "{err}");
    assert!(err.contains(&path.display().to_string()), "{err}");
    // The figure it names is enough.
    let needs = err
        .split("it needs at least ")
        .nth(1)
        .and_then(|rest| rest.split(" KiB").next())
        .and_then(|v| v.parse::<f64>().ok())
        .expect("the size it needs, in KiB");
    let enough = (needs * 1024.0).ceil() as u64 + 1024;
    assert!(LightField::load_lazily(&path, enough).is_ok(), "{err}");
}
