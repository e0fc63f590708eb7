//! A whole session of a device process: configure, ports and handshake,
//! activate, real-time settings, the loop, the safe torque, deactivate.

use shared::msg::PlantState;
use shared::ports::PlantPorts;
use shared::process::{realtime_settings, Outcome};
use shared::safety::{Applied, CommandGuard};
use shared::{Mode, Scenario};

use crate::{Device, LockstepWait, LoopError, Run, ServeError};

/// Who serves the run and how.
#[derive(Debug, Clone, Copy)]
pub struct Session<'a> {
    /// The process's name: its iceoryx2 node and the prefix of its lines
    /// (`plant`, `hwio`).
    pub name: &'static str,
    /// The run's service prefix.
    pub prefix: &'a str,
    /// The loop ([`crate::run`]).
    pub mode: Mode,
    /// Start once `<prefix>/state` has this many subscribers (the
    /// controller counts as one; 2 also waits for a logger).
    pub wait_subscribers: usize,
}

/// How a session ended.
pub struct Served {
    /// The handshake completed and the loop ran (false: a stop signal came
    /// first; `result` is then `Ok(Outcome::Interrupted)`).
    pub started: bool,
    /// The loop's end.
    pub result: Result<Outcome, LoopError>,
    /// Its counts and turnaround.
    pub run: Run,
}

/// Serves one run with `dev`: [`Device::configure`], the ports and the
/// start-up handshake (`<name>: waiting for a controller …` on stderr),
/// `ready` once the controller is there, [`Device::activate`], the
/// real-time settings on a clock (`<name>: degraded: …` for each refused),
/// the loop of `session.mode`, then in every case the safe torque
/// ([`Device::on_error`] first when the loop failed) and
/// [`Device::deactivate`]. A device force limit trip is printed after the
/// loop (`<name>: device force limit: …`).
pub fn serve<D: Device>(
    dev: &mut D,
    scenario: &Scenario,
    session: &Session,
    ready: impl FnOnce(),
) -> Result<Served, ServeError> {
    serve_with(dev, scenario, session, LockstepWait::default(), ready)
}

/// [`serve`] with lockstep waiting as `wait` says ([`crate::wait`]:
/// `--lockstep-placement`, `--spin-us`).
pub fn serve_with<D: Device>(
    dev: &mut D,
    scenario: &Scenario,
    session: &Session,
    wait: LockstepWait,
    ready: impl FnOnce(),
) -> Result<Served, ServeError> {
    let Session {
        name,
        prefix,
        mode,
        wait_subscribers: subs,
    } = *session;
    let rt = &scenario.runtime;
    dev.configure(scenario).map_err(|source| ServeError::Hook {
        hook: "configure",
        source,
    })?;
    let ports = PlantPorts::open(name, prefix, rt.logger_buffer_for(mode == Mode::Lockstep))?;
    shared::errln!(
        "{name}: waiting for a controller on `{prefix}/command` (and {subs} subscriber(s) on `{prefix}/state`) ..."
    );
    let mut run = Run::new()?;
    if let Some(sig) = ports.wait_for_controller_or_stop(subs, rt.startup_timeout_ms)? {
        let result = Ok(Outcome::Interrupted(sig));
        return Ok(Served {
            started: false,
            result,
            run,
        });
    }
    ready();
    dev.activate().map_err(|source| ServeError::Hook {
        hook: "activate",
        source,
    })?;
    // Held until the loop ends: dropping it ends the CPU-latency request.
    let grant = (mode != Mode::Lockstep).then(|| realtime_settings(rt));
    for d in grant.iter().flat_map(|g| &g.degraded) {
        shared::errln!("{name}: degraded: {d}");
    }
    let mut result = crate::run(dev, &ports, scenario, mode, &mut run, wait);
    drop(grant);
    if let Err(e) = &result {
        dev.on_error(e);
    }
    // The run is over: the device must not keep the last command.
    let last = safe_write(dev, scenario, &run.last).map_err(LoopError::Write);
    let off = dev.deactivate().map_err(LoopError::Deactivate);
    if result.is_ok() {
        result = last.and(off).and(result);
    }
    if let Some(trip) = run.counters.force_trip {
        shared::errln!("{name}: {trip}");
    }
    Ok(Served {
        started: true,
        result,
        run,
    })
}

/// Writes the safe torque for the velocities of `last`.
fn safe_write<D: Device>(
    dev: &mut D,
    scenario: &Scenario,
    last: &PlantState,
) -> Result<(), crate::BoxError> {
    let tau = CommandGuard::for_scenario(scenario).safe_torque(last.dq);
    dev.write(&Applied {
        tau,
        safe: true,
        command_tick: None,
    })
}
