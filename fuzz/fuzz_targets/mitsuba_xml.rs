//! The Mitsuba XML loader (`vlf::mitsuba::load_str`) on arbitrary bytes read
//! as UTF-8 (invalid sequences replaced), strict and approximating, with
//! relative paths resolved in `fuzz/meshes/` so that `<include>`s and the
//! OBJ and PLY meshes there are read: an error or a valid scene, never a
//! panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use vlf::mitsuba::{load_str, LoadOptions};

fuzz_target!(|data: &[u8]| {
    let xml = String::from_utf8_lossy(data);
    let base = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/meshes"));
    for approximate in [false, true] {
        if let Ok(loaded) = load_str(&xml, "fuzz.xml", base, &LoadOptions { approximate, ..LoadOptions::default() }) {
            assert!(loaded.scene.validate().is_ok());
        }
    }
});
