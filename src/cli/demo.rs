//! `vlf demo`: builds the built-in demo scene (the paper's Figure 1(a)) and
//! renders each of its views with each reconstruction.

use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;
use vlf::mitsuba;
use vlf::render::{render, Reconstruction, RenderSettings};

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output directory for the field and its images.
    #[arg(short, long, default_value = "vlf-demo")]
    pub output: PathBuf,
    #[command(flatten)]
    pub field: super::build::FieldOptions,
}

/// Runs `vlf demo`.
pub fn run(args: &DemoArgs) -> Result<()> {
    super::set_threads(args.field.threads)?;
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("creating {}", args.output.display()))?;
    let scene = mitsuba::demo_scene();
    let (field, _) = super::build::build_with_progress(
        &scene,
        "built-in demo (paper_a_front.xml)",
        &args.field,
        args.field.max_memory,
        None,
    )?;
    super::build::save_field(&field, &args.output.join("demo.vlf"), args.field.stats)?;
    for view in &field.views {
        for (mode, label) in [
            (Reconstruction::Interpolated, "interpolated"),
            (Reconstruction::Nearest, "nearest"),
            (Reconstruction::Lens, "lens"),
        ] {
            let settings = RenderSettings {
                reconstruction: mode,
                ..RenderSettings::default()
            };
            let start = Instant::now();
            let image = render(&field, view, &settings);
            let ms = start.elapsed().as_secs_f64() * 1e3;
            for ext in ["png", "exr"] {
                let out = args.output.join(format!("{}_{label}.{ext}", view.name));
                image.save(&out)?;
            }
            println!("rendered {} {label} in {ms:.1} ms", view.name);
        }
    }
    println!("wrote {}", args.output.display());
    Ok(())
}
