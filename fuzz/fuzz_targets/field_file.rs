//! The field-file reader (`vlf::fieldfile::LightField::from_bytes`) on
//! arbitrary bytes, twice: as they are, and with the trailer's length and
//! checksum rewritten to match them, so that the parser's checks (not only
//! the checksum) decide. A field that loads is used as `vlf render` uses it:
//! a tiny frame of each of its views, with each reconstruction.
#![no_main]

use libfuzzer_sys::fuzz_target;
use vlf::fieldfile::LightField;
use vlf::render::{render, Reconstruction, RenderSettings};

/// `data` with its last 16 bytes replaced by a valid trailer (length, CRC-32, `VEND`).
fn with_valid_trailer(data: &[u8]) -> Option<Vec<u8>> {
    if data.len() < 32 {
        return None;
    }
    let body = &data[..data.len() - 16];
    let mut out = body.to_vec();
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(body).to_le_bytes());
    out.extend_from_slice(b"VEND");
    Some(out)
}

fn use_field(field: &LightField) {
    let _ = field.memory_bytes();
    for view in field.views.iter().take(2) {
        let mut view = view.clone();
        view.width = view.width.min(6);
        view.height = view.height.min(4);
        for reconstruction in [
            Reconstruction::Nearest,
            Reconstruction::Interpolated,
            Reconstruction::Lens,
        ] {
            let settings = RenderSettings {
                reconstruction,
                samples: 1,
                glossy_samples: 2,
                ..RenderSettings::default()
            };
            let image = render(field, &view, &settings);
            assert_eq!(
                (image.width, image.height),
                (view.width, view.height),
                "the frame has the view's size"
            );
        }
    }
}

fuzz_target!(|data: &[u8]| {
    if let Ok(field) = LightField::from_bytes(data, "fuzz.vlf") {
        use_field(&field);
    }
    if let Some(fixed) = with_valid_trailer(data) {
        if fixed != data {
            if let Ok(field) = LightField::from_bytes(&fixed, "fuzz.vlf") {
                use_field(&field);
            }
        }
    }
});
