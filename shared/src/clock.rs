//! The contract's clock and the two ways a loop waits on it.
//!
//! * [`now_ns`] is CLOCK_MONOTONIC in nanoseconds, the time base of every
//!   `stamp_ns` in [`crate::msg`]: all peers on one machine must read the same
//!   clock for state ages and lateness to mean anything.
//! * [`sleep_until`] sleeps to an absolute CLOCK_MONOTONIC instant
//!   (`clock_nanosleep` with `TIMER_ABSTIME`, so a late wake-up does not shift
//!   the schedule); a signal that asks the process to stop
//!   ([`crate::signal`]) ends the sleep early.
//! * [`poll_until`] polls a receive function until it yields, spinning first,
//!   then yielding, then sleeping briefly: a fast hand-over without starving
//!   the peers on a small machine.
//!
//! * [`parse_duration`] reads a duration a user typed (`500ms`, `90s`, `10m`).
//!
//! Nothing but [`parse_duration`] allocates or locks: the loops call the rest
//! on every tick.

use std::time::Duration;

use crate::signal::stop_signal;

/// CLOCK_MONOTONIC in ns.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `t_ns` (absolute). Resumes after a
/// signal, unless the signal asked the process to stop: then it returns early
/// and the caller looks at [`stop_signal`].
pub fn sleep_until(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remaining-time pointer may be
        // null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR || stop_signal().is_some() {
            return;
        }
    }
}

/// How long [`poll_until`] yields the CPU after its spin phase before it
/// falls back to short sleeps (ns).
pub const POLL_YIELD_NS: u64 = 2_000_000;

/// The short sleep of [`poll_until`]'s last phase (µs).
pub const POLL_SLEEP_US: u64 = 50;

/// Calls `f` until it yields a value, the clock reaches `deadline_ns`, or a
/// stop is requested (both: `Ok(None)`). Between calls it spins for
/// `spin_ns`, then yields for [`POLL_YIELD_NS`], then sleeps
/// [`POLL_SLEEP_US`] at a time. An error of `f` ends the wait at once.
pub fn poll_until<T, E>(
    spin_ns: u64,
    deadline_ns: u64,
    mut f: impl FnMut() -> Result<Option<T>, E>,
) -> Result<Option<T>, E> {
    let start = now_ns();
    loop {
        if let Some(x) = f()? {
            return Ok(Some(x));
        }
        let now = now_ns();
        if now >= deadline_ns || stop_signal().is_some() {
            return Ok(None);
        }
        let waited = now - start;
        if waited < spin_ns {
            std::hint::spin_loop();
        } else if waited < spin_ns + POLL_YIELD_NS {
            // SAFETY: sched_yield has no preconditions.
            unsafe { libc::sched_yield() };
        } else {
            std::thread::sleep(std::time::Duration::from_micros(POLL_SLEEP_US));
        }
    }
}

/// Parses `500ms`, `90`, `90s`, `10m`, `1h`.
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let (num, scale) = if let Some(n) = s.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = s.strip_suffix('s') {
        (n, 1.0)
    } else if let Some(n) = s.strip_suffix('m') {
        (n, 60.0)
    } else if let Some(n) = s.strip_suffix('h') {
        (n, 3600.0)
    } else {
        (s, 1.0)
    };
    let x: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a duration (examples: 90s, 10m, 1h)"))?;
    if !(x.is_finite() && x >= 0.0 && x * scale <= 7.0 * 86_400.0) {
        return Err(format!("`{s}` must be between 0 and 7 days"));
    }
    Ok(Duration::from_secs_f64(x * scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleep_until_reaches_its_instant_and_a_past_one_returns_at_once() {
        let t = now_ns() + 2_000_000;
        sleep_until(t);
        assert!(now_ns() >= t);
        let before = now_ns();
        sleep_until(before.saturating_sub(1_000_000_000));
        assert!(now_ns() - before < 1_000_000_000);
    }

    #[test]
    fn poll_until_returns_the_value_the_deadline_or_the_error() {
        let mut calls = 0;
        let got: Result<Option<u32>, ()> = poll_until(0, now_ns() + 1_000_000_000, || {
            calls += 1;
            Ok((calls == 3).then_some(7))
        });
        assert_eq!(got, Ok(Some(7)));
        assert_eq!(calls, 3);
        let none: Result<Option<u32>, ()> = poll_until(1000, now_ns() + 1_000_000, || Ok(None));
        assert_eq!(none, Ok(None));
        let err: Result<Option<u32>, &str> = poll_until(0, u64::MAX, || Err("gone"));
        assert_eq!(err, Err("gone"));
    }
}
