//! Tests of the parent module.

use super::*;

/// The paper scenario, `seconds` long.
fn paper(seconds: f64) -> Scenario {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml");
    let mut spec = Scenario::load(path).expect("paper.toml").spec().clone();
    spec.timing.duration_s = seconds;
    spec.disturbances.clear();
    Scenario::from_spec(spec, "paper").expect("valid")
}

fn check(text: &str, ticks: u64) -> Result<(), FaultRangeError> {
    FaultSchedule::parse(text)
        .unwrap_or_else(|e| panic!("{e}"))
        .check_run(ticks)
}

#[test]
fn rules_that_inject_nothing_are_refused_naming_fault_tick_and_range() {
    for (text, item, why) in [
        (
            "lost@100/10..50",
            "lost@100/10..50",
            "UNTIL 50 is not after TICK 100",
        ),
        (
            "lost@100/10..100",
            "lost@100/10..100",
            "UNTIL 100 is not after TICK 100",
        ),
        (
            "lost@2000",
            "lost@2000",
            "TICK 2000 is past the run's last tick 1999",
        ),
        (
            "miss@5000/3",
            "miss@5000/3",
            "TICK 5000 is past the run's last tick 1999",
        ),
        (
            "stall:4@2500/7..3000",
            "stall:4@2500/7..3000",
            "TICK 2500 is past",
        ),
        ("miss@1, late:0@10", "late:0@10", "N = 0 delays nothing"),
        ("cmd-late:0@10", "cmd-late:0@10", "N = 0"),
        ("stall:0@10/5", "stall:0@10/5", "N = 0"),
    ] {
        let e = check(text, 2000).expect_err(text);
        let msg = e.to_string();
        assert_eq!(e.item, item, "{text}: {msg}");
        assert!(
            msg.contains(&format!("`{item}`"))
                && msg.contains(why)
                && msg.contains("ticks 0..=1999, 2000 in all"),
            "{text}: {msg}"
        );
    }
    let e = check("lost@100/10..50", 2000).unwrap_err();
    assert!(e.to_string().contains("(state lost)"), "{e}");
}

#[test]
fn rules_that_inject_something_are_accepted() {
    for text in [
        "",
        "lost@0",
        "lost@1999",
        "lost@0/1",
        "lost@1990/100",
        "lost@100/10..101",
        "late:1@1999,miss@1999,cmd-late:1@1999,stall:1@1999",
        "stall:8@5194/1..5195",
    ] {
        let ticks = if text.contains("5194") { 10_000 } else { 2000 };
        check(text, ticks).unwrap_or_else(|e| panic!("{text}: {e}"));
    }
}

/// The last tick is a tick like any other: each kind of fault there
/// changes the run (so only a TICK past it injects nothing).
#[test]
fn every_kind_at_the_last_tick_changes_the_run() {
    let s = paper(2.0);
    let n = s.ticks();
    let (clean, _) =
        run_with_faults(&s, ControllerKind::FnnPid, &FaultSchedule::none()).expect("runs");
    for fault in [
        Fault::StateLost,
        Fault::StateLate(1),
        Fault::ReleaseMissed,
        Fault::CommandLate(1),
        Fault::PlantStall(1),
    ] {
        let f = FaultSchedule::none().with(n - 1, fault);
        f.check_run(n).expect("accepted");
        let (got, _) = run_with_faults(&s, ControllerKind::FnnPid, &f).expect("runs");
        assert_eq!(got.len(), clean.len());
        assert_ne!(
            got,
            clean,
            "{fault:?} at the last tick {} changed nothing",
            n - 1
        );
    }
}

