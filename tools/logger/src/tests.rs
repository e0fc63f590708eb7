use super::*;
use shared::process::SAFE_STOP_GRACE_MS;

/// A state as a device publishes it: from tick 1 on it reports the command
/// answering the state before it applied (loop delay 1).
fn state(tick: u64) -> PlantState {
    PlantState {
        tick,
        t: tick as f64 * 1e-3,
        q: [tick as f64, 0.5],
        flags: if tick > 0 {
            shared::msg::state_flags::APPLIED_REPORTED
        } else {
            0
        },
        applied_age: u32::from(tick > 0),
        ..Default::default()
    }
}
fn cmd(tick: u64) -> JointCommand {
    JointCommand {
        tick,
        tau: [1.0, -(tick as f64)],
        ..Default::default()
    }
}
fn tel(tick: u64) -> Telemetry {
    Telemetry {
        tick,
        state_tick: tick,
        t: tick as f64 * 1e-3,
        f_ref: 10.0,
        tau: [1.0, -(tick as f64)],
        ..Default::default()
    }
}

/// Feeds each of `ticks` to `log` as the loop publishes it: state, command,
/// telemetry.
fn feed(log: &mut Logger, ticks: impl IntoIterator<Item = u64>) {
    for k in ticks {
        log.on_state(&state(k)).unwrap();
        log.on_command(&cmd(k)).unwrap();
        log.on_telemetry(&tel(k)).unwrap();
    }
}

fn rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("ticks.csv")).unwrap_or_default();
    text.lines().skip(1).map(str::to_string).collect()
}

fn gaps_csv(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("gaps.csv")).unwrap()
}

fn log_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("log.json")).unwrap()).unwrap()
}

#[test]
fn complete_run_logs_every_tick_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Logger::create(dir.path(), 50).unwrap();
    for k in 0..50 {
        // Arrival order across streams varies; within a stream it is kept.
        log.on_telemetry(&tel(k)).unwrap();
        log.on_command(&cmd(k)).unwrap();
        log.on_state(&state(k)).unwrap();
    }
    assert!(log.saw_last_tick());
    let s = log.finish(EndReason::LastTick).unwrap();
    assert_eq!(
        (s.ticks_logged, s.ticks_lost, s.rows_incomplete),
        (50, 0, 0)
    );
    let r = rows(dir.path());
    assert_eq!(r.len(), 50);
    for (k, line) in r.iter().enumerate() {
        assert!(line.starts_with(&format!("{k},")), "row {k}: {line}");
        assert!(!line.contains("NaN"), "row {k}: {line}");
    }
    assert_eq!(gaps_csv(dir.path()), "first_tick,last_tick,count\n");
}

#[test]
fn lost_telemetry_is_written_as_gaps_and_accounts_for_every_tick() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Logger::create(dir.path(), 100).unwrap();
    feed(
        &mut log,
        (3..100).filter(|k| !(40..45).contains(k) && *k != 70),
    );
    let s = log.finish(EndReason::LastTick).unwrap();
    assert_eq!(s.ticks_logged + s.ticks_lost, 100);
    assert_eq!(s.ticks_lost, 3 + 5 + 1);
    let want = [(0, 2, 3), (40, 44, 5), (70, 70, 1)];
    let got: Vec<_> = s
        .gaps
        .iter()
        .map(|g| (g.first_tick, g.last_tick, g.count))
        .collect();
    assert_eq!(got, want);
    assert_eq!(
        gaps_csv(dir.path()),
        "first_tick,last_tick,count\n0,2,3\n40,44,5\n70,70,1\n"
    );
    assert_eq!(rows(dir.path()).len() as u64, s.ticks_logged);
}

