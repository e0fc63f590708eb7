//! The controller dies: the realtime plant goes safe and keeps publishing
//! until a new controller takes over; the lockstep plant stops saying when.

use std::time::Duration;

use shared::msg::{state_flags as sf, PlantState};
use test_support::assert_nothing_left;

use crate::{case, lockstep_case, lockstep_loop_running, loop_running, start, Spy};

#[test]
fn controller_killed_plant_goes_safe_keeps_publishing_and_a_new_controller_takes_over() {
    let timeout_ticks = 20u32;
    let c = case("ctrlkill", |s| {
        s.timing.duration_s = 120.0;
        s.runtime.command_timeout_ticks = timeout_ticks;
        s.runtime.max_consecutive_misses = Some(0);
        s.runtime.plant_lost_ticks = 100_000;
    });
    let (env, scenario) = (&c.env, &c.scenario);
    let mut spy = Spy::<PlantState>::new(&env.prefix);
    let (plant, first) = loop_running(env, scenario, "realtime", &[], &mut spy, 500);
    assert!(
        spy.seen
            .iter()
            .rev()
            .take(100)
            .all(|s| s.flags & sf::SAFE_MODE == 0),
        "no safe mode while the controller runs"
    );
    first.signal(libc::SIGKILL);
    spy.drain();
    let kill_tick = spy.seen.last().unwrap().tick;
    drop(first);

    spy.wait_for(
        Duration::from_secs(10),
        "the plant did not enter its safe behaviour",
        |s| s.iter().any(|x| x.flags & sf::SAFE_MODE != 0),
    );
    let safe_from = spy
        .seen
        .iter()
        .find(|x| x.flags & sf::SAFE_MODE != 0)
        .unwrap()
        .tick;
    eprintln!("controller killed near plant tick {kill_tick}, safe mode from tick {safe_from}");
    assert!(
        safe_from <= kill_tick + u64::from(timeout_ticks) + 50,
        "the command timeout is {timeout_ticks} ticks: killed near {kill_tick}, safe from {safe_from}"
    );
    // It keeps publishing, with finite values, damped.
    let n = spy.seen.len();
    spy.wait_for(
        Duration::from_secs(10),
        "the plant stopped publishing",
        |s| s.len() > n + 300,
    );
    assert!(spy.seen.iter().all(PlantState::is_finite));

    // A restarted controller takes over: states leave safe mode.
    let second = start("controller", env, scenario, "realtime", &[]);
    let mark = spy.seen.len();
    let took_over = spy.until(Duration::from_secs(30), |s| {
        s.len() > mark
            && s[mark..]
                .iter()
                .rev()
                .take(200)
                .filter(|x| x.flags & sf::SAFE_MODE == 0)
                .count()
                >= 200
    });
    let mut second = second;
    assert!(
        took_over,
        "the restarted controller did not take over (alive: {})",
        second.try_wait().is_none()
    );
    second.terminate(Duration::from_secs(20));
    // The plant may end by itself on the stopped controller's safe stop.
    plant.signal(libc::SIGTERM);
    let out = plant.wait_output(Duration::from_secs(20));
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("plant: {stdout}");
    assert!(stdout.contains("ticks in safe mode"), "{stdout}");
    drop(spy);
    assert_nothing_left(&env.prefix);
}

#[test]
fn controller_killed_in_lockstep_plant_stops_saying_when() {
    let c = lockstep_case("ctrlkillls", 300);
    let (spy, plant, controller) = lockstep_loop_running::<PlantState>(&c.env, &c.scenario);
    controller.signal(libc::SIGKILL);
    drop(controller);
    let (status, err) = plant.wait_status(Duration::from_secs(30));
    eprintln!("plant stderr:\n{err}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("no command for tick") && err.contains("within 300 ms"),
        "the message says what and when:\n{err}"
    );
    drop(spy);
    assert_nothing_left(&c.env.prefix);
}
