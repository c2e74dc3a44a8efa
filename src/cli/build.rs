//! `vlf build`: a scene rasterised and propagated into a field file, with
//! progress bars, the memory check, checkpoints and resumption.

use super::units::{fmt_rgb, human_bytes, parse_size};
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use vlf::build::checkpoint::{Checkpoint, Resumed};
use vlf::build::{
    available_memory, build_field_resumable, estimate_build_parts_held, peak_resident_bytes,
    BuildHooks,
};
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::mitsuba::{self, LoadOptions};
use vlf::propagate::{CycleReport, DirectLighting, PropagationParams, Transport};
use vlf::scene::Scene;

/// Runs `vlf build`.
#[cfg(not(feature = "mpi"))]
pub fn run(args: &BuildArgs) -> Result<()> {
    run_as(args, &Ranks::alone())
}

/// Runs `vlf build` as one rank of an MPI job (`mpirun -np K vlf build
/// ...`; started alone, a job of one): a rank that fails stops them all.
#[cfg(feature = "mpi")]
pub fn run(args: &BuildArgs) -> Result<()> {
    use vlf::propagate::Share;
    let mpi = vlf::propagate::distributed::Mpi::init().map_err(|e| anyhow!("{e}"))?;
    let received = || mpi.received_bytes();
    let result = run_as(
        args,
        &Ranks {
            share: &mpi,
            received: &received,
        },
    );
    if mpi.ranks() > 1 {
        match &result {
            Err(e) => {
                eprintln!(
                    "error: rank {} of {}: {}; stopping every rank",
                    mpi.rank(),
                    mpi.ranks(),
                    super::error_text(e)
                );
                mpi.abort(1);
            }
            // Rank 0 may still be writing the field: the job ends with it.
            Ok(()) => mpi.barrier(),
        }
    }
    result
}

/// The processes a build runs on, and the bytes this one received from the others.
pub struct Ranks<'a> {
    /// How the work is split (one process: [`Alone`](vlf::propagate::Alone)).
    pub share: &'a dyn vlf::propagate::Share,
    /// Bytes received from the other processes so far.
    pub received: &'a dyn Fn() -> u64,
}

impl Ranks<'static> {
    /// One process.
    pub fn alone() -> Self {
        Ranks {
            share: &vlf::propagate::Alone,
            received: &|| 0,
        }
    }
}

fn run_as(args: &BuildArgs, ranks: &Ranks) -> Result<()> {
    let (rank, count) = (ranks.share.rank(), ranks.share.ranks());
    if count > 1 && (args.checkpoint.is_some() || args.resume.is_some()) {
        bail!("--checkpoint and --resume are not supported with more than one MPI rank ({count})");
    }
    super::set_threads(args.field.threads)?;
    vlf::atomic_write::check_destination(&args.output)
        .with_context(|| format!("cannot write the field to {}", args.output.display()))?;
    let loaded = mitsuba::load_file(
        &args.scene,
        &LoadOptions {
            approximate: args.approximate,
            defines: args.defines.clone(),
        },
    )?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    let mut field_options = args.field.clone();
    if let Some(depth) = loaded.max_depth {
        if depth < field_options.max_cycles {
            eprintln!(
                "integrator max_depth = {depth}: propagating {depth} cycle(s), {}",
                depth_meaning(depth)
            );
            field_options.max_cycles = depth;
        }
    }
    let checkpoint = match (&args.checkpoint, &args.resume) {
        (Some(dir), _) => Some((dir.as_path(), false)),
        (None, Some(dir)) => Some((dir.as_path(), true)),
        (None, None) => None,
    };
    let (mut field, checkpoint) = build_with_progress_as(
        &loaded.scene,
        &args.scene.display().to_string(),
        &field_options,
        field_options.max_memory,
        checkpoint,
        ranks,
    )?;
    if args.reproducible {
        field.build.clear_timings();
    }
    field.build.hide_emitters = loaded.hide_emitters;
    if count > 1 && args.field.stats {
        eprintln!("rank {rank} of {count}: {}", rank_line(&field, ranks));
    }
    if field.geometry.partition.is_some() {
        // Each rank holds its own subfields: rank 0 writes the file as
        // the others send theirs.
        save_field_shared(&field, &args.output, args.field.stats, ranks.share)?;
        return Ok(());
    }
    if rank != 0 {
        // Every rank holds the same field: rank 0 writes it.
        return Ok(());
    }
    save_field(&field, &args.output, args.field.stats)?;
    if let Some(c) = checkpoint {
        c.remove()?;
    }
    Ok(())
}

