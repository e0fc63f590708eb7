//! The runs of stage 2 besides cyclictest alone: one realtime controller run
//! at the jitter settings, and the loaded floor (cyclictest beside `fnnpid run`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Result;

use super::JitterSettings;
use crate::cyclictest;
use crate::looprun::{self, run_timeout, Base, LoopRun};
use crate::procs;

/// What every run of stage 2 starts from.
pub(super) struct Inputs<'a> {
    /// The binaries, the scenario and the law.
    pub base: &'a Base<'a>,
    /// The cyclictest executable.
    pub cyclictest: &'a Path,
    /// The settings shared by cyclictest and the controller.
    pub s: &'a JitterSettings,
}

impl Inputs<'_> {
    /// cyclictest for `loops` wake-ups at the settings' interval, priority
    /// and CPU; holding the CPU latency request unless `laptop`.
    pub fn cyclictest(&self, loops: u64, laptop: bool, log: &Path) -> Result<cyclictest::Outcome> {
        let s = self.s;
        cyclictest::run(
            self.cyclictest,
            s.run.interval_us,
            loops,
            s.run.priority,
            s.run.cpu,
            laptop,
            log,
        )
    }

    /// Writes `dir/scenario.toml`: the scenario at the settings' interval and
    /// priority, `duration_s` long, the controller on `cpu`, spinning
    /// `spin_us`, with or without the CPU latency request.
    fn scenario(
        &self,
        dir: &Path,
        duration_s: f64,
        cpu: usize,
        spin_us: u64,
        request: bool,
    ) -> Result<PathBuf> {
        std::fs::create_dir_all(dir)?;
        let variant = self.s.run.variant(duration_s, cpu, spin_us, request);
        let scen = dir.join("scenario.toml");
        self.base.write(&variant, &scen)?;
        Ok(scen)
    }

    /// One realtime controller run at the settings for `seconds`, spinning
    /// `spin_us`, with or without the CPU latency request.
    pub fn controller(
        &self,
        seconds: f64,
        spin_us: u64,
        request: bool,
        dir: &Path,
        tick: &mut dyn FnMut(),
    ) -> Result<LoopRun> {
        let scen = self.scenario(dir, seconds, self.s.run.cpu, spin_us, request)?;
        let timeout = run_timeout(seconds);
        let prefix = procs::unique_prefix("loop");
        looprun::plant_and_controller(
            self.base.bins,
            &scen,
            "realtime",
            &[],
            dir,
            timeout,
            tick,
            &prefix,
        )
    }

    /// cyclictest (default) on the settings' CPU while `fnnpid run` runs
    /// with its controller pinned to `controller_cpu`; returns cyclictest's
    /// outcome and the loop's (misses, ticks).
    pub fn loaded(
        &self,
        controller_cpu: usize,
        seconds: f64,
        loops: u64,
        dir: &Path,
        tick: &mut dyn FnMut(),
    ) -> Result<(cyclictest::Outcome, [u64; 2])> {
        let scen = self.scenario(dir, seconds + LOADED_MARGIN_S, controller_cpu, 0, true)?;
        let ct_log = dir.join("cyclictest.log");
        let run_dir = dir.join("run");
        let spec = looprun::RunSpec {
            scenario: &scen,
            mode: "realtime",
            dir: &run_dir,
            extra: &self.base.controller_args(),
            timeout: run_timeout(seconds),
        };
        let (run, ct) = looprun::fnnpid_run_with(self.base.bins, &spec, tick, |g| {
            looprun::wait_for_process(g, "controller", Duration::from_secs(30))?;
            // The controller announces its run once its real-time set-up is
            // done and its ports are open (the launcher passes the line on);
            // the plant's clock starts right after. Best effort: the loop runs
            // LOADED_MARGIN_S longer than cyclictest in any case.
            looprun::wait_for_line(
                g,
                &looprun::fnnpid_run_log(&run_dir),
                &["[controller]", " mode, "],
                Duration::from_secs(10),
            );
            std::thread::sleep(Duration::from_millis(300));
            self.cyclictest(loops, false, &ct_log)
        })?;
        let t = &run.files.timing;
        Ok((ct, [t.misses, t.ticks]))
    }
}

/// Extra seconds the loop of the loaded floor runs beyond cyclictest (its
/// start-up before cyclictest starts, and a margin at the end).
pub const LOADED_MARGIN_S: f64 = 2.0;
