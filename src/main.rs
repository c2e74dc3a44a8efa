//! The `vlf` command-line program: build, render, inspect and compare light fields.

mod cli {
    pub mod build;
    pub mod compare;
    pub mod demo;
    pub mod info;
    pub mod reference;
    pub mod render;
    pub mod units;
    pub mod view;
    pub mod walk;

    pub use super::{error_text, set_threads};
}

use anyhow::{anyhow, bail, Result};
use clap::{Parser, Subcommand};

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
    Render(cli::render::RenderArgs),
    /// Show a field file's parameters, sizes and per-cycle energy.
    Info(cli::info::InfoArgs),
    /// Build the built-in demo scene (the paper's Figure 1(a)) and render its views.
    Demo(cli::demo::DemoArgs),
    /// Compare an image with a reference (RMSE, relMSE, FLIP).
    Compare(cli::compare::CompareArgs),
    /// Path-trace ground truth of a scene with the built-in reference renderer.
    Reference(cli::reference::ReferenceArgs),
    /// Walk through a field in a window: move the eye, change the lens, take screenshots.
    View(cli::view::ViewArgs),
    /// Render a key-framed camera path to numbered PNG frames (and a video with ffmpeg).
    Walk(cli::walk::WalkArgs),
}

fn main() {
    quiet_on_closed_pipe();
    stop_cleanly_on_signals();
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {}", error_text(&e));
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
        Command::Render(args) => cli::render::run(&args),
        Command::Info(args) => cli::info::run(&args.field),
        Command::Demo(args) => cli::demo::run(&args),
        Command::Compare(args) => cli::compare::run(&args),
        Command::Reference(args) => cli::reference::run(&args),
        Command::View(args) => cli::view::run(&args),
        Command::Walk(args) => cli::walk::run(&args),
    }
}

/// An error and its causes, each cause added only where the text before
/// does not already say it (an error whose message quotes its source, as
/// `path: No such file or directory`, would otherwise say it twice).
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_quoting_its_source_says_it_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let quoted = vlf::fieldfile::FieldFileError::Io {
            path: "a.vlf".into(),
            source: io,
        };
        let e = anyhow::Error::new(quoted).context("loading the field");
        assert_eq!(error_text(&e), "loading the field: a.vlf: No such file");
        let plain = anyhow!("inner").context("outer");
        assert_eq!(error_text(&plain), "outer: inner");
    }
}
