//! Unit tests of textures, uv maps, element footprints and the file section.
//! Expected values are Mitsuba 3.9's (`scalar_rgb`), read off its own
//! texture evaluations and ray intersections.

use super::*;
use crate::field::textures::{footprint_mean, FieldTextures, FOOTPRINT};
use crate::fieldfile::textures as file;
use glam::{Affine3A, Quat, Vec2, Vec3};

const RED: Vec3 = Vec3::new(1.0, 0.0, 0.0);
const GREEN: Vec3 = Vec3::new(0.0, 1.0, 0.0);
const BLUE: Vec3 = Vec3::new(0.0, 0.0, 1.0);

/// Mitsuba's probe image: 3 x 2, top row red, green, blue.
fn probe(filter: Filter, wrap: Wrap) -> Bitmap {
    Bitmap {
        width: 3,
        height: 2,
        texels: vec![
            RED,
            GREEN,
            BLUE,
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 1.0),
            Vec3::splat(0.5),
        ],
        filter,
        wrap,
    }
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-5
}

#[test]
fn nearest_reads_the_texel_the_uv_falls_in_top_row_first() {
    let b = probe(Filter::Nearest, Wrap::Repeat);
    assert_eq!(b.eval(Vec2::new(0.1, 0.1)), RED);
    assert_eq!(b.eval(Vec2::new(0.5, 0.1)), GREEN);
    assert_eq!(b.eval(Vec2::new(0.9, 0.1)), BLUE);
    assert_eq!(b.eval(Vec2::new(0.1, 0.9)), Vec3::new(1.0, 1.0, 0.0));
}

#[test]
fn bilinear_interpolates_between_texel_centres_and_wraps() {
    let b = probe(Filter::Bilinear, Wrap::Repeat);
    assert!(close(b.eval(Vec2::new(1.0 / 6.0, 0.25)), RED));
    assert!(close(
        b.eval(Vec2::new(1.0 / 3.0, 0.25)),
        Vec3::new(0.5, 0.5, 0.0)
    ));
    assert!(close(b.eval(Vec2::new(0.5, 0.5)), Vec3::new(0.0, 1.0, 0.5)));
    // At u = 0 the left neighbour is the last texel of the row (repeat).
    assert!(close(
        b.eval(Vec2::new(0.0, 0.25)),
        Vec3::new(0.5, 0.0, 0.5)
    ));
}

#[test]
fn wrap_modes_match_mitsuba() {
    let at = |wrap, u| probe(Filter::Bilinear, wrap).eval(Vec2::new(u, 0.25));
    let repeat = [
        (1.1, Vec3::new(0.8, 0.0, 0.2)),
        (-0.1, Vec3::new(0.2, 0.0, 0.8)),
    ];
    let mirror = [(1.1, BLUE), (-0.1, RED), (1.6, Vec3::new(0.3, 0.7, 0.0))];
    let clamp = [(1.1, BLUE), (-0.1, RED), (2.1, BLUE)];
    for (wrap, cases) in [
        (Wrap::Repeat, &repeat[..]),
        (Wrap::Mirror, &mirror[..]),
        (Wrap::Clamp, &clamp[..]),
    ] {
        for &(u, want) in cases {
            assert!(
                close(at(wrap, u), want),
                "{wrap:?} at u = {u}: {}",
                at(wrap, u)
            );
        }
    }
    assert_eq!(Wrap::Mirror.index(5, 3), 0);
    assert_eq!(Wrap::Mirror.index(-1, 3), 0);
    assert_eq!(Wrap::Repeat.index(-1, 3), 2);
    assert_eq!(Wrap::Clamp.index(7, 3), 2);
}

