//! The contract's clock and the two ways a loop waits on it.
//!
//! * [`now_ns`] is CLOCK_MONOTONIC in nanoseconds, the time base of every
//!   `stamp_ns` in `contract::msg`: all peers on one machine must read the same
//!   clock for state ages and lateness to mean anything.
//! * [`sleep_until`] sleeps to an absolute CLOCK_MONOTONIC instant
//!   (`clock_nanosleep` with `TIMER_ABSTIME`, so a late wake-up does not shift
//!   the schedule); a signal that asks the process to stop
//!   ([`crate::signal`]) ends the sleep early.
//! * [`poll_until`] polls a receive function until it yields, spinning first,
//!   then yielding, then sleeping briefly: a fast hand-over without starving
//!   the peers on a small machine; [`poll_between`] is its loop, for a
//!   wait that does something else between looks.
//!
//! * [`parse_duration`] reads a duration a user typed (`500ms`, `90s`, `1h30m`)
//!   with the `humantime` crate.
//!
//! Nothing but [`parse_duration`] allocates or locks: the loops call the rest
//! on every tick.

use std::ops::ControlFlow;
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
    let polled = poll_between(deadline_ns, &mut f, |now| {
        let waited = now - start;
        if waited < spin_ns {
            std::hint::spin_loop();
        } else if waited < spin_ns + POLL_YIELD_NS {
            // SAFETY: sched_yield has no preconditions.
            unsafe { libc::sched_yield() };
        } else {
            std::thread::sleep(std::time::Duration::from_micros(POLL_SLEEP_US));
        }
        Ok(true)
    })?;
    Ok(polled.break_value().flatten())
}

/// The loop of every poll: calls `f` until it yields a value, the clock
/// reaches `deadline_ns`, or a stop is requested (`Break` of the value, or
/// of `None`), calling `between` with the clock's reading between calls;
/// `between` saying `false` ends the loop with `Continue`. An error of `f`
/// or `between` ends it at once.
pub fn poll_between<T, E>(
    deadline_ns: u64,
    f: &mut impl FnMut() -> Result<Option<T>, E>,
    mut between: impl FnMut(u64) -> Result<bool, E>,
) -> Result<ControlFlow<Option<T>>, E> {
    loop {
        if let Some(x) = f()? {
            return Ok(ControlFlow::Break(Some(x)));
        }
        let now = now_ns();
        if now >= deadline_ns || stop_signal().is_some() {
            return Ok(ControlFlow::Break(None));
        }
        if !between(now)? {
            return Ok(ControlFlow::Continue(()));
        }
    }
}

/// The longest duration [`parse_duration`] accepts.
pub const MAX_DURATION: Duration = Duration::from_secs(7 * 86_400);

/// Parses a duration a user typed, up to [`MAX_DURATION`]: humantime's forms
/// (`500ms`, `90s`, `10m`, `1h30m`, `1.5h`, `2d`, `250us`), or one decimal
/// number with one such unit (`.5s`, `1e3ms`), or a bare number of seconds
/// (`90`, `2.5`).
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let out_of_range = || format!("`{s}` must be between 0 and 7 days");
    let d = match humantime::parse_duration(s) {
        Ok(d) => d,
        Err(e) => {
            let secs = seconds_of_number(s).ok_or_else(|| {
                format!(
                    "`{s}` is not a duration ({e}): use a number and a unit (500ms, 90s, \
                     10m, 1h30m, 2d) or a bare number of seconds"
                )
            })?;
            if !(0.0..=MAX_DURATION.as_secs_f64()).contains(&secs) {
                return Err(out_of_range());
            }
            Duration::from_secs_f64(secs)
        }
    };
    if d > MAX_DURATION {
        return Err(out_of_range());
    }
    Ok(d)
}

/// Seconds in a decimal number (any form `f64` reads) followed by one
/// humantime unit, or by none (seconds); `None` if it is not that.
fn seconds_of_number(s: &str) -> Option<f64> {
    let (num, unit) = s.split_at(s.trim_end_matches(char::is_alphabetic).len());
    let x: f64 = num.trim().parse().ok()?;
    let unit = match unit {
        "" => 1.0,
        u => humantime::parse_duration(&format!("1{u}"))
            .ok()?
            .as_secs_f64(),
    };
    Some(x * unit)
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
    fn durations_take_humantime_forms_and_every_form_of_before() {
        let ok = |s: &str| parse_duration(s).unwrap_or_else(|e| panic!("{s}: {e}"));
        let ms = Duration::from_millis;
        for (s, d) in [
            ("90", ms(90_000)),
            ("2.5", ms(2_500)),
            ("90s", ms(90_000)),
            (" 10 m ", ms(600_000)),
            ("1h", ms(3_600_000)),
            ("500ms", ms(500)),
            ("1.5s", ms(1_500)),
            (".5s", ms(500)),
            ("1e3ms", ms(1_000)),
            ("1h30m", ms(5_400_000)),
            ("2d", ms(172_800_000)),
            ("7d", MAX_DURATION),
            ("0", Duration::ZERO),
        ] {
            assert_eq!(ok(s), d, "{s}");
        }
        let err = |s: &str| parse_duration(s).expect_err(s);
        assert_eq!(err("30d"), "`30d` must be between 0 and 7 days");
        assert_eq!(err("-1s"), "`-1s` must be between 0 and 7 days");
        assert_eq!(err("1e9s"), "`1e9s` must be between 0 and 7 days");
        let e = err("soon");
        assert!(
            e.starts_with("`soon` is not a duration") && e.contains("90s"),
            "{e}"
        );
        assert!(
            err("5 parsecs").contains("unknown time unit"),
            "{}",
            err("5 parsecs")
        );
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