#[test]
fn stopped_early_counts_the_unseen_tail_as_a_gap() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Logger::create(dir.path(), 10).unwrap();
    feed(&mut log, 0..4);
    assert!(!log.saw_last_tick());
    let s = log.finish(EndReason::Signal).unwrap();
    assert_eq!((s.ticks_logged, s.ticks_lost), (4, 6));
    assert_eq!(
        s.gaps,
        vec![Gap {
            first_tick: 4,
            last_tick: 9,
            count: 6
        }]
    );
    let json = log_json(dir.path());
    assert_eq!(json["ticks_logged"], 4);
    assert_eq!(json["ticks_lost"], 6);
    assert_eq!(json["end"], "signal");
    assert_eq!(json["lost_after_stop"], 6);
}

#[test]
fn a_row_waits_for_its_state_and_is_written_incomplete_once_it_is_lost() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Logger::create(dir.path(), 10).unwrap();
    log.on_telemetry(&tel(0)).unwrap();
    log.on_telemetry(&tel(1)).unwrap();
    assert_eq!(log.rows_pending(), 2);
    log.on_state(&state(0)).unwrap();
    assert_eq!(
        log.rows_pending(),
        1,
        "row 0 is written once its state is there"
    );
    // State 1 lost: state 2 proves it will not come.
    log.on_state(&state(2)).unwrap();
    assert_eq!(log.rows_pending(), 0);
    let s = log.finish(EndReason::Signal).unwrap();
    assert_eq!(s.rows_incomplete, 1);
    let r = rows(dir.path());
    assert_eq!(r.len(), 2);
    assert!(!r[0].contains("NaN"), "{}", r[0]);
    assert!(r[1].contains("NaN"));
}

#[test]
fn repeated_and_out_of_range_ticks_are_ignored_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Logger::create(dir.path(), 3).unwrap();
    feed(&mut log, [0, 1, 1, 0, 2, 7]);
    let s = log.finish(EndReason::LastTick).unwrap();
    assert_eq!((s.ticks_logged, s.ticks_lost), (3, 0));
    assert_eq!(s.out_of_order, 2);
    assert_eq!(s.beyond_last_tick, 3);
}
#[test]
fn safe_stop_is_noted_and_ends_with_the_unrun_ticks_as_one_gap() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Logger::create(dir.path(), 100).unwrap();
    for k in 0..30 {
        feed(&mut log, [k]);
        assert_eq!(log.safe_stop_tick(), None, "tick {k}");
    }
    // The controller gives up after tick 29: its safe command repeats that tick.
    let last = JointCommand {
        flags: command_flags::SAFE_STOP | command_flags::SAFE | command_flags::FINAL,
        ..cmd(29)
    };
    log.on_command(&last).unwrap();
    assert_eq!(log.safe_stop_tick(), Some(29));
    assert!(!log.saw_last_tick());
    let s = log.finish(EndReason::SafeStop).unwrap();
    assert_eq!(
        (s.ticks_logged, s.ticks_lost, s.lost_after_stop),
        (30, 70, 70)
    );
    assert_eq!(
        s.gaps,
        vec![Gap {
            first_tick: 30,
            last_tick: 99,
            count: 70
        }]
    );
    let json = log_json(dir.path());
    assert_eq!(json["end"], "safe-stop");
    assert_eq!(json["safe_stop_tick"], 29);
    assert_eq!(rows(dir.path()).len(), 30);
    assert_eq!(
        gaps_csv(dir.path()),
        "first_tick,last_tick,count\n30,99,70\n"
    );
}

#[test]
fn end_reason_waits_out_the_safe_stop_grace_and_a_signal_wins() {
    use std::time::Duration;
    let grace = Duration::from_millis(SAFE_STOP_GRACE_MS);
    assert_eq!(end_reason(false, false, None, false), None);
    assert_eq!(end_reason(false, false, Some(Duration::ZERO), false), None);
    assert_eq!(end_reason(false, false, Some(grace / 2), false), None);
    assert_eq!(
        end_reason(false, false, Some(grace), false),
        Some(EndReason::SafeStop)
    );
    assert_eq!(
        end_reason(false, true, Some(grace / 2), false),
        Some(EndReason::Signal)
    );
    assert_eq!(
        end_reason(true, true, Some(grace), false),
        Some(EndReason::LastTick)
    );
}