/// What `--stats` prints of each rank of a build on several: its peak,
/// what it received, and what of the field it holds.
fn rank_line(field: &LightField, ranks: &Ranks) -> String {
    let g = &field.geometry;
    let held = (0..g.subfields.len()).filter(|&k| g.holds(k)).count();
    let held_tints: u64 = g.subfields.iter().map(|s| s.len() as u64).sum();
    let exchanged = g.partition.as_ref().map_or(0, |p| {
        p.exchanged_slots.load(std::sync::atomic::Ordering::Relaxed)
    });
    format!(
        "peak resident {}, received {} from the other ranks ({} elements, {} specular values; holds {held} of {} subfields, {held_tints} of {} T-intersections; {exchanged} specular values exchanged each cycle)",
        human_bytes(peak_resident_bytes()),
        human_bytes((ranks.received)()),
        g.elements.len(),
        field.radiance.slots.iter().map(|s| s.len()).sum::<usize>(),
        g.subfields.len(),
        g.tint_count(),
    )
}

/// What a Mitsuba `max_depth` of `depth` leaves in the field: cycle 0 is
/// the emission and each further cycle one more bounce.
pub fn depth_meaning(depth: u32) -> String {
    match depth {
        0 | 1 => "the emitters alone (no reflected light)".into(),
        2 => "the emitters and direct light".into(),
        d => format!(
            "the emitters, direct light and {} indirect bounce(s)",
            d - 2
        ),
    }
}

/// Resolution and propagation settings shared by `vlf build` and `vlf demo`.
#[derive(Args, Debug, Clone)]
pub struct FieldOptions {
    /// Rays per side of each parallel subfield.
    #[arg(short = 'n', long, default_value_t = 300)]
    pub n: u32,
    /// Vertices per side of the hemicube's top face (directional resolution).
    #[arg(short = 'm', long, default_value_t = 16)]
    pub m: u32,
    /// Stop when the unshot power falls below this fraction of the emitted power.
    #[arg(long, default_value_t = 0.01)]
    pub threshold: f32,
    /// Stop after this many cycles (cycle 0 is the emission).
    #[arg(long, default_value_t = 50)]
    pub max_cycles: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Radiance transport: the paper's push, or the smooth gather.
    #[arg(long, value_enum, default_value_t = Transport::Smooth)]
    pub transport: Transport,
    /// First bounce from the emitters: through the field (paper) or sampled.
    #[arg(long, value_enum, default_value_t = DirectLighting::Sampled)]
    pub direct: DirectLighting,
    /// Shadow-ray samples per element and emitter for sampled direct light.
    #[arg(long, default_value_t = 64)]
    pub direct_samples: u32,
    /// Print time per phase, peak memory and sizes.
    #[arg(long)]
    pub stats: bool,
    /// Refuse a build whose memory estimate exceeds SIZE (e.g. 512M, 2G).
    #[arg(long, value_name = "SIZE", value_parser = parse_size)]
    pub max_memory: Option<u64>,
}

