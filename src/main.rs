//! The `vlf` command-line program: build, render, inspect and compare light fields.

mod cli {
    pub mod build;
    pub mod compare;
    pub mod reference;
    pub mod units;
    pub mod view;
    pub mod walk;

    pub use super::set_threads;
}

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use cli::units::{fmt_rgb, human_bytes};
use glam::Vec3;
use std::path::{Path, PathBuf};
use std::time::Instant;
use vlf::build::peak_resident_bytes;
use vlf::fieldfile::LightField;
use vlf::mitsuba;
use vlf::render::{render, Reconstruction, RenderSettings};
use vlf::scene::View;

/// Virtual light fields: global illumination precomputed into parallel ray
/// subfields, then images from any eye position in constant time.
#[derive(Parser, Debug)]
#[command(name = "vlf", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Rasterise a scene into a light field, propagate its light, save it.
    Build(cli::build::BuildArgs),
    /// Render an image of a saved field.
    Render(RenderArgs),
    /// Show a field file's parameters, sizes and per-cycle energy.
    Info(InfoArgs),
    /// Build the built-in demo scene (the paper's Figure 1(a)) and render its views.
    Demo(DemoArgs),
    /// Compare an image with a reference (RMSE, relMSE, FLIP).
    Compare(cli::compare::CompareArgs),
    /// Path-trace ground truth of a scene with the built-in reference renderer.
    Reference(cli::reference::ReferenceArgs),
    /// Walk through a field in a window: move the eye, change the lens, take screenshots.
    View(cli::view::ViewArgs),
    /// Render a key-framed camera path to numbered PNG frames (and a video with ffmpeg).
    Walk(cli::walk::WalkArgs),
}

#[derive(Args, Debug, Clone)]
struct CameraOptions {
    /// A view of the field by name or index (default: the first).
    #[arg(long)]
    view: Option<String>,
    /// Eye position x,y,z (replaces the view's).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    eye: Option<Vec3>,
    /// Point looked at x,y,z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    look_at: Option<Vec3>,
    /// Up vector x,y,z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    up: Option<Vec3>,
    /// Horizontal field of view in degrees.
    #[arg(long)]
    fov: Option<f32>,
    /// Thin-lens aperture radius (0 = pinhole).
    #[arg(long)]
    aperture: Option<f32>,
    /// Distance to the plane in focus.
    #[arg(long)]
    focus_distance: Option<f32>,
    /// Image width in pixels.
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels.
    #[arg(long)]
    height: Option<u32>,
}

#[derive(Args, Debug, Clone)]
struct LookOptions {
    /// Image formation: nearest ray (paper), interpolated (default) or the paper's lens eye.
    #[arg(long, value_enum, default_value_t = Reconstruction::Interpolated)]
    reconstruction: Reconstruction,
    /// Samples per pixel (0: 1 for a pinhole, 16 for a thin lens).
    #[arg(long, default_value_t = 0)]
    spp: u32,
    /// Specular bounces followed through the field per pixel.
    #[arg(long, default_value_t = 2)]
    specular_depth: u32,
    /// Exposure in stops applied before writing.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// March every pixel's ray through the field (interpolated, one sample
    /// per pixel); by default only every fourth pixel's is marched and the
    /// pixels between meet the primitives those met.
    #[arg(long)]
    march_every_pixel: bool,
    /// Extra rays spread over each pixel on an edge (a silhouette, a
    /// shadow's or shading's terminator) of the default one-ray-per-pixel
    /// frame, averaged with the centre ray; 0 keeps one ray per pixel.
    #[arg(long, default_value_t = 4)]
    edge_samples: u32,
}

#[derive(Args, Debug)]
struct RenderArgs {
    /// Field file written by `vlf build`.
    field: PathBuf,
    /// Output image: .png (sRGB) or .exr (linear radiance).
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    camera: CameraOptions,
    #[command(flatten)]
    look: LookOptions,
    /// Print load time, frame time and frames per second over repeated frames.
    #[arg(long)]
    stats: bool,
    /// Frames rendered for --stats.
    #[arg(long, default_value_t = 10)]
    frames: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args, Debug)]
struct InfoArgs {
    /// Field file.
    field: PathBuf,
}

#[derive(Args, Debug)]
struct DemoArgs {
    /// Output directory for the field and its images.
    #[arg(short, long, default_value = "vlf-demo")]
    output: PathBuf,
    #[command(flatten)]
    field: cli::build::FieldOptions,
}