#[test]
fn srgb_is_decoded_unless_raw() {
    assert!((srgb_decode(128.0 / 255.0) - 0.21586).abs() < 1e-5);
    assert_eq!(srgb_decode(0.0), 0.0);
    assert!((srgb_decode(1.0) - 1.0).abs() < 1e-6);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("grey.png");
    image::RgbImage::from_pixel(2, 1, image::Rgb([128, 128, 128]))
        .save(&path)
        .expect("png");
    let (_, _, decoded) = Bitmap::read(&path, false).expect("reads");
    let (_, _, raw) = Bitmap::read(&path, true).expect("reads");
    assert!((decoded[0].x - 0.21586).abs() < 1e-5, "{}", decoded[0]);
    assert!((raw[0].x - 128.0 / 255.0).abs() < 1e-6, "{}", raw[0]);
    // 16 bits and an alpha channel (ignored), as Mitsuba reads them:
    // 32768 / 65535 decodes to 0.213989 there, 128 with alpha 64 to 0.21586.
    let deep = dir.path().join("deep.png");
    image::ImageBuffer::<image::Rgb<u16>, _>::from_pixel(2, 2, image::Rgb([32768; 3]))
        .save(&deep)
        .expect("16-bit png");
    let (_, _, decoded) = Bitmap::read(&deep, false).expect("reads");
    // (vlf's exact sRGB curve gives 0.214048: Mitsuba's 16-bit decode lies
    // 3e-4 relative below the curve; its 8-bit one is exact.)
    assert!((decoded[0].x - 0.213989).abs() < 1e-4, "{}", decoded[0]);
    let alpha = dir.path().join("alpha.png");
    image::RgbaImage::from_pixel(2, 2, image::Rgba([128, 128, 128, 64]))
        .save(&alpha)
        .expect("rgba png");
    let (_, _, decoded) = Bitmap::read(&alpha, false).expect("reads");
    assert!((decoded[0].x - 0.21586).abs() < 1e-5, "{}", decoded[0]);
    // JPEG: the same decode, within the codec's rounding of a flat grey.
    let jpeg = dir.path().join("grey.jpg");
    image::RgbImage::from_pixel(8, 8, image::Rgb([128, 128, 128]))
        .save(&jpeg)
        .expect("jpeg");
    let (_, _, decoded) = Bitmap::read(&jpeg, false).expect("reads");
    assert!((decoded[0].x - 0.21586).abs() < 0.01, "{}", decoded[0]);
    let err = Bitmap::read(&dir.path().join("missing.png"), false).unwrap_err();
    assert!(!err.is_empty());
}

