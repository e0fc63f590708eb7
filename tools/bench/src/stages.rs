//! One stage of a bench run: what the stages share ([`Stages`]), and the
//! run of each, with what it adds to the report.

use std::cell::OnceCell;
use std::path::{Path, PathBuf};

use anyhow::Result;
use shared::Scenario;

use crate::looprun::Base;
use crate::output::BenchReport;
use crate::plan::{Plan, Progress};
use crate::{compute, cyclictest, fail, jitter, lockstep, looprun, misses, rate, rtt, zenoh_hop};
use crate::{BenchArgs, Stage};

/// What the stages of one bench run share.
pub(crate) struct Stages<'a> {
    pub(crate) args: &'a BenchArgs,
    pub(crate) plan: &'a Plan,
    pub(crate) base: &'a Base<'a>,
    pub(crate) scenario: &'a Scenario,
    pub(crate) out: &'a Path,
    /// cyclictest, found or installed when a stage first needs it.
    pub(crate) cyclictest: OnceCell<Result<PathBuf>>,
}

impl Stages<'_> {
    /// cyclictest; the stages that need it fail with the same message when it
    /// is missing.
    fn cyclictest(&self) -> Result<&Path> {
        self.cyclictest
            .get_or_init(|| cyclictest::ensure_installed(&self.out.join("apt-get.log")))
            .as_deref()
            .map_err(|e| anyhow::anyhow!("{e:#}"))
    }

    /// Runs `stage` and records what it measured in `report`.
    pub(crate) fn run(
        &self,
        stage: Stage,
        report: &mut BenchReport,
        progress: &Progress,
    ) -> Result<()> {
        let (a, plan, base, out) = (self.args, self.plan, self.base, self.out);
        let tick = || progress.tick();
        let loop_for = |seconds| looprun::LoopSettings {
            interval_us: a.interval_us,
            priority: a.priority,
            cpu: plan.cpu,
            seconds,
            rounds: plan.rounds,
        };
        match stage {
            Stage::Compute => {
                let c = compute::run(self.scenario, plan.compute_ticks)?;
                report.compute_ns = c.compute_ns.clone();
                report.compute = Some(c);
            }
            Stage::Ipc => {
                let dir = out.join("ipc");
                let r = rtt::run(
                    base,
                    plan.samples,
                    plan.lockstep_ticks,
                    plan.rounds,
                    &dir,
                    tick,
                )?;
                report
                    .footprint
                    .insert("lockstep, plant_sim + controller".into(), r.usage.clone());
                report.ipc = Some(r);
            }
            Stage::Jitter => {
                let s = jitter::JitterSettings {
                    run: loop_for(plan.jitter_secs),
                    spin_us: a.spin_us.min(a.interval_us / 2),
                    loaded_controller_cpu: other_cpu(plan.cpu, report.machine.cores),
                };
                let exe = self.cyclictest()?;
                let j = jitter::run(base, exe, s, &out.join("jitter"), tick)?;
                report.rt_granted = j.rt.clone();
                report.degraded = j.degraded.clone();
                if let Some(e) = &j.loaded_error {
                    fail(report, "jitter.loaded", anyhow::anyhow!("{e}"));
                }
                plot_jitter(&j, out);
                for (name, h) in &j.hist {
                    if let Err(e) = h.write(&out.join(name)) {
                        shared::errln!("bench: cannot write {name}: {e}");
                    }
                }
                let run = format!(
                    "realtime {} µs, plant_sim + controller",
                    j.settings.run.interval_us
                );
                report.footprint.insert(run, j.usage.clone());
                report.jitter = Some(j);
            }
            Stage::Rate => {
                let s = rate::RateSettings {
                    rates: a.rates.clone(),
                    seconds: plan.rate_secs,
                    priority: a.priority,
                    cpu: plan.cpu,
                    spin_us: a.rate_spin_us,
                    rounds: plan.rounds,
                };
                let exe = self.cyclictest()?;
                let r = rate::run(base, exe, &s, &out.join("rate"), tick)?;
                if let Some(row) = r.rows.iter().find(|r| r.error.is_none()) {
                    let run = format!("realtime {} Hz, fnnpid run", row.hz);
                    report.footprint.insert(run, row.usage.clone());
                }
                // A sweep whose runs missed nothing wrote no misses.csv:
                // no rows, every one (none) explained.
                report.misses = misses::MissCauses::merge(
                    r.rows.iter().filter_map(|x| x.misses_by_cause.as_ref()),
                )
                .or_else(|| {
                    Some(misses::MissCauses {
                        attributed_share: 1.0,
                        ..Default::default()
                    })
                });
                report.rate = Some(r);
            }
            Stage::Lockstep => {
                let dir = out.join("lockstep");
                let l = lockstep::run(base, plan.lockstep_ticks, plan.rounds, &dir, tick)?;
                if let Some(e) = &l.floor_error {
                    fail(report, "lockstep.floor", anyhow::anyhow!("{e}"));
                }
                report
                    .footprint
                    .insert("lockstep, fnnpid run".into(), l.usage.clone());
                report.lockstep = Some(l);
            }
            Stage::Bridge => {
                let s = loop_for(plan.bridge_secs);
                report.bridge = Some(zenoh_hop::run(base, s, &out.join("bridge"), tick)?);
            }
        }
        Ok(())
    }
}

/// A CPU other than `cpu` for the loaded floor's controller (none on one core).
fn other_cpu(cpu: usize, cores: usize) -> Option<usize> {
    (0..cores.max(1)).find(|&c| c != cpu)
}

/// Draws the lateness percentile plots, like with like: the runs with the
/// CPU latency request (and the loaded floor) into
/// `DIR/lateness-percentiles.png`, those without it into
/// `DIR/lateness-percentiles-no-request.png`; a failure to draw is reported,
/// not fatal.
fn plot_jitter(j: &jitter::JitterReport, out: &Path) {
    let d = &j.distribution;
    let with: [(&str, &[(f64, f64)]); 4] = [
        ("cyclictest, request (default)", &d.cyclictest),
        ("controller, sleep only, request", &d.sleep),
        ("controller, with spin, request", &d.spin),
        ("cyclictest, request, loaded", &d.cyclictest_loaded),
    ];
    let without: [(&str, &[(f64, f64)]); 3] = [
        ("cyclictest --laptop", &d.cyclictest_laptop),
        ("controller, sleep only, no request", &d.sleep_off),
        ("controller, with spin, no request", &d.spin_off),
    ];
    for (name, all) in [
        ("lateness-percentiles.png", &with[..]),
        ("lateness-percentiles-no-request.png", &without[..]),
    ] {
        let series: Vec<(&str, &[(f64, f64)])> =
            all.iter().copied().filter(|(_, d)| !d.is_empty()).collect();
        let path = out.join(name);
        if let Err(e) = tools::report::plot_percentiles(&series, &path) {
            shared::errln!("bench: cannot draw {}: {e}", path.display());
        }
    }
}
