//! Unit tests of the replay's comparison and row checks.
use super::*;

fn row(tick: u64, tau: [f64; 2]) -> TickRecord {
    TickRecord {
        tick,
        t: tick as f64 * 0.001,
        tau,
        ..TickRecord::default()
    }
}

#[test]
fn identical_torques_give_no_difference() {
    let mut d = Vec::new();
    compare(&row(3, [1.5, -2.0]), [1.5, -2.0], 0.0, &mut d);
    assert!(d.is_empty());
}

#[test]
fn one_ulp_is_a_difference_bit_for_bit_but_not_with_a_tolerance() {
    let a = 1.5f64;
    let b = f64::from_bits(a.to_bits() + 1);
    let mut d = Vec::new();
    compare(&row(7, [a, 0.0]), [b, 0.0], 0.0, &mut d);
    assert_eq!(
        d,
        vec![Difference {
            tick: 7,
            joint: 1,
            recorded: a,
            replayed: b
        }]
    );
    d.clear();
    compare(&row(7, [a, 0.0]), [b, 0.0], 1e-12, &mut d);
    assert!(d.is_empty());
}

#[test]
fn rows_must_be_every_tick_with_a_state() {
    let rows = vec![row(0, [0.0; 2]), row(2, [0.0; 2])];
    assert!(check_rows(&rows, 0.001).is_err());
    let mut r = row(1, [0.0; 2]);
    r.q[0] = f64::NAN;
    assert!(check_rows(&[row(0, [0.0; 2]), r], 0.001).is_err());
    let mut stale = row(1, [0.0; 2]);
    stale.t = 0.0;
    assert_eq!(check_rows(&[row(0, [0.0; 2]), stale], 0.001).ok(), Some(1));
}

mod in_process_replay {
    use controller::{Controller, Observation};
    use shared::msg::telemetry_flags as tf;
    use shared::Scenario;

    use crate::in_process::{replay, Recorded};
    use runfolder::record::TickRecord;

    fn scenario() -> Scenario {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml");
        Scenario::load(std::path::Path::new(path)).expect("scenarios/paper.toml")
    }

    fn obs(r: &TickRecord) -> Observation {
        crate::in_process::observation(r, r.tick)
    }

    /// A recording as a realtime loop would write it, with the torques
    /// worked out by stepping the law directly: (state tick, flags) per tick.
    fn recording(s: &Scenario) -> (Vec<TickRecord>, Vec<Recorded>) {
        let states = sim::run_collect(s, s.controller.kind).expect("sim");
        let mut law = Controller::new(s, s.controller.kind).expect("law");
        let plan: [(u64, u32); 8] = [
            (0, 0),
            (1, 0),
            (1, tf::STALE | tf::HOLD),
            (3, 0), // a gap of 2 periods
            (3, tf::REJECTED | tf::SAFE),
            (3, tf::MISS | tf::SKIPPED),
            (3, tf::STALE | tf::HOLD),
            (7, 0),
        ];
        let (mut rows, mut tel) = (Vec::new(), Vec::new());
        let mut last = [0.0; 2];
        for (k, &(st, flags)) in plan.iter().enumerate() {
            let state = states[st as usize];
            let tau = if flags == 0 {
                let o = law.step(&obs(&state));
                [o.tau.x, o.tau.y]
            } else if flags & tf::SAFE != 0 {
                [0.0, 0.0] // safe_policy zero-torque
            } else {
                last // hold, or a skipped release's last command
            };
            last = tau;
            rows.push(TickRecord {
                tick: k as u64,
                tau,
                // Not this plan's loop delay: not compared.
                delay_measured: f64::NAN,
                delay_used: f64::NAN,
                ..state
            });
            tel.push(Recorded {
                tick: k as u64,
                state_tick: st,
                flags,
            });
        }
        (rows, tel)
    }

    #[test]
    fn stale_held_rejected_and_skipped_ticks_replay_exactly() {
        let s = scenario();
        let (rows, tel) = recording(&s);
        let r = replay(&s, s.controller.kind, &rows, &tel, 0.0).expect("replay");
        assert_eq!(r.ticks, 8);
        assert!(r.diffs.is_empty(), "{:?}", r.diffs);
        assert_eq!(r.decisions_differing, 0);
    }

    #[test]
    fn a_recorded_decision_or_gap_that_is_not_the_loops_is_reported() {
        let s = scenario();
        let (rows, mut tel) = recording(&s);
        // Tick 2 recorded as safe where the policy holds (stale_ticks 20).
        tel[2].flags = tf::STALE | tf::SAFE;
        let r = replay(&s, s.controller.kind, &rows, &tel, 0.0).expect("replay");
        assert_eq!(r.decisions_differing, 1);
        assert_eq!(r.first_decision_difference, Some(2));
        // Tick 2 recorded as fresh: the law steps once more, torques differ.
        let (rows, mut tel) = recording(&s);
        tel[2].flags = 0;
        let r = replay(&s, s.controller.kind, &rows, &tel, 0.0).expect("replay");
        assert!(!r.diffs.is_empty());
        // Tick 3 stepped on state 2 instead of 3: another gap, other torques.
        let (rows, mut tel) = recording(&s);
        tel[3].state_tick = 2;
        let r = replay(&s, s.controller.kind, &rows, &tel, 0.0).expect("replay");
        assert!(r.diffs.iter().any(|d| d.tick == 3), "{:?}", r.diffs);
    }

    /// The sim's own records (every tick stepped on its own state) replay
    /// with the same loop delay; a recorded delay that is not the law's is
    /// reported.
    #[test]
    fn the_recorded_loop_delay_is_compared() {
        let mut s = scenario();
        let mut spec = s.spec().clone();
        spec.timing.duration_s = 1.2;
        spec.device.command_delay_periods = 2;
        s = Scenario::from_spec(spec, "test").expect("scenario");
        let rows = sim::run_collect(&s, s.controller.kind).expect("sim");
        assert_eq!(rows[10].applied(), Some(3), "plant_sim's delay 1 + d");
        let tel: Vec<Recorded> = rows
            .iter()
            .map(|r| Recorded {
                tick: r.tick,
                state_tick: r.tick,
                flags: 0,
            })
            .collect();
        let r = replay(&s, s.controller.kind, &rows, &tel, 0.0).expect("replay");
        assert!(r.diffs.is_empty(), "{:?}", r.diffs.first());
        assert_eq!((r.delay_differing, r.first_delay_difference), (0, None));
        let mut wrong = rows.clone();
        wrong[40].delay_used += 1.0;
        let r = replay(&s, s.controller.kind, &wrong, &tel, 0.0).expect("replay");
        assert_eq!((r.delay_differing, r.first_delay_difference), (1, Some(40)));
        // A folder without the delay columns compares none.
        let mut old = rows.clone();
        for r in &mut old {
            r.delay_measured = f64::NAN;
            r.delay_used = f64::NAN;
        }
        let r = replay(&s, s.controller.kind, &old, &tel, 0.0).expect("replay");
        assert_eq!(r.delay_differing, 0);
    }
}
