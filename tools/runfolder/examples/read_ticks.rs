//! Times the two reads of a run folder's `ticks.csv`: every column
//! (`read_ticks`, what plots and replays use) and the metrics' columns only
//! (`Metrics::of_ticks_file`, what `fnnpid run`'s summary uses), best and
//! median of 9 each, and checks that both give the same metrics.
//!
//! ```text
//! cargo run --release -p runfolder --example read_ticks -- RUN_FOLDER
//! ```
// A measuring tool run by hand, not a process of a run: it may print.
#![allow(clippy::print_stdout)]

use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;

use runfolder::metrics::Metrics;

fn main() -> Result<(), Box<dyn Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: read_ticks RUN_FOLDER (a folder with scenario.toml and ticks.csv)")?,
    );
    let path = dir.join(runfolder::SCENARIO_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let scenario = shared::Scenario::parse(&text, runfolder::SCENARIO_FILE)?;
    let ticks = dir.join(runfolder::TICKS_FILE);
    let (mut all, mut few) = (Vec::new(), Vec::new());
    for _ in 0..9 {
        let t = Instant::now();
        let records = runfolder::read_ticks(&ticks)?;
        let whole = Metrics::of_run(&records, &scenario)?;
        all.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        let (_, part) = Metrics::of_ticks_file(&ticks, &scenario)?;
        few.push(t.elapsed().as_secs_f64() * 1e3);
        if part? != whole {
            return Err("the two reads gave different metrics".into());
        }
    }
    for (name, v) in [("every column", &mut all), ("metric columns", &mut few)] {
        v.sort_by(f64::total_cmp);
        println!(
            "{name:>15}: best {:.0} ms, median {:.0} ms",
            v[0],
            v[v.len() / 2]
        );
    }
    Ok(())
}
