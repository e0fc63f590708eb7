//! Stage 1's one-way figures: the loop's two hops from the stamps, each
//! against the bare iceoryx2 one-way latency (half its round trip) measured
//! in the same round, over several rounds so that a change can be told from
//! noise.
//!
//! * state publish → controller receive: the lockstep controller's
//!   `timing.state_one_way_ns` (the state's stamp to the loop's pick-up);
//! * command publish → plant receive: the contract carries no stamp of the
//!   plant's receive, so it is the controller's `timing.command_to_state_ns`
//!   (command k published → state k+1 stamped) less the plant's turnaround
//!   p50 in the same run (command taken → state published, printed by
//!   `plant_sim`), per percentile; without a turnaround line the figure is
//!   `command_to_state_ns` itself, an upper bound. bench.json says which.

use serde::{Deserialize, Serialize};

use super::looprun::LoopRun;
use super::rtt::PlantTurnaround;
use super::stats::{median, ratio, Percentiles};

/// One round: the bare one-way latency and the loop's two hops (ns).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OneWayRound {
    /// Half the bare iceoryx2 round trip.
    pub iceoryx2_ns: Percentiles,
    /// State publish → controller receive.
    pub state_ns: Option<Percentiles>,
    /// Command publish → plant receive (see [`CommandSource`]).
    pub command_ns: Option<Percentiles>,
    /// Where `command_ns` came from.
    pub command_source: CommandSource,
}

/// How the command's one-way figure was had.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandSource {
    /// `command_to_state_ns` less the plant's turnaround p50 (same run).
    LessPlantTurnaround,
    /// `command_to_state_ns` alone (no turnaround line): an upper bound.
    UpperBound,
    /// The controller reported neither.
    Missing,
}

/// p50 and p99 of a hop over bare iceoryx2, over the rounds.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct OverIceoryx2 {
    /// Median over the rounds of each round's p50 ratio.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p50: f64,
    /// Median over the rounds of each round's p99 ratio.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p99: f64,
    /// Smallest and largest round's p50 ratio.
    #[serde(deserialize_with = "crate::nan::pair")]
    pub p50_spread: [f64; 2],
    /// Smallest and largest round's p99 ratio.
    #[serde(deserialize_with = "crate::nan::pair")]
    pub p99_spread: [f64; 2],
}

/// bench.json's `ipc.one_way`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OneWayReport {
    /// Command publish → plant receive over bare iceoryx2's one-way latency.
    pub command_over_iceoryx2: OverIceoryx2,
    /// State publish → controller receive over bare iceoryx2's one-way latency.
    pub state_over_iceoryx2: OverIceoryx2,
    /// Each round's figures.
    pub rounds: Vec<OneWayRound>,
}

/// Half of a round trip's percentiles.
pub fn half(rtt: &Percentiles) -> Percentiles {
    let h = |v: f64| v / 2.0;
    Percentiles {
        count: rtt.count,
        p50: h(rtt.p50),
        p90: h(rtt.p90),
        p99: h(rtt.p99),
        p999: h(rtt.p999),
        p9999: h(rtt.p9999),
        max: h(rtt.max),
    }
}

/// The round of `run` (a lockstep controller's files) beside the bare
/// round trip `iceoryx2_rtt`, the plant's turnaround `turnaround` if known.
pub fn round(
    iceoryx2_rtt: &Percentiles,
    run: &LoopRun,
    turnaround: Option<&PlantTurnaround>,
) -> OneWayRound {
    let t = &run.files.timing;
    let of = |p: &runfolder::Percentiles| Percentiles::from_run(p, t.ticks);
    let to_state = t.command_to_state_ns.as_ref().map(of);
    let (command_ns, command_source) = match (to_state, turnaround) {
        (Some(c), Some(plant)) => {
            let less = |v: f64| (v - plant.p50 as f64).max(0.0);
            let p = Percentiles {
                count: c.count,
                p50: less(c.p50),
                p90: less(c.p90),
                p99: less(c.p99),
                p999: less(c.p999),
                p9999: less(c.p9999),
                max: less(c.max),
            };
            (Some(p), CommandSource::LessPlantTurnaround)
        }
        (Some(c), None) => (Some(c), CommandSource::UpperBound),
        (None, _) => (None, CommandSource::Missing),
    };
    OneWayRound {
        iceoryx2_ns: half(iceoryx2_rtt),
        state_ns: t.state_one_way_ns.as_ref().map(of),
        command_ns,
        command_source,
    }
}

fn spread(v: &[f64]) -> [f64; 2] {
    let f = v.iter().copied().filter(|x| x.is_finite());
    [
        f.clone().fold(f64::NAN, f64::min),
        f.fold(f64::NAN, f64::max),
    ]
}

/// A hop (`hop` of each round) over the bare one-way latency.
fn over(rounds: &[OneWayRound], hop: fn(&OneWayRound) -> Option<&Percentiles>) -> OverIceoryx2 {
    let r = |q: fn(&Percentiles) -> f64| -> Vec<f64> {
        rounds
            .iter()
            .map(|x| hop(x).map_or(f64::NAN, |p| ratio(q(p), q(&x.iceoryx2_ns))))
            .collect()
    };
    let (p50, p99) = (r(|p| p.p50), r(|p| p.p99));
    OverIceoryx2 {
        p50_spread: spread(&p50),
        p99_spread: spread(&p99),
        p50: median(p50),
        p99: median(p99),
    }
}

impl OneWayReport {
    /// The report of `rounds`.
    pub fn of(rounds: Vec<OneWayRound>) -> Self {
        Self {
            command_over_iceoryx2: over(&rounds, |r| r.command_ns.as_ref()),
            state_over_iceoryx2: over(&rounds, |r| r.state_ns.as_ref()),
            rounds,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(v: f64) -> Percentiles {
        Percentiles {
            count: 10,
            p50: v,
            p90: v,
            p99: 2.0 * v,
            p999: 3.0 * v,
            p9999: 4.0 * v,
            max: 5.0 * v,
        }
    }

    fn round_of(iox_rtt: f64, state: f64, command: f64) -> OneWayRound {
        OneWayRound {
            iceoryx2_ns: half(&p(iox_rtt)),
            state_ns: Some(p(state)),
            command_ns: Some(p(command)),
            command_source: CommandSource::LessPlantTurnaround,
        }
    }

    #[test]
    fn each_hop_is_over_half_the_round_trip_with_the_spread_of_the_rounds() {
        let r = OneWayReport::of(vec![
            round_of(2000.0, 1000.0, 1100.0),
            round_of(2000.0, 1200.0, 1300.0),
            round_of(2000.0, 1500.0, 1000.0),
        ]);
        assert_eq!(r.state_over_iceoryx2.p50, 1.2);
        assert_eq!(r.state_over_iceoryx2.p50_spread, [1.0, 1.5]);
        assert_eq!(r.state_over_iceoryx2.p99, 1.2);
        assert_eq!(r.command_over_iceoryx2.p50, 1.1);
        assert_eq!(r.command_over_iceoryx2.p99_spread, [1.0, 1.3]);
    }

    #[test]
    fn a_missing_hop_is_invalid_not_zero() {
        let mut x = round_of(2000.0, 1000.0, 1000.0);
        x.command_ns = None;
        let r = OneWayReport::of(vec![x]);
        assert!(r.command_over_iceoryx2.p50.is_nan());
        assert_eq!(r.state_over_iceoryx2.p50, 1.0);
    }
}