/// `vlf build`'s arguments.
#[derive(Args, Debug)]
pub struct BuildArgs {
    /// Scene file (Mitsuba 3 XML).
    pub scene: PathBuf,
    /// Output field file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace what vlf cannot represent by the nearest vlf material, with a warning.
    #[arg(long)]
    pub approximate: bool,
    /// Set the scene's parameter `$NAME` to VALUE, as `mitsuba -D` does
    /// (overrides its `<default>`; repeatable).
    #[arg(short = 'D', long = "define", value_name = "NAME=VALUE", value_parser = mitsuba::parse_define)]
    pub defines: Vec<(String, String)>,
    /// Save a checkpoint into DIR after rasterisation and after every cycle
    /// (starting over if DIR holds one); removed once the field is written.
    #[arg(long, value_name = "DIR", conflicts_with = "resume")]
    pub checkpoint: Option<PathBuf>,
    /// Continue the build checkpointed in DIR (the same command with
    /// --resume DIR instead of --checkpoint DIR), and go on checkpointing there.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Leave timings and peak memory out of the field file, so the same
    /// scene and settings always give the same bytes.
    #[arg(long)]
    pub reproducible: bool,
    #[command(flatten)]
    pub field: FieldOptions,
}

/// The propagation settings of `opts`, checked.
pub fn propagation_params(opts: &FieldOptions) -> Result<PropagationParams> {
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

/// Saves `field` to `path` (atomically) and says so.
pub fn save_field(field: &LightField, path: &Path, stats: bool) -> Result<()> {
    let start = Instant::now();
    field.save(path)?;
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if stats {
        eprintln!(
            "saved in {:.2} s; peak resident with saving {}",
            start.elapsed().as_secs_f64(),
            human_bytes(peak_resident_bytes())
        );
    }
    println!("wrote {} ({})", path.display(), human_bytes(size));
    Ok(())
}

/// [`save_field`] by every rank of a partitioned build (rank 0 writes and
/// reports; with `stats` every rank prints its peak with saving).
fn save_field_shared(
    field: &LightField,
    path: &Path,
    stats: bool,
    share: &dyn vlf::propagate::Share,
) -> Result<()> {
    let start = Instant::now();
    field.save_shared(path, share)?;
    if stats {
        eprintln!(
            "rank {} of {}: saved in {:.2} s; peak resident with saving {}",
            share.rank(),
            share.ranks(),
            start.elapsed().as_secs_f64(),
            human_bytes(peak_resident_bytes())
        );
    }
    if share.rank() == 0 {
        let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        println!("wrote {} ({})", path.display(), human_bytes(size));
    }
    Ok(())
}

/// The field's memory by part, with bytes per T-intersection for each.
pub fn memory_parts_line(field: &LightField) -> String {
    let tints = field.geometry.tint_count().max(1) as f64;
    let parts: Vec<String> = field
        .memory_parts()
        .iter()
        .map(|(name, b)| format!("{name} {} ({:.2} B/T)", human_bytes(*b), *b as f64 / tints))
        .collect();
    format!("memory by part: {}", parts.join(", "))
}

/// Builds `scene` with progress bars and the cycles' books on stderr,
/// refusing before any allocation a build that will not fit in memory (or in
/// `max_memory`); with `checkpoint`, resuming what it holds when `resume`.
pub fn build_with_progress(
    scene: &Scene,
    name: &str,
    opts: &FieldOptions,
    max_memory: Option<u64>,
    checkpoint: Option<(&Path, bool)>,
) -> Result<(LightField, Option<Checkpoint>)> {
    build_with_progress_as(scene, name, opts, max_memory, checkpoint, &Ranks::alone())
}

/// The build's memory estimate, printed (by the first rank) and checked
/// against `--max-memory` and the memory available: a build that will not
/// fit is refused before anything is allocated, saying how much it needs.
/// A process of a partitioned build needs its own subfields' share; the
/// processes on one machine must fit its memory together.
fn check_memory(
    scene: &Scene,
    params: FieldParams,
    prop: &vlf::propagate::PropagationParams,
    max_memory: Option<u64>,
    share: &dyn vlf::propagate::Share,
) -> Result<vlf::build::MemoryEstimate> {
    let (rank, ranks) = (share.rank(), share.ranks());
    let k = vlf::field::directions::DirectionSet::hemicube(params.m).len();
    let held = if ranks > 1 && vlf::build::partitionable(scene, prop) {
        // As `FieldGeometry::build_shared` splits them.
        let primitives = vlf::field::primitive::primitives_of(scene);
        let directions = vlf::field::directions::DirectionSet::hemicube(params.m);
        let (part, weights) = vlf::field::partition::Partition::of_scene(
            scene,
            &primitives,
            &directions,
            rank,
            ranks,
        );
        part.held_share(&weights)
    } else {
        1.0
    };
    let now = vlf::build::current_resident_bytes();
    let parts = estimate_build_parts_held(scene, params, now, held);
    let need = parts.total();
    let (here, together) = on_this_machine(share, need);
    if rank == 0 {
        let whose = if ranks > 1 {
            format!(" per process (this one; {here} of the {ranks} on this machine need about {} together)", human_bytes(together))
        } else {
            String::new()
        };
        eprintln!(
            "field: n = {}, m = {} ({k} directions), about {} T-intersections; needs about {}{whose} (holding {} now)",
            params.n,
            params.m,
            vlf::field::estimate_tints(scene, params),
            human_bytes(need),
            human_bytes(now)
        );
    }
    if let Some(limit) = max_memory {
        if need > limit {
            bail!(
                "this build needs about {}{}, more than --max-memory {}; lower -n or -m",
                human_bytes(need),
                if ranks > 1 { " per process" } else { "" },
                human_bytes(limit)
            );
        }
    }
    if let Some(avail) = available_memory() {
        if together > avail {
            let (what, fix) = if here > 1 {
                (
                    format!(
                        "the {here} processes on this machine need about {} together",
                        human_bytes(together)
                    ),
                    ", or run the processes on more machines",
                )
            } else {
                (format!("this build needs about {}", human_bytes(need)), "")
            };
            bail!(
                "{what} but only {} is available; lower -n or -m{fix}",
                human_bytes(avail)
            );
        }
    }
    Ok(parts)
}

/// How many of the processes of `share` run on this machine (by host
/// name), and what they `need` together (each process passing its own).
fn on_this_machine(share: &dyn vlf::propagate::Share, need: u64) -> (usize, u64) {
    if share.ranks() <= 1 {
        return (1, need);
    }
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let mut mine = need.to_le_bytes().to_vec();
    mine.extend_from_slice(host.trim().as_bytes());
    let all = share.all_gather(&mine);
    let same: Vec<u64> = all
        .iter()
        .filter(|b| b.len() >= 8 && b[8..] == mine[8..])
        .map(|b| u64::from_le_bytes(b[..8].try_into().expect("8 bytes")))
        .collect();
    (same.len().max(1), same.iter().sum::<u64>().max(need))
}

/// One cycle's books as `vlf build` prints them.
fn cycle_line(r: &CycleReport) -> String {
    format!(
        "cycle {:>2}: shot {} | absorbed {} | escaped {} | unshot {} | residual {} | {:.2} s",
        r.cycle,
        fmt_rgb(r.shot),
        fmt_rgb(r.absorbed),
        fmt_rgb(r.escaped),
        fmt_rgb(r.unshot),
        fmt_rgb(r.residual),
        r.seconds
    )
}

/// `--stats` after a build: the field's parts and bytes per
/// T-intersection, the memory estimate's parts, and the peak resident
/// memory as each phase ended (`phase_peaks`: each phase's name and the
/// mark as it began).
fn print_build_stats(
    field: &LightField,
    parts: &vlf::build::MemoryEstimate,
    phase_peaks: &[(String, u64)],
) {
    let geo = &field.geometry;
    let bytes = field.memory_bytes();
    // A partitioned build's rank 0 states its own subfields' part.
    let (whose, tints) = match &geo.partition {
        None => (String::new(), geo.tint_count()),
        Some(p) => (
            format!(" (rank 0 of {}: its own subfields)", p.ranks),
            geo.subfields.iter().map(|s| s.len() as u64).sum(),
        ),
    };
    eprintln!(
        "stats{whose}: rays {}, T-intersections {tints}, elements {}, field {} ({:.1} bytes per T-intersection), peak resident {}",
        geo.ray_count(),
        geo.elements.len(),
        human_bytes(bytes),
        bytes as f64 / tints.max(1) as f64,
        human_bytes(peak_resident_bytes())
    );
    if geo.partition.is_none() {
        eprintln!("{}", memory_parts_line(field));
    }
    eprintln!(
        "memory estimate: process {}, primitives {}, textures {}, rasterise + link {}, propagation {}",
        human_bytes(parts.process),
        human_bytes(parts.primitives),
        human_bytes(parts.textures),
        human_bytes(parts.geometry),
        human_bytes(parts.propagation)
    );
    // Each entry holds the mark at the start of its phase: the next
    // entry's (or the end's) is the mark as it ended.
    let ends = phase_peaks
        .iter()
        .skip(1)
        .map(|(_, b)| *b)
        .chain([peak_resident_bytes()]);
    let by_phase: Vec<String> = phase_peaks
        .iter()
        .zip(ends)
        .map(|((name, _), end)| format!("{name} {}", human_bytes(end)))
        .collect();
    eprintln!("peak resident as each phase ended: {}", by_phase.join(", "));
}

/// [`build_with_progress`] as one of `ranks` (only rank 0 shows progress
/// and the books; with `--stats` each rank prints the bytes it received
/// per cycle).
pub fn build_with_progress_as(
    scene: &Scene,
    name: &str,
    opts: &FieldOptions,
    max_memory: Option<u64>,
    checkpoint: Option<(&Path, bool)>,
    ranks: &Ranks,
) -> Result<(LightField, Option<Checkpoint>)> {
    let (rank, count) = (ranks.share.rank(), ranks.share.ranks());
    let shown = rank == 0;
    let params = FieldParams {
        n: opts.n,
        m: opts.m,
    };
    params.check().map_err(|e| anyhow!("{e}"))?;
    let prop = propagation_params(opts)?;
    let parts = check_memory(scene, params, &prop, max_memory, ranks.share)?;
    let start = Instant::now();
    let mut bars = PhaseBars::new(shown);
    let tick = bars.ticker();
    let print = bars.printer();
    let received_before = std::cell::Cell::new(0u64);
    let mut phase = |name: &str, len: u64| {
        if count > 1 && opts.stats && name == "cycle 1" {
            // What the ranks exchanged to build the geometry and the statics.
            let now = (ranks.received)();
            eprintln!("rank {rank} of {count}: setup received {now} bytes");
            received_before.set(now);
        }
        bars.start(name, len)
    };
    let mut on_cycle = |r: &CycleReport| {
        if count > 1 && opts.stats {
            let now = (ranks.received)();
            eprintln!(
                "rank {rank} of {count}: cycle {} received {} bytes",
                r.cycle,
                now - received_before.get()
            );
            received_before.set(now);
        }
        if shown {
            print(cycle_line(r));
        }
    };
    let (checkpoint, resumed) = match checkpoint {
        Some((dir, resume)) => {
            let (c, r) = open_checkpoint(dir, resume, scene, name, params, &prop, &mut on_cycle)?;
            (Some(c), r)
        }
        None => (None, None),
    };
    let field = build_field_resumable(
        scene,
        name,
        params,
        &prop,
        &mut BuildHooks {
            phase: &mut phase,
            tick: &tick,
            cycle: &mut on_cycle,
        },
        resumed,
        checkpoint.as_ref(),
        ranks.share,
    )?;
    let phase_peaks = bars.finish();
    if shown {
        print_build_summary(&field, start.elapsed().as_secs_f64());
        if opts.stats {
            print_build_stats(&field, &parts, &phase_peaks);
        }
    }
    Ok((field, checkpoint))
}

/// The line a finished build prints: its time by phase and its size.
fn print_build_summary(field: &LightField, seconds: f64) {
    eprintln!(
        "built in {:.2} s: rasterise + link {:.2} s, propagate {:.2} s ({} cycles); {} T-intersections, {} elements",
        seconds,
        field.build.rasterise_seconds,
        field.build.propagate_seconds,
        field.build.cycles.len(),
        field.geometry.tint_count(),
        field.geometry.elements.len()
    );
}

/// The build's progress bars, one per phase (hidden where this process
/// shows no progress), and the high-water mark of resident memory as each
/// phase ended (for `--stats`).
struct PhaseBars {
    current: Arc<Mutex<Option<ProgressBar>>>,
    style: ProgressStyle,
    shown: bool,
    peaks: Vec<(String, u64)>,
}

impl PhaseBars {
    /// No bar yet.
    fn new(shown: bool) -> Self {
        PhaseBars {
            current: Arc::new(Mutex::new(None)),
            style: ProgressStyle::with_template("{prefix:>18} [{bar:40}] {pos}/{len} {elapsed}")
                .expect("valid template")
                .progress_chars("=> "),
            shown,
            peaks: Vec::new(),
        }
    }

    /// Advances the current phase's bar (from any thread).
    fn ticker(&self) -> impl Fn(u64) + Sync {
        let current = self.current.clone();
        move |n| {
            if let Some(b) = current.lock().expect("progress lock").as_ref() {
                b.inc(n);
            }
        }
    }

    /// Prints a line above the current bar (or alone, with none shown).
    fn printer(&self) -> impl Fn(String) {
        let current = self.current.clone();
        move |line| match current.lock().expect("progress lock").as_ref() {
            Some(b) if !b.is_hidden() => b.println(line),
            _ => eprintln!("{line}"),
        }
    }

    /// Ends the current phase and starts phase `name` of `len` steps.
    fn start(&mut self, name: &str, len: u64) {
        self.peaks.push((name.to_string(), peak_resident_bytes()));
        let mut slot = self.current.lock().expect("progress lock");
        if let Some(old) = slot.take() {
            old.finish_and_clear();
        }
        let bar = if self.shown {
            ProgressBar::new(len)
        } else {
            ProgressBar::hidden()
        };
        *slot = Some(
            bar.with_style(self.style.clone())
                .with_prefix(name.to_string()),
        );
    }

    /// Clears the last bar; the resident peak as each phase ended.
    fn finish(self) -> Vec<(String, u64)> {
        if let Some(b) = self.current.lock().expect("progress lock").take() {
            b.finish_and_clear();
        }
        self.peaks
    }
}

/// The checkpoint directory of this build and, when resuming, what it
/// holds, with the books of the cycles it already closed replayed through
/// `on_cycle`.
fn open_checkpoint(
    dir: &Path,
    resume: bool,
    scene: &Scene,
    name: &str,
    params: FieldParams,
    prop: &PropagationParams,
    on_cycle: &mut dyn FnMut(&CycleReport),
) -> Result<(Checkpoint, Option<Resumed>)> {
    let c = Checkpoint::new(dir, scene, name, params, prop)?;
    let resumed = if resume { c.resume()? } else { None };
    match &resumed {
        None if resume => eprintln!(
            "{}: no checkpoint of this build yet: starting from the beginning",
            dir.display()
        ),
        None => {}
        Some(r) => {
            let cycles = r.state.as_ref().map_or(&[][..], |(s, _)| s.reports());
            eprintln!(
                "{}: resuming after rasterisation{}",
                dir.display(),
                match cycles.len() {
                    0 => String::new(),
                    1 => " and 1 cycle".to_string(),
                    n => format!(" and {n} cycles"),
                }
            );
            for r in cycles {
                on_cycle(r);
            }
        }
    }
    Ok((c, resumed))
}
