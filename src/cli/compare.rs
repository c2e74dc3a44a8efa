//! `vlf compare`: judges a test image against a reference, as fidelity.py does.
//!
//! Owns only the command line around [`vlf::metrics`]: reading the two
//! images, printing the metrics (the last line in fidelity.py's format) and
//! writing the FLIP error map on request.

use anyhow::Context;
use std::path::PathBuf;
use vlf::image::Image;
use vlf::metrics;

/// Compare a test image with a reference: RMSE and relMSE on linear radiance,
/// mean LDR-FLIP on clamped sRGB. The last line printed is
/// `rmse=... relmse=... flip=...`, as in ../shared/tools/fidelity.py.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The reference image (.exr linear, or .png sRGB).
    reference: PathBuf,
    /// The image to judge (.exr linear, or .png sRGB), of the same size.
    test: PathBuf,
    /// Also write the colour-mapped FLIP error image here (.png or .exr).
    #[arg(long)]
    error_map: Option<PathBuf>,
}

/// Runs `vlf compare`.
pub fn run(args: &CompareArgs) -> anyhow::Result<()> {
    let reference = Image::load(&args.reference).context("reading the reference image")?;
    let test = Image::load(&args.test).context("reading the test image")?;
    let names = || {
        format!(
            "comparing {} with {}",
            args.test.display(),
            args.reference.display()
        )
    };
    let m = metrics::compare(&reference, &test).with_context(names)?;
    println!("reference: {}", args.reference.display());
    println!("test:      {}", args.test.display());
    println!("RMSE   (linear radiance):      {:.6}", m.rmse);
    println!("relMSE (linear radiance):      {:.6}", m.relmse);
    println!("FLIP   (mean LDR, sRGB):       {:.6}", m.flip);
    if let Some(path) = &args.error_map {
        let map = metrics::flip_error_map(&reference, &test).with_context(names)?;
        map.save(path)
            .with_context(|| format!("writing the error map {}", path.display()))?;
        println!("error map: {}", path.display());
    }
    println!("{m}");
    Ok(())
}