#[test]
fn a_silent_controller_ends_the_run_unless_a_stronger_reason_holds() {
    use std::time::Duration;
    let grace = Duration::from_millis(SAFE_STOP_GRACE_MS);
    assert_eq!(
        end_reason(false, false, None, true),
        Some(EndReason::ControllerGone)
    );
    assert_eq!(
        end_reason(false, false, Some(grace), true),
        Some(EndReason::SafeStop)
    );
    assert_eq!(end_reason(false, true, None, true), Some(EndReason::Signal));
    assert_eq!(
        controller_silence_limit(5_000),
        Duration::from_millis(6_000)
    );
    assert_eq!(
        serde_json::to_value(EndReason::ControllerGone).unwrap(),
        serde_json::json!("controller-gone")
    );
}

#[test]
fn a_decimated_run_tells_the_ticks_not_sent_from_the_ticks_lost() {
    let dir = tempfile::tempdir().unwrap();
    let ticks = 25;
    let mut log = Logger::create(dir.path(), ticks).unwrap();
    log.decimated_by(10);
    // A bridge with --every 10 sends 0, 10, 20 and the last tick (24); 10 is
    // lost on the way.
    for k in [0, 20, 24] {
        log.on_state(&state(k)).unwrap();
        log.on_telemetry(&tel(k)).unwrap();
    }
    let s = log.finish(EndReason::LastTick).unwrap();
    assert_eq!(s.ticks_logged + s.ticks_lost, ticks);
    assert_eq!(s.ticks_logged, 3);
    let d = s.decimation.expect("decimation");
    assert_eq!(d.every, 10);
    // 22 lost, of which tick 10 was sent: 21 not sent.
    assert_eq!(s.ticks_lost, 22);
    assert_eq!(d.ticks_not_sent, 21);
    let json = std::fs::read_to_string(dir.path().join("log.json")).unwrap();
    assert!(json.contains("\"ticks_not_sent\": 21"), "{json}");

    // Not decimated: no such field.
    let dir = tempfile::tempdir().unwrap();
    let log = Logger::create(dir.path(), 5).unwrap();
    let s = log.finish(EndReason::Signal).unwrap();
    assert_eq!(s.decimation, None);
    let json = std::fs::read_to_string(dir.path().join("log.json")).unwrap();
    assert!(!json.contains("decimation"), "{json}");
    // The final tick lost inside a gap counts as lost, not as not sent.
    let gaps = [Gap {
        first_tick: 21,
        last_tick: 24,
        count: 4,
    }];
    assert_eq!(Decimation::of(10, 25, &gaps).ticks_not_sent, 3);
    let gaps = [Gap {
        first_tick: 0,
        last_tick: 9,
        count: 10,
    }];
    assert_eq!(Decimation::of(10, 100, &gaps).ticks_not_sent, 9);
}

/// telemetry.csv's header is the one docs/CLI.md gives, and a row holds each
/// field under its own column: negative lateness and the largest values
/// included.
#[test]
fn telemetry_rows_match_their_header() {
    assert_eq!(
        telemetry_header(),
        "tick,state_tick,lateness_ns,compute_ns,cycle_ns,state_age_ns,misses,stale,rejected,consecutive_misses,flags,delay_measured,delay_used"
    );
    let t = Telemetry {
        tick: 7,
        state_tick: u64::MAX,
        lateness_ns: -12,
        compute_ns: 3,
        cycle_ns: 4,
        state_age_ns: 5,
        misses: 6,
        stale: 8,
        rejected: 9,
        consecutive_misses: u32::MAX,
        flags: 0b101,
        delay_measured: 3,
        delay_used: 2,
        ..Default::default()
    };
    let mut line = String::new();
    push_telemetry_row(&mut line, &t);
    assert_eq!(
        line,
        format!("7,{},-12,3,4,5,6,8,9,{},5,3,2\n", u64::MAX, u32::MAX)
    );
}