fn parse_vec3(s: &str) -> Result<Vec3, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected x,y,z, got '{s}'"));
    }
    let mut v = [0.0f32; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        *slot = p.parse().map_err(|_| format!("'{p}' is not a number"))?;
        if !slot.is_finite() {
            return Err(format!("'{p}' is not finite"));
        }
    }
    Ok(Vec3::from_array(v))
}

fn main() {
    quiet_on_closed_pipe();
    stop_cleanly_on_signals();
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// Ctrl-C (SIGINT) or SIGTERM stops any command at once: the temporary
/// files of unfinished writes are removed (an output path holds a whole file
/// or none; a build's last checkpoint stays), and the exit status is 128 plus
/// the signal's number (130, 143), as shells report it.
fn stop_cleanly_on_signals() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            vlf::atomic_write::remove_unfinished();
            let name = if signal == SIGINT {
                "SIGINT"
            } else {
                "SIGTERM"
            };
            eprintln!("\ninterrupted by {name}: stopped, no partial output left");
            std::process::exit(128 + signal);
        }
    });
}

/// `vlf info FILE | head` closes stdout early: end quietly, as Unix tools do
/// on SIGPIPE, instead of reporting `println!`'s panic.
fn quiet_on_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Build(args) => cli::build::run(&args),
        Command::Render(args) => {
            set_threads(args.threads)?;
            let start = Instant::now();
            let field = LightField::load(&args.field)?;
            let load_seconds = start.elapsed().as_secs_f64();
            let view = choose_view(&field.views, &args.camera)?;
            let settings = settings_of(&args.look);
            let start = Instant::now();
            let image = render(&field, &view, &settings);
            let first = start.elapsed().as_secs_f64();
            image
                .exposed(args.look.exposure)
                .save(&args.output)
                .with_context(|| "writing the image")?;
            if args.stats {
                let frames = args.frames.max(1);
                let start = Instant::now();
                for _ in 0..frames {
                    std::hint::black_box(render(&field, &view, &settings));
                }
                let per = start.elapsed().as_secs_f64() / frames as f64;
                println!("load: {:.3} s", load_seconds);
                println!("first frame: {:.2} ms", first * 1e3);
                println!(
                    "frame: {:.2} ms over {frames} frames ({:.1} frames/s), {}x{}, {:?}",
                    per * 1e3,
                    1.0 / per,
                    view.width,
                    view.height,
                    settings.reconstruction
                );
                let (_, counts) = vlf::render::render_counted(&field, &view, &settings);
                if counts.marches > 0 {
                    let per = |v: u64| v as f64 / counts.marches as f64;
                    let pixels = view.width as u64 * view.height as u64;
                    let anchors = view.width.div_ceil(2) as u64 * view.height.div_ceil(2) as u64;
                    println!(
                        "marches per frame: {} ({} of {} pixels met among their anchors' primitives, \
                         {:.2} primitives met exactly per pixel between anchors); per march: {:.1} cells, \
                         {:.1} samples read, {:.1} met exactly",
                        counts.marches,
                        counts.met_pixels,
                        pixels,
                        counts.among_tests as f64 / (pixels - anchors).max(1) as f64,
                        per(counts.cells),
                        per(counts.samples),
                        per(counts.tests)
                    );
                }
                let bvh = vlf::bvh::Bvh::from_primitives(&field.geometry.primitives);
                if let Some(c) = vlf::coverage::coverage(&field, &bvh, &view, &settings) {
                    println!(
                        "coverage against exact ray casting: {} of {} pixels agree ({:.2}%); \
                         {} see through to a surface behind, {} see one in front, {} another \
                         object at the same depth",
                        c.agree,
                        c.pixels,
                        100.0 * c.agreement(),
                        c.behind,
                        c.in_front,
                        c.other_object
                    );
                    if !c.behind_pixels.is_empty() {
                        println!("  pixels that see through (x, y): {:?}", c.behind_pixels);
                    }
                }
                println!("field in memory: {}", human_bytes(field.memory_bytes()));
                println!(
                    "peak resident memory: {}",
                    human_bytes(peak_resident_bytes())
                );
            }
            println!("wrote {}", args.output.display());
            Ok(())
        }
        Command::Info(args) => info(&args.field),
        Command::Demo(args) => demo(&args),
        Command::Compare(args) => cli::compare::run(&args),
        Command::Reference(args) => cli::reference::run(&args),
        Command::View(args) => cli::view::run(&args),
        Command::Walk(args) => cli::walk::run(&args),
    }
}