#[test]
fn checkerboard_and_to_uv_match_mitsuba() {
    let mut t = Texture {
        kind: TextureKind::Checkerboard {
            color0: RED,
            color1: BLUE,
        },
        to_uv: IDENTITY_UV,
    };
    for (uv, want) in [
        ((0.25, 0.25), RED),
        ((0.75, 0.25), BLUE),
        ((0.25, 0.75), BLUE),
        ((0.75, 0.75), RED),
        ((1.25, 0.25), RED),
        ((-0.25, 0.25), BLUE),
    ] {
        assert_eq!(t.eval(Vec2::new(uv.0, uv.1)), want, "{uv:?}");
    }
    assert_eq!(t.mean(), Vec3::new(0.5, 0.0, 0.5));
    t.kind = TextureKind::Bitmap(probe(Filter::Nearest, Wrap::Repeat));
    t.to_uv = [2.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    assert_eq!(t.eval(Vec2::new(0.1, 0.1)), RED);
    assert_eq!(t.eval(Vec2::new(0.3, 0.1)), GREEN);
}

#[test]
fn uv_of_each_analytic_shape_at_known_points() {
    let id = Affine3A::IDENTITY;
    let cases: [(UvMap, Vec3, Vec2); 11] = [
        (
            UvMap::Rectangle(id),
            Vec3::new(0.5, 0.5, 0.0),
            Vec2::new(0.75, 0.75),
        ),
        (
            UvMap::Rectangle(id),
            Vec3::new(0.9, 0.1, 0.0),
            Vec2::new(0.95, 0.55),
        ),
        (
            UvMap::Disk(id),
            Vec3::new(0.5, 0.5, 0.0),
            Vec2::new(std::f32::consts::FRAC_1_SQRT_2, 0.125),
        ),
        (
            UvMap::Disk(id),
            Vec3::new(0.5, -0.5, 0.0),
            Vec2::new(std::f32::consts::FRAC_1_SQRT_2, 0.875),
        ),
        (
            UvMap::Sphere(id),
            Vec3::new(0.0, 1.0, 0.0),
            Vec2::new(0.25, 0.5),
        ),
        (
            UvMap::Sphere(id),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec2::new(0.5, 0.5),
        ),
        (
            UvMap::Sphere(id),
            Vec3::new(0.3, 0.2, -0.932738),
            Vec2::new(0.0935835, 0.882587),
        ),
        (
            UvMap::Cylinder(id),
            Vec3::new(0.0, 1.0, 0.7),
            Vec2::new(0.25, 0.7),
        ),
        (
            UvMap::Cylinder(id),
            Vec3::new(-0.994987, 0.1, 0.5),
            Vec2::new(0.484058, 0.5),
        ),
        // Mitsuba: a sphere rotated 90 degrees about x, hit at this point.
        (
            UvMap::Sphere(Affine3A::from_quat(Quat::from_rotation_x(90f32.to_radians())).inverse()),
            Vec3::new(0.974679, 0.2, 0.1),
            Vec2::new(0.016272, 0.564094),
        ),
        // Mitsuba: centre (1, 0, 0), radius 0.5.
        (
            UvMap::Sphere(Affine3A::from_translation(Vec3::new(-1.0, 0.0, 0.0))),
            Vec3::new(1.45826, 0.0, 0.2),
            Vec2::new(0.0, 0.36901),
        ),
    ];
    for (map, p, want) in cases {
        let uv = map.analytic(p).expect("analytic");
        assert!(
            (uv - want).abs().max_element() < 1e-4,
            "{map:?} at {p}: {uv}"
        );
    }
    assert_eq!(UvMap::Triangles.analytic(Vec3::ZERO), None);
}

#[test]
fn triangle_uv_is_barycentric() {
    let corners = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let uvs = [
        Vec2::new(0.1, 0.2),
        Vec2::new(0.9, 0.3),
        Vec2::new(0.4, 0.8),
    ];
    for (p, want) in corners.iter().zip(uvs) {
        assert!((triangle_uv(corners, uvs, *p) - want).length() < 1e-6);
    }
    // Mitsuba, OBJ `vt` 0.1 0.2 / 0.9 0.3 / 0.4 0.8 (read as 1 - v), at (0.01, 0.01).
    let flipped = uvs.map(|uv| Vec2::new(uv.x, 1.0 - uv.y));
    let uv = triangle_uv(corners, flipped, Vec3::new(0.01, 0.01, 0.0));
    assert!((uv - Vec2::new(0.111, 0.793)).length() < 1e-4, "{uv}");
}

#[test]
fn tex_map_folds_factors_and_clamps() {
    let textures = [Texture {
        kind: TextureKind::Checkerboard {
            color0: Vec3::splat(0.8),
            color1: Vec3::splat(0.2),
        },
        to_uv: IDENTITY_UV,
    }];
    let m = TexMap::of(0).then(Vec3::splat(0.5), Vec3::splat(0.1));
    assert!(close(
        m.value(&textures, Vec2::splat(0.25)),
        Vec3::splat(0.5)
    ));
    assert!(close(
        m.value(&textures, Vec2::new(0.75, 0.25)),
        Vec3::splat(0.2)
    ));
    let big = TexMap::of(0).then(Vec3::splat(4.0), Vec3::ZERO);
    assert_eq!(big.value(&textures, Vec2::splat(0.25)), Vec3::ONE);
}

/// A black-and-white checkerboard on the rectangle `[-1, 1]^2` (z = 0).
fn checker() -> (Vec<Texture>, TexMap, impl Fn(Vec3) -> Vec2) {
    let textures = vec![Texture {
        kind: TextureKind::Checkerboard {
            color0: Vec3::ONE,
            color1: Vec3::ZERO,
        },
        to_uv: IDENTITY_UV,
    }];
    let map = UvMap::Rectangle(Affine3A::IDENTITY);
    (textures, TexMap::of(0), move |p| {
        map.analytic(p).expect("rect")
    })
}

#[test]
fn element_albedo_of_a_checkerboard_is_the_covered_fraction() {
    let (textures, map, uv_of) = checker();
    let h = 0.1;
    let frame = (Vec3::X, Vec3::Y, Vec3::Z);
    // The line u = 1/2 (x = 0) cuts the footprint 30 : 70, below v = 1/2.
    let x = Vec3::new(0.2 * h, -0.5, 0.0);
    let mean = footprint_mean(&map, &textures, &uv_of, x, Vec3::Z, frame, h);
    let tolerance = 1.0 / (2 * FOOTPRINT) as f32;
    assert!((mean.x - 0.3).abs() <= tolerance, "{mean}");
    // A corner of four squares: the white fraction is pq + (1 - p)(1 - q).
    let (p, q) = (0.3, 0.6);
    let x = Vec3::new((0.5 - p) * h, (0.5 - q) * h, 0.0);
    let mean = footprint_mean(&map, &textures, &uv_of, x, Vec3::Z, frame, h);
    let want = p * q + (1.0 - p) * (1.0 - q);
    assert!((mean.x - want).abs() <= 2.0 * tolerance, "{mean} vs {want}");
    // Well inside one square: exactly its colour.
    let inside = footprint_mean(
        &map,
        &textures,
        &uv_of,
        Vec3::new(-0.5, -0.5, 0.0),
        Vec3::Z,
        frame,
        h,
    );
    assert_eq!(inside, Vec3::ONE);
}

#[test]
fn a_tilted_footprint_is_projected_onto_the_surface() {
    let (textures, map, uv_of) = checker();
    let h = 0.1;
    // Subfield direction 60 degrees off the normal in x: the cell's x extent
    // on the plane is h / cos 60 = 2h, so the line x = 0 through the centre
    // still halves it, and a centre h/2 to the right leaves a quarter.
    let w = Vec3::new(60f32.to_radians().sin(), 0.0, 60f32.to_radians().cos());
    let a = Vec3::Y.cross(w).normalize();
    let frame = (a, Vec3::Y, w);
    let x = Vec3::new(0.5 * h, -0.5, 0.0);
    let mean = footprint_mean(&map, &textures, &uv_of, x, Vec3::Z, frame, h);
    assert!((mean.x - 0.25).abs() <= 1.0 / FOOTPRINT as f32, "{mean}");
}

#[test]
fn the_file_section_round_trips_and_refuses_damage() {
    let t = FieldTextures {
        textures: vec![
            Texture {
                kind: TextureKind::Bitmap(probe(Filter::Nearest, Wrap::Mirror)),
                to_uv: [2.0, 0.0, 0.5, 0.0, 1.0, 0.0],
            },
            Texture {
                kind: TextureKind::Checkerboard {
                    color0: RED,
                    color1: BLUE,
                },
                to_uv: IDENTITY_UV,
            },
        ],
        objects: vec![
            None,
            Some(ObjectTextures {
                kd: Some(TexMap::of(1)),
                ks: Some(TexMap::of(0).then(Vec3::splat(0.5), Vec3::ZERO)),
                uv: UvMap::Sphere(Affine3A::from_translation(Vec3::X)),
            }),
        ],
        prim_uvs: vec![[Vec2::ZERO, Vec2::X, Vec2::Y]; 3],
        element_kd: Vec::new(),
    };
    let bytes = file::encode(&t);
    assert_eq!(file::decode(&bytes, 2, 3).expect("decodes"), t);
    assert!(file::decode(&bytes, 3, 3).is_err(), "object count checked");
    assert!(
        file::decode(&bytes, 2, 4).is_err(),
        "primitive count checked"
    );
    for cut in 0..bytes.len() {
        assert!(file::decode(&bytes[..cut], 2, 3).is_err(), "cut at {cut}");
    }
    // Any byte changed: an error or a section that still checks, never a panic.
    for i in 0..bytes.len() {
        for flip in [0x01u8, 0x80, 0xFF] {
            let mut b = bytes.clone();
            b[i] ^= flip;
            if let Ok(d) = file::decode(&b, 2, 3) {
                assert!(d.textures.iter().all(|t| t.check().is_ok()));
            }
        }
    }
}