#[test]
fn every_release_is_accounted_for_and_the_plant_lost_stop_is_reported() {
    let s = paper(2.0);
    let n = s.ticks();
    let lost = u64::from(s.runtime.plant_lost_ticks);
    let stale_ticks = u64::from(s.runtime.stale_ticks);
    assert!(lost < n, "the run must outlast plant_lost_ticks");
    for text in [
        "lost@0/1",
        "lost@500/1",
        "lost@0/1,miss@1500/3",
        "stall:8@100,miss@7/11",
        "",
    ] {
        let f = FaultSchedule::parse(text).expect("parses");
        let (recs, c) = run_with_faults(&s, ControllerKind::FnnPid, &f).expect("runs");
        assert_eq!(recs.len() as u64, n);
        assert_eq!(c.releases, n, "{text}");
        assert_eq!(
            c.fresh + c.stale + c.missed + c.after_stop,
            n,
            "{text}: {c:?}"
        );
        let stop = u64::from(c.stop_cause == Some(StopCause::PlantLost));
        assert_eq!(c.stale, c.held + c.safe + stop, "{text}: {c:?}");
        let line = c.to_string();
        assert!(line.contains(&format!("{n} releases in all")), "{line}");
        if let Some(k) = c.safe_stop_at {
            assert_eq!(c.after_stop, n - 1 - k, "{text}");
            assert!(
                line.contains(&format!("safe stop at release {k}"))
                    && line.contains("plant lost")
                    && line.contains(&format!("the {} releases after it", c.after_stop))
                    && line.contains("1 safe stop"),
                "{text}: {line}"
            );
        } else {
            assert_eq!(c.after_stop, 0);
            assert!(!line.contains("safe stop"), "{text}: {line}");
        }
    }
    // `lost@0/1` on 2000 ticks: releases 0 .. plant_lost_ticks − 1 are stale
    // (held, then safe), the last of them the safe stop; none after it runs.
    let f = FaultSchedule::parse("lost@0/1").expect("parses");
    let (_, c) = run_with_faults(&s, ControllerKind::FnnPid, &f).expect("runs");
    assert_eq!(c.safe_stop_at, Some(lost - 1));
    assert_eq!(c.last_state, None);
    assert_eq!((c.fresh, c.stale, c.missed), (0, lost, 0));
    assert_eq!(c.held, stale_ticks - 1);
    assert_eq!(c.safe, lost - stale_ticks);
    assert_eq!(c.after_stop, n - lost);
}

#[test]
fn missed_releases_in_a_row_reach_the_controllers_miss_limit_and_stop_the_run() {
    // The controller process stops safely after runtime.max_consecutive_misses
    // missed releases in a row; the fault sim must stop where it would.
    let mut s = paper(2.0);
    let n = s.ticks();
    let limit = s.runtime.max_consecutive_misses(&s.timing);
    assert!(limit > 1 && 100 + u64::from(limit) < n, "limit {limit}");
    let run = |s: &Scenario, text: &str| {
        let f = FaultSchedule::parse(text).expect("parses");
        run_with_faults(s, ControllerKind::FnnPid, &f)
            .expect("runs")
            .1
    };
    // One short of the limit, twice, a fresh release between: no stop.
    let short = u64::from(limit) - 1;
    let text = format!(
        "miss@100/1..{},miss@{}/1..{}",
        100 + short,
        101 + short,
        101 + 2 * short
    );
    let c = run(&s, &text);
    assert_eq!(
        (c.safe_stop_at, c.missed),
        (None, 2 * short),
        "{text}: {c:?}"
    );
    // The limit reached: the stop at the limit-th miss, counted as missed.
    let text = format!("miss@100/1..{}", 100 + 2 * u64::from(limit));
    let c = run(&s, &text);
    let at = 100 + u64::from(limit) - 1;
    assert_eq!(c.safe_stop_at, Some(at), "{text}: {c:?}");
    assert_eq!(c.stop_cause, Some(StopCause::Misses(limit)));
    assert_eq!(c.missed, u64::from(limit));
    assert_eq!(c.after_stop, n - 1 - at);
    assert_eq!(c.fresh + c.stale + c.missed + c.after_stop, n);
    assert_eq!(c.last_state, Some(99));
    let line = c.to_string();
    assert!(
        line.contains(&format!("safe stop at release {at}"))
            && line.contains(&format!("{limit} consecutive missed releases"))
            && !line.contains("plant lost")
            && !line.contains("1 safe stop"),
        "the stop release is missed, not stale: {line}"
    );
    // The plant gets the safe stop: it ends in its own safe behaviour.
    assert!(c.plant_safe > 0, "{c:?}");
    // No limit (0): the same schedule runs to the end.
    s = {
        let mut spec = s.spec().clone();
        spec.runtime.max_consecutive_misses = Some(0);
        Scenario::from_spec(spec, "no limit").expect("valid")
    };
    let c = run(&s, &text);
    assert_eq!(
        (c.safe_stop_at, c.missed),
        (None, 2 * u64::from(limit)),
        "{c:?}"
    );
}

#[test]
fn rules_print_in_the_schedule_grammar() {
    for text in [
        "lost@5",
        "late:2@10/3..20",
        "stall:4@7/9",
        "cmd-late:1@2",
        "miss@0/1",
    ] {
        let f = FaultSchedule::parse(text).expect("parses");
        assert_eq!(f.rules[0].to_string(), text);
    }
}
