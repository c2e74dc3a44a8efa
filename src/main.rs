//! The `vlf` command-line program: build, render, inspect and compare light fields.

mod cli {
    pub mod compare;
    pub mod reference;
    pub mod view;
    pub mod walk;
}

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;
use vlf::build::{
    available_memory, build_field, estimate_build_bytes, peak_resident_bytes, BuildHooks,
};
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::mitsuba::{self, LoadOptions};
use vlf::propagate::{CycleReport, DirectLighting, PropagationParams, Transport};
use vlf::render::{render, Reconstruction, RenderSettings};
use vlf::scene::{Scene, View};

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
    Build(BuildArgs),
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
struct FieldOptions {
    /// Rays per side of each parallel subfield.
    #[arg(short = 'n', long, default_value_t = 300)]
    n: u32,
    /// Vertices per side of the hemicube's top face (directional resolution).
    #[arg(short = 'm', long, default_value_t = 16)]
    m: u32,
    /// Stop when the unshot power falls below this fraction of the emitted power.
    #[arg(long, default_value_t = 0.01)]
    threshold: f32,
    /// Stop after this many cycles (cycle 0 is the emission).
    #[arg(long, default_value_t = 50)]
    max_cycles: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Radiance transport: the paper's push, or the smooth gather.
    #[arg(long, value_enum, default_value_t = Transport::Smooth)]
    transport: Transport,
    /// First bounce from the emitters: through the field (paper) or sampled.
    #[arg(long, value_enum, default_value_t = DirectLighting::Sampled)]
    direct: DirectLighting,
    /// Shadow-ray samples per element and emitter for sampled direct light.
    #[arg(long, default_value_t = 64)]
    direct_samples: u32,
    /// Print time per phase, peak memory and sizes.
    #[arg(long)]
    stats: bool,
}

