//! `vlf render`: one image of a saved field from one of its views or a
//! moved eye, with frame statistics (`--stats`).

use super::units::human_bytes;
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use glam::Vec3;
use std::path::PathBuf;
use std::time::Instant;
use vlf::build::peak_resident_bytes;
use vlf::fieldfile::LightField;
use vlf::render::{render, Reconstruction, RenderSettings, ThinLens, Visibility};
use vlf::scene::View;

#[derive(Args, Debug, Clone)]
pub struct CameraOptions {
    /// A view of the field by name or index (default: the first).
    #[arg(long)]
    pub view: Option<String>,
    /// Eye position x,y,z (replaces the view's).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<Vec3>,
    /// Point looked at x,y,z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_at: Option<Vec3>,
    /// Up vector x,y,z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: Option<Vec3>,
    /// Horizontal field of view in degrees.
    #[arg(long)]
    pub fov: Option<f32>,
    /// Thin-lens aperture radius (0 = pinhole).
    #[arg(long)]
    pub aperture: Option<f32>,
    /// Distance to the plane in focus.
    #[arg(long)]
    pub focus_distance: Option<f32>,
    /// Image width in pixels.
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height in pixels.
    #[arg(long)]
    pub height: Option<u32>,
}

#[derive(Args, Debug, Clone)]
pub struct LookOptions {
    /// Image formation: nearest ray (paper), interpolated (default) or the paper's lens eye.
    #[arg(long, value_enum, default_value_t = Reconstruction::Interpolated)]
    pub reconstruction: Reconstruction,
    /// Samples per pixel (0: 1 for a pinhole, 16 for a thin lens).
    #[arg(long, default_value_t = 0)]
    pub spp: u32,
    /// Specular bounces followed through the field per pixel.
    #[arg(long, default_value_t = 2)]
    pub specular_depth: u32,
    /// Exposure in stops applied before writing.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f32,
    /// March every pixel's ray through the field (interpolated, one sample
    /// per pixel); by default only every fourth pixel's is marched and the
    /// pixels between meet the primitives those met.
    #[arg(long)]
    pub march_every_pixel: bool,
    /// Extra rays spread over each pixel on an edge (a silhouette, a
    /// shadow's or shading's terminator) of the default one-ray-per-pixel
    /// frame, averaged with the centre ray; 0 keeps one ray per pixel.
    #[arg(long, default_value_t = 4)]
    pub edge_samples: u32,
    /// Show the emitters and the environment seen straight from the eye
    /// black, as Mitsuba's `hide_emitters` (a scene whose integrator sets
    /// it is rendered so without this).
    #[arg(long)]
    pub hide_emitters: bool,
    /// How the interpolated eye forms a thin lens's depth of field: every
    /// lens ray marched and shaded (sampled, 16 a pixel, default) or each
    /// lens ray followed across the pinhole frame by its depth and marched
    /// only behind edges (traced: same FLIP, 2.5-5x faster).
    #[arg(long, value_enum, default_value_t = ThinLens::Sampled)]
    pub thin_lens: ThinLens,
    /// How the interpolated eye finds the surface each ray meets: cast
    /// exactly through a hierarchy over the field's primitives (exact,
    /// default) or marched through the field's subfields, as the paper's
    /// eye looks rays up (field).
    #[arg(long, value_enum, default_value_t = Visibility::Exact)]
    pub visibility: Visibility,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Field file written by `vlf build`.
    pub field: PathBuf,
    /// Output image: .png (sRGB) or .exr (linear radiance).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub camera: CameraOptions,
    #[command(flatten)]
    pub look: LookOptions,
    /// Print load time, frame time and frames per second over repeated frames.
    #[arg(long)]
    pub stats: bool,
    /// Frames rendered for --stats.
    #[arg(long, default_value_t = 10)]
    pub frames: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Memory for the field's subfields (e.g. 512M, 2G): a field whose
    /// subfields need more is read from its file a subfield at a time, on
    /// first use, into a cache of this size (default: half the memory this
    /// process may still take, its cgroup's limit and `prlimit --data`
    /// included).
    #[arg(long, value_name = "SIZE", value_parser = super::units::parse_size)]
    pub memory_budget: Option<u64>,
    /// Read the subfields from the file on first use whatever the budget
    /// (into a cache of the budget's size).
    #[arg(long)]
    pub lazy: bool,
}

