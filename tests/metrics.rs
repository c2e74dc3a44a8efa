//! `vlf::metrics` against hand-computed values and FLIP's extremes.

use glam::Vec3;
use vlf::image::Image;
use vlf::metrics::{compare, flip_error_map, MetricsError};

fn image(width: u32, height: u32, pixels: &[Vec3]) -> Image {
    Image {
        width,
        height,
        pixels: pixels.to_vec(),
    }
}

#[test]
fn rmse_and_relmse_match_hand_computed_values() {
    let reference = image(
        2,
        2,
        &[
            Vec3::ZERO,
            Vec3::ONE,
            Vec3::new(0.5, 0.0, 2.0),
            Vec3::splat(0.1),
        ],
    );
    let test = image(
        2,
        2,
        &[
            Vec3::new(0.1, 0.0, 0.0),
            Vec3::ONE,
            Vec3::new(0.5, 0.2, 1.0),
            Vec3::splat(0.1),
        ],
    );
    let m = compare(&reference, &test).unwrap();
    // Squared differences: 0.01 (ref 0), 0.04 (ref 0), 1.0 (ref 2); 12 values.
    let rmse = ((0.01 + 0.04 + 1.0) / 12.0f64).sqrt();
    let relmse = (0.01 / 0.01 + 0.04 / 0.01 + 1.0 / 4.01) / 12.0;
    assert!((m.rmse - rmse).abs() < 1e-6, "{} vs {rmse}", m.rmse);
    assert!((m.relmse - relmse).abs() < 1e-6, "{} vs {relmse}", m.relmse);
    assert!(m.flip > 0.0 && m.flip <= 1.0);
    let line = m.to_string();
    assert!(
        line.starts_with(&format!("rmse={rmse:.5} relmse={relmse:.5} flip=")),
        "{line}"
    );
}

#[test]
fn flip_is_zero_for_identical_and_large_for_black_against_white() {
    let n = 32 * 32;
    let grey: Vec<Vec3> = (0..n).map(|i| Vec3::splat((i % 7) as f32 / 7.0)).collect();
    let a = image(32, 32, &grey);
    let same = compare(&a, &a).unwrap();
    assert_eq!((same.rmse, same.relmse, same.flip), (0.0, 0.0, 0.0));

    let black = image(32, 32, &vec![Vec3::ZERO; n]);
    let white = image(32, 32, &vec![Vec3::ONE; n]);
    let m = compare(&black, &white).unwrap();
    assert!(m.flip > 0.5, "black vs white FLIP {}", m.flip);
    assert!((m.rmse - 1.0).abs() < 1e-9);

    let map = flip_error_map(&black, &white).unwrap();
    assert_eq!((map.width, map.height, map.pixels.len()), (32, 32, n));
    let calm = flip_error_map(&a, &a).unwrap();
    // Magma: large errors are bright, none is (nearly) black.
    assert!(map.pixels[0].max_element() > 0.3, "{}", map.pixels[0]);
    assert!(calm.pixels[0].max_element() < 0.01, "{}", calm.pixels[0]);
}

#[test]
fn size_mismatch_and_non_finite_pixels_are_errors() {
    let a = Image::new(4, 3);
    let b = Image::new(3, 4);
    let err = compare(&a, &b).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("4x3") && text.contains("3x4"), "{text}");
    assert!(matches!(
        flip_error_map(&a, &b),
        Err(MetricsError::SizeMismatch { .. })
    ));

    let mut bad = Image::new(4, 3);
    bad.pixels[5] = Vec3::new(0.0, f32::NAN, 0.0);
    let text = compare(&a, &bad).unwrap_err().to_string();
    assert!(text.contains("test") && text.contains("(1, 1)"), "{text}");

    let empty = Image::new(0, 0);
    assert!(compare(&empty, &empty).is_err());
    let short = Image {
        width: 4,
        height: 3,
        pixels: vec![Vec3::ZERO; 5],
    };
    assert!(compare(&a, &short).is_err());
}
