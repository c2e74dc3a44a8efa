//! `vlf info`: a field file's parameters, sizes, energy books and views.

use super::units::{fmt_rgb, human_bytes};
use anyhow::Result;
use clap::Args;
use glam::Vec3;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Field file.
    pub field: PathBuf,
}

/// Prints what field file `path` holds.
pub fn run(path: &Path) -> Result<()> {
    let field = super::render::load_field(path, None)?;
    let g = &field.geometry;
    let b = &field.build;
    println!("field file: {}", path.display());
    println!("scene: {}", b.scene);
    println!(
        "resolution: n = {}, m = {} ({} directions), cell {:.5}, bounding sphere centre {} radius {:.4}",
        g.params.n,
        g.params.m,
        g.directions.len(),
        g.grid.h,
        g.grid.center,
        g.grid.radius
    );
    println!(
        "primitives {}, rays {}, T-intersections {}, elements {}",
        g.primitives.len(),
        g.ray_count(),
        g.tint_count(),
        g.elements.len()
    );
    println!(
        "memory {} ({:.1} bytes per T-intersection)",
        human_bytes(field.memory_bytes()),
        field.memory_bytes() as f64 / g.tint_count().max(1) as f64
    );
    println!("{}", super::build::memory_parts_line(&field));
    println!(
        "propagation: transport {}, direct {}, threshold {}, max cycles {}",
        b.transport, b.direct, b.threshold, b.max_cycles
    );
    println!(
        "build time: rasterise + link {:.2} s, propagate {:.2} s, peak memory {}",
        b.rasterise_seconds,
        b.propagate_seconds,
        human_bytes(b.peak_bytes)
    );
    println!("lights: {}", lights_line(&g.lights, g.emitters.len()));
    println!("cycle        shot (W, RGB)               absorbed                      escaped                       unshot            time");
    for c in &b.cycles {
        println!(
            "{:>5}  {}  {}  {}  {}  {:.2} s",
            c.cycle,
            fmt_rgb(Vec3::from_array(c.shot)),
            fmt_rgb(Vec3::from_array(c.absorbed)),
            fmt_rgb(Vec3::from_array(c.escaped)),
            fmt_rgb(Vec3::from_array(c.unshot)),
            c.seconds
        );
    }
    println!("views:");
    for (i, v) in field.views.iter().enumerate() {
        println!(
            "  {i}: {} at {} looking {} fov {} {}x{} aperture {} focus {}",
            v.name,
            v.origin,
            v.forward,
            v.fov_deg,
            v.width,
            v.height,
            v.aperture_radius,
            v.focus_distance
        );
    }
    Ok(())
}

/// What lights the scene: the emitting primitives, the lights that are no
/// surface by kind, the environment.
fn lights_line(lights: &vlf::scene::lights::Lights, emitting: usize) -> String {
    use vlf::scene::lights::{Light, Sky};
    let count = |f: fn(&Light) -> bool| lights.delta.iter().filter(|l| f(l)).count();
    let mut parts = vec![format!("{emitting} emitting primitives")];
    for (n, what) in [
        (count(|l| matches!(l, Light::Point { .. })), "point"),
        (count(|l| matches!(l, Light::Spot(_))), "spot"),
        (
            count(|l| matches!(l, Light::Directional { .. })),
            "directional",
        ),
    ] {
        if n > 0 {
            parts.push(format!("{n} {what}"));
        }
    }
    match lights.environment.as_ref().map(|e| &e.sky) {
        Some(Sky::Constant(l)) => parts.push(format!("a constant sky of radiance {l}")),
        Some(Sky::Map { image, scale }) => parts.push(format!(
            "an environment map of {} x {} texels (scale {scale})",
            image.width, image.height
        )),
        None => {}
    }
    parts.join(", ")
}
