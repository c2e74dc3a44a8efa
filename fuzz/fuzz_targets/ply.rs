//! The PLY reader (`vlf::mitsuba::read_ply`, ASCII and binary, behind every
//! `<shape type="ply">`) on arbitrary bytes: an error or a checked mesh, never
//! a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(mesh) = vlf::mitsuba::read_ply(&mut &data[..]) {
        let count = mesh.positions.len() as u32;
        assert!(!mesh.triangles.is_empty());
        assert!(mesh.triangles.iter().flatten().all(|&v| v < count));
        assert!(mesh.positions.iter().all(|p| p.is_finite()));
    }
});