#[derive(Args, Debug)]
struct BuildArgs {
    /// Scene file (Mitsuba 3 XML).
    scene: PathBuf,
    /// Output field file.
    #[arg(short, long)]
    output: PathBuf,
    /// Replace what vlf cannot represent by the nearest vlf material, with a warning.
    #[arg(long)]
    approximate: bool,
    #[command(flatten)]
    field: FieldOptions,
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
    field: FieldOptions,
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
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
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
        Command::Build(args) => {
            set_threads(args.field.threads)?;
            let loaded = mitsuba::load_file(
                &args.scene,
                &LoadOptions {
                    approximate: args.approximate,
                },
            )?;
            for w in &loaded.warnings {
                eprintln!("warning: {w}");
            }
            let field = build_with_progress(
                &loaded.scene,
                &args.scene.display().to_string(),
                &args.field,
            )?;
            save_field(&field, &args.output, args.field.stats)
        }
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

fn set_threads(threads: Option<usize>) -> Result<()> {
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

fn human_bytes(b: u64) -> String {
    let b = b as f64;
    if b >= 1024.0 * 1024.0 * 1024.0 {
        format!("{:.2} GiB", b / (1024.0 * 1024.0 * 1024.0))
    } else if b >= 1024.0 * 1024.0 {
        format!("{:.1} MiB", b / (1024.0 * 1024.0))
    } else {
        format!("{:.1} KiB", b / 1024.0)
    }
}

fn propagation_params(opts: &FieldOptions) -> Result<PropagationParams> {
    if !(opts.threshold.is_finite() && opts.threshold >= 0.0 && opts.threshold < 1.0) {
        bail!("--threshold {} must lie in [0, 1)", opts.threshold);
    }
    if opts.max_cycles == 0 {
        bail!("--max-cycles must be at least 1");
    }
    Ok(PropagationParams {
        transport: opts.transport,
        direct: opts.direct,
        threshold: opts.threshold,
        max_cycles: opts.max_cycles,
        direct_samples: opts.direct_samples.max(1),
        ..PropagationParams::default()
    })
}

fn fmt_rgb(v: Vec3) -> String {
    format!("{:>9.4} {:>9.4} {:>9.4}", v.x, v.y, v.z)
}

fn build_with_progress(scene: &Scene, name: &str, opts: &FieldOptions) -> Result<LightField> {
    let params = FieldParams {
        n: opts.n,
        m: opts.m,
    };
    params.check().map_err(|e| anyhow!("{e}"))?;
    let prop = propagation_params(opts)?;
    let need = estimate_build_bytes(scene, params);
    let k = vlf::directions::DirectionSet::hemicube(params.m).len();
    eprintln!(
        "field: n = {}, m = {} ({k} directions), about {} T-intersections; needs about {}",
        params.n,
        params.m,
        vlf::field::estimate_tints(scene, params),
        human_bytes(need)
    );
    if let Some(avail) = available_memory() {
        if need > avail {
            bail!(
                "this build needs about {} but only {} is available; lower -n or -m",
                human_bytes(need),
                human_bytes(avail)
            );
        }
    }
    let style = ProgressStyle::with_template("{prefix:>18} [{bar:40}] {pos}/{len} {elapsed}")
        .expect("valid template")
        .progress_chars("=> ");
    let start = Instant::now();
    let current = std::sync::Arc::new(Mutex::new(None::<ProgressBar>));
    let tick_bar = current.clone();
    let tick = move |n: u64| {
        if let Some(b) = tick_bar.lock().expect("progress lock").as_ref() {
            b.inc(n);
        }
    };
    let phase_bar = current.clone();
    let mut phase = |name: &str, len: u64| {
        let mut slot = phase_bar.lock().expect("progress lock");
        if let Some(old) = slot.take() {
            old.finish_and_clear();
        }
        let b = ProgressBar::new(len)
            .with_style(style.clone())
            .with_prefix(name.to_string());
        *slot = Some(b);
    };
    let mut on_cycle = |r: &CycleReport| {
        let line = format!(
            "cycle {:>2}: shot {} | absorbed {} | escaped {} | unshot {} | {:.2} s",
            r.cycle,
            fmt_rgb(r.shot),
            fmt_rgb(r.absorbed),
            fmt_rgb(r.escaped),
            fmt_rgb(r.unshot),
            r.seconds
        );
        match current.lock().expect("progress lock").as_ref() {
            Some(b) if !b.is_hidden() => b.println(line),
            _ => eprintln!("{line}"),
        }
    };
    let field = build_field(
        scene,
        name,
        params,
        &prop,
        &mut BuildHooks {
            phase: &mut phase,
            tick: &tick,
            cycle: &mut on_cycle,
        },
    );
    if let Some(b) = current.lock().expect("progress lock").take() {
        b.finish_and_clear();
    }
    let total = start.elapsed().as_secs_f64();
    let geo = &field.geometry;
    eprintln!(
        "built in {:.2} s: rasterise + link {:.2} s, propagate {:.2} s ({} cycles); {} T-intersections, {} elements",
        total,
        field.build.rasterise_seconds,
        field.build.propagate_seconds,
        field.build.cycles.len(),
        geo.tint_count(),
        geo.elements.len()
    );
    if opts.stats {
        let bytes = field.memory_bytes();
        eprintln!(
            "stats: rays {}, T-intersections {}, elements {}, field {} ({:.1} bytes per T-intersection), peak resident {}",
            geo.ray_count(),
            geo.tint_count(),
            geo.elements.len(),
            human_bytes(bytes),
            bytes as f64 / geo.tint_count().max(1) as f64,
            human_bytes(peak_resident_bytes())
        );
        eprintln!("{}", memory_parts_line(&field));
    }
    Ok(field)
}

fn save_field(field: &LightField, path: &Path, stats: bool) -> Result<()> {
    let start = Instant::now();
    field.save(path)?;
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if stats {
        eprintln!("saved in {:.2} s", start.elapsed().as_secs_f64());
    }
    println!("wrote {} ({})", path.display(), human_bytes(size));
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
    println!("{}", memory_parts_line(&field));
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
    let field = build_with_progress(&scene, "built-in demo (paper_a_front.xml)", &args.field)?;
    save_field(&field, &args.output.join("demo.vlf"), args.field.stats)?;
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

/// The field's memory by part, with bytes per T-intersection for each.
fn memory_parts_line(field: &LightField) -> String {
    let tints = field.geometry.tint_count().max(1) as f64;
    let parts: Vec<String> = field
        .memory_parts()
        .iter()
        .map(|(name, b)| format!("{name} {} ({:.2} B/T)", human_bytes(*b), *b as f64 / tints))
        .collect();
    format!("memory by part: {}", parts.join(", "))
}
