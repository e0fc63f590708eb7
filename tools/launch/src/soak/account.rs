//! The soak's accounting: each logger segment's ticks against its files, and
//! the iceoryx2 nodes its processes left behind.

use std::collections::HashSet;
use std::io::BufRead;
use std::path::Path;

use anyhow::{bail, Context, Result};

/// Checks one logger segment and marks the ticks it logged in `covered`.
pub fn account_segment(dir: &Path, ticks: u64, covered: &mut [u8]) -> Result<(u64, u64)> {
    let log = runfolder::read_log(dir)?.with_context(|| format!("no {}", runfolder::LOG_FILE))?;
    let (logged, lost) = (log.ticks_logged, log.ticks_lost);
    if log.ticks != ticks || logged + lost != ticks {
        bail!("logged {logged} + lost {lost} != {ticks} ticks");
    }
    let mut in_gap = vec![false; ticks as usize];
    let mut gap_sum = 0;
    for g in &log.gaps {
        let (a, b) = (g.first_tick, g.last_tick);
        if a > b || b >= ticks {
            bail!("bad gap {g:?}");
        }
        for k in a..=b {
            in_gap[k as usize] = true;
        }
        gap_sum += b - a + 1;
    }
    if gap_sum != lost {
        bail!("gaps add up to {gap_sum}, ticks_lost is {lost}");
    }
    let file = std::fs::File::open(dir.join(runfolder::TICKS_FILE))
        .with_context(|| format!("opening {}", runfolder::TICKS_FILE))?;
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