/// A row of ticks.csv carries its state's applied_age (−1 when the state
/// reported none, NaN when it was lost) and the telemetry's delay fields.
#[test]
fn rows_carry_the_states_applied_age_and_the_telemetrys_delay() {
    use shared::msg::state_flags::APPLIED_REPORTED;
    let dir = tempfile::tempdir().unwrap();
    let mut log = Logger::create(dir.path(), 3).unwrap();
    log.on_state(&state(0)).unwrap();
    log.on_telemetry(&tel(0)).unwrap();
    log.on_state(&PlantState {
        flags: APPLIED_REPORTED,
        applied_age: 2,
        ..state(1)
    })
    .unwrap();
    log.on_telemetry(&Telemetry {
        delay_measured: 2,
        delay_used: 2,
        ..tel(1)
    })
    .unwrap();
    // Tick 2's state is lost: its row's state values are NaN.
    log.on_telemetry(&Telemetry {
        delay_measured: 2,
        delay_used: 1,
        ..tel(2)
    })
    .unwrap();
    log.finish(EndReason::LastTick).unwrap();
    let back = runfolder::read_ticks(&dir.path().join("ticks.csv")).unwrap();
    let got: Vec<_> = back
        .iter()
        .map(|r| (r.applied(), r.delay_measured, r.delay_used))
        .collect();
    assert_eq!(
        got,
        [(None, 0.0, 0.0), (Some(2), 2.0, 2.0), (None, 2.0, 1.0)]
    );
    assert_eq!(back[0].applied_age, -1.0, "reported none");
    assert!(back[2].applied_age.is_nan(), "no state");
    let tel = std::fs::read_to_string(dir.path().join("telemetry.csv")).unwrap();
    assert!(tel.lines().nth(2).unwrap().ends_with(",0,2,2"), "{tel}");
}

/// The logger replays the safety envelope over the rows it joins: a joint
/// speed beyond the default limit from tick 20 on stops the controller at
/// tick 24 (hold 5 ms at 1 kHz), and `log.json` names it next to `end`; a
/// row of a tick that did not step the law (`STALE`) is not checked, and a
/// logger that is not told the envelope names nothing.
#[test]
fn log_json_names_the_envelope_limit_the_controller_stopped_on() {
    for replay in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        let mut log = Logger::create(dir.path(), 100).unwrap();
        if replay {
            log.check_envelope(Envelope::new(
                &shared::scenario::SafetySpec::default(),
                1e-3,
            ));
        }
        for k in 0..=24 {
            let mut s = state(k);
            if k >= 20 {
                s.dq = [0.5, -7.0];
            }
            let mut t = tel(k);
            if k == 22 {
                // A tick that did not step the law: not checked (checked,
                // its calm state would end the run of broken ticks).
                t.flags = telemetry_flags::STALE | telemetry_flags::HOLD;
                s.dq = [0.0, 0.0];
            }
            log.on_state(&s).unwrap();
            log.on_command(&cmd(k)).unwrap();
            log.on_telemetry(&t).unwrap();
        }
        log.on_command(&JointCommand {
            flags: command_flags::SAFE_STOP,
            ..cmd(24)
        })
        .unwrap();
        let s = log.finish(EndReason::SafeStop).unwrap();
        let j = log_json(dir.path());
        assert_eq!(j["end"], "safe-stop");
        if replay {
            let want = "safety envelope: joint speed 7.00 rad/s beyond \
                        safety.joint_speed_max_rad_s = 5 rad/s for 5 ticks (tick 24)";
            assert_eq!(s.envelope.as_deref(), Some(want));
            assert_eq!(j["envelope"], want);
        } else {
            assert_eq!(s.envelope, None);
            assert!(j.get("envelope").is_none(), "{j}");
        }
    }
}