/// Starts `threads` worker threads (default: one per core).
pub fn set_threads(threads: Option<usize>) -> Result<()> {
    if let Some(t) = threads {
        if t == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| anyhow!("cannot start {t} threads: {e}"))?;
    }
    Ok(())
}

fn choose_view(views: &[View], opts: &CameraOptions) -> Result<View> {
    let mut view = match &opts.view {
        Some(name) => {
            let by_name = views.iter().find(|v| &v.name == name);
            let by_index = name.parse::<usize>().ok().and_then(|i| views.get(i));
            by_name.or(by_index).cloned().ok_or_else(|| {
                let names: Vec<String> = views
                    .iter()
                    .enumerate()
                    .map(|(i, v)| format!("{i}: {}", v.name))
                    .collect();
                anyhow!(
                    "no view '{name}' in this field (views: {})",
                    names.join(", ")
                )
            })?
        }
        None => match views.first() {
            Some(v) => v.clone(),
            None if opts.eye.is_some() => {
                View::look_at("cli", Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 40.0, 300, 300)
            }
            None => bail!("the field has no views; give --eye and --look-at"),
        },
    };
    if opts.eye.is_some() || opts.look_at.is_some() || opts.up.is_some() {
        let eye = opts.eye.unwrap_or(view.origin);
        let target = opts.look_at.unwrap_or(eye + view.forward);
        let up = opts.up.unwrap_or(view.up);
        if (target - eye).length() < 1e-6 {
            bail!("--look-at must differ from the eye position");
        }
        if (target - eye)
            .normalize()
            .cross(up.normalize_or_zero())
            .length()
            < 1e-4
        {
            bail!("--up must not be parallel to the viewing direction");
        }
        let mut moved = View::look_at(
            &view.name,
            eye,
            target,
            up,
            view.fov_deg,
            view.width,
            view.height,
        );
        moved.fov_axis = view.fov_axis;
        moved.aperture_radius = view.aperture_radius;
        moved.focus_distance = if opts.look_at.is_some() {
            (target - eye).length()
        } else {
            view.focus_distance
        };
        view = moved;
    }
    if let Some(f) = opts.fov {
        if !(f > 0.0 && f < 180.0) {
            bail!("--fov {f} must lie in (0, 180) degrees");
        }
        view.fov_deg = f;
        view.fov_axis = vlf::scene::FovAxis::X;
    }
    if let Some(a) = opts.aperture {
        if !(a.is_finite() && a >= 0.0) {
            bail!("--aperture {a} must be >= 0");
        }
        view.aperture_radius = a;
    }
    if let Some(d) = opts.focus_distance {
        if !(d.is_finite() && d > 0.0) {
            bail!("--focus-distance {d} must be > 0");
        }
        view.focus_distance = d;
    }
    for (name, value) in [("--width", opts.width), ("--height", opts.height)] {
        if let Some(v) = value {
            if v == 0 || v > 16384 {
                bail!("{name} {v} must lie in 1..=16384");
            }
        }
    }
    if let Some(w) = opts.width {
        view.width = w;
    }
    if let Some(h) = opts.height {
        view.height = h;
    }
    Ok(view)
}

fn settings_of(look: &LookOptions) -> RenderSettings {
    RenderSettings {
        reconstruction: look.reconstruction,
        samples: look.spp,
        specular_depth: look.specular_depth,
        march_every_pixel: look.march_every_pixel,
        edge_samples: look.edge_samples,
        ..RenderSettings::default()
    }
}

fn info(path: &Path) -> Result<()> {
    let field = LightField::load(path)?;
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
    println!("{}", cli::build::memory_parts_line(&field));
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

fn demo(args: &DemoArgs) -> Result<()> {
    set_threads(args.field.threads)?;
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("creating {}", args.output.display()))?;
    let scene = mitsuba::demo_scene();
    let (field, _) = cli::build::build_with_progress(
        &scene,
        "built-in demo (paper_a_front.xml)",
        &args.field,
        args.field.max_memory,
        None,
    )?;
    cli::build::save_field(&field, &args.output.join("demo.vlf"), args.field.stats)?;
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
