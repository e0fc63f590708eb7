//! Bad commands on the wire: rejected and counted; the plant goes safe with
//! a finite state.

use std::time::{Duration, Instant};

use shared::msg::{state_flags as sf, JointCommand, PlantState};
use test_support::{assert_nothing_left, LoopPeer};

use crate::{case, start, SPY_BUFFER};

#[test]
fn bad_commands_are_rejected_and_the_plant_goes_safe_with_finite_state() {
    let c = case("badcmds", |s| {
        s.timing.duration_s = 60.0;
        s.runtime.command_timeout_ticks = 20;
    });
    let env = &c.env;
    let peer = LoopPeer::open("fake-controller", &env.prefix, SPY_BUFFER);
    let (states, commands) = peer.controller_side(SPY_BUFFER);
    let plant = start("plant_sim", env, &c.scenario, "realtime", &[]);
    let mut seen: Vec<PlantState> = Vec::new();
    let mut sent = 0u64;
    let start_t = Instant::now();
    let mut first_good = None;
    while start_t.elapsed() < Duration::from_secs(20) && seen.len() < 1500 {
        while let Ok(Some(s)) = states.receive() {
            seen.push(*s.payload());
        }
        if let Some(last) = seen.last().filter(|s| s.tick >= 10) {
            let tick = last.tick;
            let cmd = match first_good {
                // One valid command first, then only bad ones.
                None => {
                    first_good = Some(tick);
                    JointCommand {
                        tick,
                        tau: [0.5, 0.1],
                        ..Default::default()
                    }
                }
                Some(g) => match sent % 5 {
                    0 => JointCommand {
                        tick,
                        tau: [f64::NAN, 0.0],
                        ..Default::default()
                    },
                    1 => JointCommand {
                        tick,
                        tau: [0.0, f64::INFINITY],
                        ..Default::default()
                    },
                    // Finite, but older than the command already applied.
                    2 => JointCommand {
                        tick: g.saturating_sub(1),
                        tau: [50.0, 50.0],
                        ..Default::default()
                    },
                    // Answers a state the plant has not published.
                    3 => JointCommand {
                        tick: tick + 1_000,
                        tau: [50.0, 50.0],
                        ..Default::default()
                    },
                    // Stamped 10 s in the future.
                    _ => JointCommand {
                        tick,
                        stamp_ns: shared::process::now_ns() + 10_000_000_000,
                        tau: [50.0, 50.0],
                        ..Default::default()
                    },
                },
            };
            commands.send_copy(cmd).unwrap();
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let out = plant.terminate(Duration::from_secs(20));
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("sent {sent} commands; plant: {stdout}");
    assert!(
        seen.len() > 500,
        "the plant kept publishing: {}",
        seen.len()
    );
    assert!(
        seen.iter().all(PlantState::is_finite),
        "a bad command reached the plant's state"
    );
    assert!(
        seen.iter().any(|s| s.flags & sf::SAFE_MODE != 0),
        "without a valid command the plant goes safe"
    );
    let rejected: u64 = stdout
        .split(", ")
        .find_map(|p| {
            p.strip_suffix(" rejected")
                .and_then(|n| n.trim().parse().ok())
        })
        .unwrap_or(0);
    assert!(rejected > 0, "the plant counts rejected commands: {stdout}");
    assert!(
        stdout.contains("plant: last rejected command: "),
        "and says why: {stdout}"
    );
    assert!(
        stdout.contains("1 commands applied"),
        "only the valid one: {stdout}"
    );
    drop((commands, states, peer));
    assert_nothing_left(&env.prefix);
}
