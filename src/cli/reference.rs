//! `vlf reference`: renders a scene with the reference path tracer.
//!
//! Owns only the command line around [`vlf::reference::render`]: loading the
//! Mitsuba scene, picking the view and its film size, the progress bar, the
//! timing line and writing the image.

use anyhow::{bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;
use vlf::mitsuba::{load_file, LoadOptions};
use vlf::scene::{Scene, View};

/// Render a ground-truth image of a Mitsuba 3 scene with vlf's unbiased path
/// tracer (next-event estimation with MIS, Russian roulette, no depth limit).
#[derive(clap::Args, Debug)]
pub struct ReferenceArgs {
    /// The Mitsuba 3 XML scene file.
    scene: PathBuf,
    /// The view to render: a sensor's id or its index (default: the first).
    #[arg(long)]
    view: Option<String>,
    /// Samples per pixel.
    #[arg(long, default_value_t = 64)]
    spp: u32,
    /// The image to write (.exr linear radiance, or .png sRGB).
    #[arg(short, long)]
    output: PathBuf,
    /// Image width in pixels (default: the film's; the field of view is kept).
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels (default: the film's).
    #[arg(long)]
    height: Option<u32>,
    /// Load features vlf cannot represent as their nearest equivalent (with a
    /// warning) instead of refusing the scene.
    #[arg(long)]
    approximate: bool,
    /// Set the scene's parameter `$NAME` to VALUE, as `mitsuba -D` does
    /// (overrides its `<default>`; repeatable).
    #[arg(short = 'D', long = "define", value_name = "NAME=VALUE", value_parser = vlf::mitsuba::parse_define)]
    defines: Vec<(String, String)>,
}

/// Runs `vlf reference`.
pub fn run(args: &ReferenceArgs) -> anyhow::Result<()> {
    if args.spp == 0 {
        bail!("--spp must be at least 1");
    }
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("exr" | "png")) {
        bail!(
            "{}: the output must be a .exr or .png file",
            args.output.display()
        );
    }
    let options = LoadOptions {
        approximate: args.approximate,
        defines: args.defines.clone(),
    };
    let loaded = load_file(&args.scene, &options)
        .with_context(|| format!("loading the scene {}", args.scene.display()))?;
    for warning in &loaded.warnings {
        eprintln!("warning: {warning}");
    }
    if let Some(depth) = loaded.max_depth {
        eprintln!(
            "warning: the integrator's max_depth = {depth} is not honoured here: the reference path tracer has no depth limit (vlf build honours it)"
        );
    }
    if loaded.hide_emitters {
        eprintln!(
            "warning: the integrator's hide_emitters is not honoured here: the reference path tracer shows the emitters (vlf render honours it)"
        );
    }
    let scene = loaded.scene;
    let mut view = pick_view(&scene, args.view.as_deref())
        .with_context(|| format!("choosing a view of {}", args.scene.display()))?;
    if let Some(w) = args.width {
        view.width = w;
    }
    if let Some(h) = args.height {
        view.height = h;
    }
    // Re-check the view: a user-given size must be valid too.
    Scene::new(scene.objects.clone(), vec![view.clone()])
        .with_context(|| format!("the requested image size {}x{}", view.width, view.height))?;

    let bar = ProgressBar::new(view.height as u64).with_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} rows, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let start = Instant::now();
    let image = vlf::reference::render(&scene, &view, args.spp, Some(&bar));
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "rendered view '{}' at {}x{}, {} spp in {:.2} s ({:.2} Msamples/s)",
        view.name,
        view.width,
        view.height,
        args.spp,
        seconds,
        view.width as f64 * view.height as f64 * args.spp as f64 / seconds.max(1e-9) / 1e6
    );
    image
        .save(&args.output)
        .with_context(|| format!("writing {}", args.output.display()))?;
    println!("wrote {}", args.output.display());
    Ok(())
}

/// The view named `which` (a sensor id, or else an index), or the first.
fn pick_view(scene: &Scene, which: Option<&str>) -> anyhow::Result<View> {
    let names = || {
        scene
            .views
            .iter()
            .enumerate()
            .map(|(i, v)| format!("{i}: '{}'", v.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let found = match which {
        None => scene.views.first(),
        Some(key) => scene
            .views
            .iter()
            .find(|v| v.name == key)
            .or_else(|| key.parse::<usize>().ok().and_then(|i| scene.views.get(i))),
    };
    match (found, which) {
        (Some(v), _) => Ok(v.clone()),
        (None, None) => bail!("the scene has no sensor"),
        (None, Some(key)) => bail!("no view '{key}' (the views are {})", names()),
    }
}
