//! The run folder: scenario.toml, ticks.csv, summary.json (stub; the tools work owns this file).
