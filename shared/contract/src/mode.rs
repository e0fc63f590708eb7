//! Who keeps time in a run: the one [`Mode`] every process and the launcher
//! parse (`--mode lockstep|realtime|triggered`) and `timing.json` records.

use serde::{Deserialize, Serialize};

/// How the plant and the controller keep time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The plant steps when the command of its tick arrives: simulated time,
    /// bit-identical to `fnnpid sim` with `plant_sim`.
    Lockstep,
    /// The controller runs on absolute CLOCK_MONOTONIC deadlines; the plant on
    /// its own fixed-rate loop.
    Realtime,
    /// The plant (device) owns the clock; the controller releases on each new
    /// state.
    Triggered,
}

impl Mode {
    /// Every mode.
    pub const ALL: [Mode; 3] = [Mode::Lockstep, Mode::Realtime, Mode::Triggered];

    /// The name on the command line (`--mode`) and in `timing.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
            Mode::Triggered => "triggered",
        }
    }

    /// The mode of `plant_sim`, which has no triggered mode: its realtime loop
    /// publishes on its own clock, which is what a triggered controller follows.
    pub fn plant_sim_mode(self) -> Mode {
        match self {
            Mode::Triggered => Mode::Realtime,
            m => m,
        }
    }
}

crate::by_name!(Mode, "mode", as_str);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_match_serde() {
        for m in Mode::ALL {
            assert_eq!(m.as_str().parse::<Mode>(), Ok(m));
            let json = serde_json_like(m);
            assert_eq!(json, m.as_str());
        }
        assert!("Lockstep".parse::<Mode>().is_err());
        assert_eq!(Mode::Triggered.plant_sim_mode(), Mode::Realtime);
        assert_eq!(Mode::Lockstep.plant_sim_mode(), Mode::Lockstep);
    }

    /// The serde name, through the TOML serializer this crate already has.
    fn serde_json_like(m: Mode) -> String {
        #[derive(Serialize)]
        struct W {
            m: Mode,
        }
        let t = toml::to_string(&W { m }).unwrap_or_default();
        t.trim()
            .trim_start_matches("m = ")
            .trim_matches('"')
            .to_string()
    }
}
