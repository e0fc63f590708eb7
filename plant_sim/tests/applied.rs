//! Each sample says which command was applied over the period that produced
//! it, through the device's command delay: the loop delay of plant_sim is
//! 1 + `device.command_delay_periods` (docs/CONTRACT.md, "The loop delay").

use nalgebra::Vector2;
use plant_sim::Plant;
use shared::msg::state_flags::APPLIED_REPORTED;
use shared::Scenario;

fn passive(delay: u32) -> Scenario {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/passive.toml");
    let mut spec = Scenario::load(std::path::Path::new(path))
        .expect("passive.toml")
        .spec()
        .clone();
    spec.device.command_delay_periods = delay;
    Scenario::from_spec(spec, "test").expect("scenario")
}

#[test]
fn a_sample_reports_the_command_applied_over_its_period_through_the_delay() {
    for d in [0u32, 1, 3] {
        let mut p = Plant::new(&passive(d));
        assert_eq!(p.sample().applied_age(), None, "d = {d}: tick 0 has none");
        for k in 0..20u64 {
            // The command answering state k, as a controller sends it.
            p.step(Vector2::new(0.01, 0.0));
            let s = p.sample();
            assert_eq!(s.tick, k + 1);
            let want = (s.tick > u64::from(d)).then_some(1 + d);
            assert_eq!(s.applied_age(), want, "d = {d}, tick {}", s.tick);
            let st = s.to_state(0, 0);
            assert_eq!(st.applied(), want);
            assert_eq!(st.flags & APPLIED_REPORTED != 0, want.is_some());
            assert_eq!(st.applied_age, want.unwrap_or(0));
        }
    }
}

#[test]
fn the_safe_torque_and_an_older_command_are_reported_as_such() {
    let mut p = Plant::new(&passive(1));
    p.step_command(Vector2::zeros(), Some(0));
    p.step_command(Vector2::zeros(), None); // the device's safe torque
    assert_eq!(
        p.sample().applied_tick,
        Some(0),
        "command 0, one period late"
    );
    assert_eq!(p.sample().applied_age(), Some(2));
    p.step_command(Vector2::zeros(), Some(1)); // a held command answering 1
    assert_eq!(
        p.sample().applied_tick,
        None,
        "the safe torque, one period late"
    );
    p.step_command(Vector2::zeros(), Some(1));
    assert_eq!(p.sample().applied_age(), Some(3));
    // Replacing the state keeps what was applied to reach it.
    let st = p.state();
    p.set_state(st);
    assert_eq!(p.sample().applied_age(), Some(3));
}
