//! At most one controller (and one plant) per prefix.

use std::time::Duration;

use test_support::{
    assert_nothing_left, fnnpid_run, leftover_services, process, run, shown, wait_until,
    ChildGuard, TestEnv,
};

fn start(name: &str, env: &TestEnv, scenario: &std::path::Path) -> ChildGuard {
    ChildGuard::spawn(name, &mut process(name, scenario, &env.prefix, "realtime"))
}

#[test]
fn second_controller_and_second_run_on_the_same_prefix_are_refused() {
    let (env, scenario, _) = TestEnv::with_scenario("refusal", |s| {
        s.timing.duration_s = 60.0;
        // A stall of this shared machine must not end the first run.
        s.runtime.max_consecutive_misses = Some(0);
    });
    let plant = start("plant_sim", &env, &scenario);
    let controller = start("controller", &env, &scenario);
    assert!(
        wait_until(Duration::from_secs(20), || leftover_services(&env.prefix)
            .len()
            == 3),
        "plant and controller did not open their services"
    );
    std::thread::sleep(Duration::from_millis(500));

    let second = run(
        "second controller",
        &mut process("controller", &scenario, &env.prefix, "realtime"),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(
        !second.status.success(),
        "a second controller must be refused"
    );
    assert!(
        err.contains("already running") && err.contains(&env.prefix),
        "the refusal must say why and name the prefix:\n{err}"
    );

    let dir = env.path("run");
    let launcher = run(
        "fnnpid run",
        &mut fnnpid_run("realtime", &scenario, &dir, &env.prefix),
        Duration::from_secs(60),
    );
    let err = String::from_utf8_lossy(&launcher.stderr);
    assert_eq!(
        launcher.status.code(),
        Some(2),
        "a run on a busy prefix is refused before it starts anything:\n{err}"
    );
    assert!(
        err.contains("is in use by a live run") && err.contains(&env.prefix),
        "the refusal says why and names the prefix:\n{err}"
    );
    assert!(!dir.exists(), "nothing written for a refused prefix");

    // The first pair was not disturbed.
    let plant = undisturbed("plant", plant);
    let controller = undisturbed("controller", controller);
    controller.signal(libc::SIGTERM);
    plant.signal(libc::SIGTERM);
    let _ = controller.wait_status(Duration::from_secs(20));
    let _ = plant.wait_status(Duration::from_secs(20));
    assert_nothing_left(&env.prefix);
}

/// `child` if it still runs; else the test fails with what it said.
fn undisturbed(name: &str, mut child: ChildGuard) -> ChildGuard {
    if child.try_wait().is_some() {
        let out = child.wait_output(Duration::from_secs(5));
        panic!("the running {name} was disturbed:\n{}", shown(&out));
    }
    child
}