/// The field file at `path`, its subfields read on first use where they
/// need more than `budget` bytes (default: [`default_budget`]).
pub fn load_field(path: &std::path::Path, budget: Option<u64>) -> Result<LightField> {
    Ok(LightField::load_within(
        path,
        budget.unwrap_or_else(default_budget),
    )?)
}

/// Half the memory this process may still take (all of it, so every field
/// is held whole, where that is unknown): under heavy churn the resident
/// set was measured at up to twice the cache's budget (docs/scale.md).
pub fn default_budget() -> u64 {
    vlf::memory::memory_headroom().map_or(u64::MAX, |m| m / 2)
}

/// Fails with the first subfield that could not be read (naming the file
/// and the subfield), where one failed after the field was loaded.
pub fn check_read(field: &LightField) -> Result<()> {
    match field.read_error() {
        Some(e) => bail!("{e} (found when it was first read, after the file was loaded)"),
        None => Ok(()),
    }
}

/// Runs `vlf render`.
pub fn run(args: &RenderArgs) -> Result<()> {
    super::set_threads(args.threads)?;
    let start = Instant::now();
    let field = match args.lazy {
        false => load_field(&args.field, args.memory_budget)?,
        true => LightField::load_lazily(
            &args.field,
            args.memory_budget.unwrap_or_else(default_budget),
        )?,
    };
    let load_seconds = start.elapsed().as_secs_f64();
    let view = choose_view(&field.views, &args.camera)?;
    let settings = settings_of(&args.look);
    let start = Instant::now();
    let image = render(&field, &view, &settings);
    let first = start.elapsed().as_secs_f64();
    check_read(&field)?;
    image
        .exposed(args.look.exposure)
        .save(&args.output)
        .with_context(|| "writing the image")?;
    if args.stats {
        print_stats(args, &field, &view, &settings, (load_seconds, first))?;
    }
    println!("wrote {}", args.output.display());
    Ok(())
}

