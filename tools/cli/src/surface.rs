//! `fnnpid surface`: the fuzzy gain-correction surfaces (paper Figure 6).

use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use shared::outln;

use crate::InputError;

#[derive(Debug, Args)]
#[command(after_help = "Example:\n  fnnpid surface --out runs/surface\n\n\
Writes DIR/surface.csv (columns e,ec,dkp,dki,dkd), DIR/fig06_surfaces.png (heat maps)\n\
and DIR/fig06_{dkp,dki,dkd}_3d.png (wire frames).")]
pub struct SurfaceArgs {
    /// Directory for surface.csv and the PNG figures.
    #[arg(long, value_name = "DIR")]
    out: std::path::PathBuf,
    /// Grid points per axis over [-3, 3] (61 gives a step of 0.1).
    #[arg(long, value_name = "N", default_value_t = 61, value_parser = clap::value_parser!(u16).range(2..=1001))]
    points: u16,
}

/// Runs `fnnpid surface`.
pub fn run(a: &SurfaceArgs) -> Result<ExitCode> {
    std::fs::create_dir_all(&a.out).map_err(|e| {
        InputError(format!(
            "cannot create output directory `{}`: {e}",
            a.out.display()
        ))
    })?;
    let tuner = controller::law::fuzzy::FuzzyTuner::paper();
    let grid =
        tools::report::surface::Grid::sample(usize::from(a.points), |e, ec| tuner.infer(e, ec));
    for p in tools::report::surface::write_all(&grid, &a.out)? {
        outln!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
