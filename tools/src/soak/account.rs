//! The soak's accounting: each logger segment's ticks against its files, and
//! the iceoryx2 nodes its processes left behind.

use std::collections::HashSet;
use std::io::BufRead;
use std::path::Path;

use anyhow::{bail, Context, Result};

/// Checks one logger segment and marks the ticks it logged in `covered`.
pub fn account_segment(dir: &Path, ticks: u64, covered: &mut [u8]) -> Result<(u64, u64)> {
    let log: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("log.json")).context("reading log.json")?,
    )
    .context("log.json is not JSON")?;
    let logged = log["ticks_logged"].as_u64().unwrap_or(0);
    let lost = log["ticks_lost"].as_u64().unwrap_or(0);
    if log["ticks"].as_u64() != Some(ticks) || logged + lost != ticks {
        bail!("logged {logged} + lost {lost} != {ticks} ticks");
    }
    let mut in_gap = vec![false; ticks as usize];
    let mut gap_sum = 0;
    for g in log["gaps"].as_array().cloned().unwrap_or_default() {
        let (a, b) = (
            g["first_tick"].as_u64().unwrap_or(0),
            g["last_tick"].as_u64().unwrap_or(0),
        );
        if a > b || b >= ticks {
            bail!("bad gap {g}");
        }
        for k in a..=b {
            in_gap[k as usize] = true;
        }
        gap_sum += b - a + 1;
    }
    if gap_sum != lost {
        bail!("gaps add up to {gap_sum}, ticks_lost is {lost}");
    }
    let file = std::fs::File::open(dir.join("ticks.csv")).context("opening ticks.csv")?;
    let rows = std::io::BufReader::new(file)
        .lines()
        .skip(1)
        .map_while(Result::ok)
        .filter(|l| !l.is_empty())
        .count() as u64;
    if rows != logged {
        bail!("ticks.csv has {rows} rows for {logged} logged ticks");
    }
    for (k, g) in in_gap.iter().enumerate() {
        if !g {
            covered[k] = covered[k].saturating_add(1);
        }
    }
    Ok((logged, lost))
}

/// iceoryx2 nodes (alive or dead) owned by any of `pids`.
pub fn nodes_of(pids: &HashSet<u32>) -> u64 {
    use iceoryx2::node::NodeView;
    use iceoryx2::prelude::*;
    let mut n = 0;
    // `soak` refuses to start without a namespace, so this cannot hide nodes.
    let Ok(config) = shared::services::config() else {
        return 0;
    };
    let _ = Node::<ipc::Service>::list(config, |state| {
        let details = match &state {
            NodeState::Alive(v) => v.details().clone(),
            NodeState::Dead(v) => v.details().clone(),
            _ => None,
        };
        if details.is_some_and(|d| pids.contains(&(d.process_id().value() as u32))) {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}