/// What `--stats` prints: load and frame times, what a frame marched, its
/// coverage against exact ray casting, memory, and the subfield cache.
fn print_stats(
    args: &RenderArgs,
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    (load_seconds, first): (f64, f64),
) -> Result<()> {
    let frames = args.frames.max(1);
    let start = Instant::now();
    for _ in 0..frames {
        std::hint::black_box(render(field, view, settings));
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
    print_marches(field, view, settings);
    // (The hierarchy exact visibility casts through, built once.)
    let bvh = field.geometry.exact_bvh();
    if let Some(c) = vlf::render::coverage::coverage(field, bvh, view, settings) {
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
    check_read(field)?;
    println!("field in memory: {}", human_bytes(field.memory_bytes()));
    if let Some(lazy) = &field.geometry.lazy {
        let s = lazy.stats();
        println!(
            "subfields read on first use: {} of {} decoded ({} decodes, {} dropped), \
             cache holds {} (peak {}) of a {} budget",
            s.distinct,
            s.subfields,
            s.decodes,
            s.evictions,
            human_bytes(s.held),
            human_bytes(s.peak),
            human_bytes(s.budget)
        );
    }
    println!(
        "peak resident memory: {}",
        human_bytes(peak_resident_bytes())
    );
    Ok(())
}

/// What one frame's marches did (nothing where it marched nothing).
fn print_marches(field: &LightField, view: &View, settings: &RenderSettings) {
    let (_, counts) = vlf::render::render_counted(field, view, settings);
    if counts.casts > 0 {
        println!(
            "rays cast per frame: {} (the hierarchy over the primitives: {})",
            counts.casts,
            human_bytes(field.geometry.exact_bvh().memory_bytes() as u64)
        );
    }
    if counts.marches == 0 {
        return;
    }
    let per = |v: u64| v as f64 / counts.marches as f64;
    let pixels = view.width as u64 * view.height as u64;
    let anchors = view.width.div_ceil(2) as u64 * view.height.div_ceil(2) as u64;
    println!(
        "marches per frame: {} ({} of {} pixels met among their anchors' primitives, \
             {:.2} primitives met exactly per pixel between anchors); per march: {:.1} cells, \
             {:.1} samples read, {:.1} met exactly, {:.1} mesh triangles walked",
        counts.marches,
        counts.met_pixels,
        pixels,
        counts.among_tests as f64 / (pixels - anchors).max(1) as f64,
        per(counts.cells),
        per(counts.samples),
        per(counts.tests),
        per(counts.walk_steps)
    );
}

/// The three numbers of `x,y,z`, each finite.
pub fn parse_vec3(s: &str) -> Result<Vec3, String> {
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

/// The view `opts` choose among `views`, moved and changed as they say.
pub fn choose_view(views: &[View], opts: &CameraOptions) -> Result<View> {
    let mut view = starting_view(views, opts)?;
    if opts.eye.is_some() || opts.look_at.is_some() || opts.up.is_some() {
        view = moved_view(&view, opts)?;
    }
    apply_lens_options(&mut view, opts)?;
    apply_film_size(&mut view, opts)?;
    Ok(view)
}

/// The view `--view` names (by name or index), else the field's first; a
/// default one where the field has none but `--eye` is given.
fn starting_view(views: &[View], opts: &CameraOptions) -> Result<View> {
    Ok(match &opts.view {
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
    })
}

/// `view` moved to `--eye`, turned to `--look-at` and `--up` (each defaulting
/// to the view's own), keeping its lens; looking at a point focuses on it.
fn moved_view(view: &View, opts: &CameraOptions) -> Result<View> {
    let eye = opts.eye.unwrap_or(view.origin);
    let target = opts.look_at.unwrap_or(eye + view.forward);
    let up = opts.up.unwrap_or(view.up);
    let mut moved = View::look_at(
        &view.name,
        eye,
        target,
        up,
        view.fov_deg,
        view.width,
        view.height,
    );
    if moved.focus_distance < 1e-6 * eye.abs().max_element().max(1.0) {
        bail!("--look-at must differ from the eye position");
    }
    let up_unit = (up / up.abs().max_element().max(f32::MIN_POSITIVE)).normalize_or_zero();
    if moved.forward.cross(up_unit).length() < 1e-4 || moved.up == Vec3::ZERO {
        bail!("--up must not be parallel to the viewing direction");
    }
    moved.fov_axis = view.fov_axis;
    moved.aperture_radius = view.aperture_radius;
    moved.focus_distance = if opts.look_at.is_some() {
        (target - eye).length()
    } else {
        view.focus_distance
    };
    Ok(moved)
}

/// Sets the field of view, aperture and focus distance `opts` give, each checked.
fn apply_lens_options(view: &mut View, opts: &CameraOptions) -> Result<()> {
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
    Ok(())
}

/// Sets the film size `--width` and `--height` give, both checked first.
fn apply_film_size(view: &mut View, opts: &CameraOptions) -> Result<()> {
    check_film_size(opts.width, opts.height)?;
    if let Some(w) = opts.width {
        view.width = w;
    }
    if let Some(h) = opts.height {
        view.height = h;
    }
    Ok(())
}

/// Checks the `--width` and `--height` given: each in 1..=16384 pixels.
pub fn check_film_size(width: Option<u32>, height: Option<u32>) -> Result<()> {
    for (name, value) in [("--width", width), ("--height", height)] {
        if let Some(v) = value {
            if v == 0 || v > 16384 {
                bail!("{name} {v} must lie in 1..=16384");
            }
        }
    }
    Ok(())
}

/// The render settings `look` asks for.
pub fn settings_of(look: &LookOptions) -> RenderSettings {
    RenderSettings {
        reconstruction: look.reconstruction,
        samples: look.spp,
        specular_depth: look.specular_depth,
        march_every_pixel: look.march_every_pixel,
        edge_samples: look.edge_samples,
        hide_emitters: look.hide_emitters,
        thin_lens: look.thin_lens,
        visibility: look.visibility,
        ..RenderSettings::default()
    }
}
