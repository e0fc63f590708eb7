//! Both cores overloaded: misses are counted and end in the safe stop.

use std::time::Duration;

use test_support::{assert_nothing_left, json, launched_children, missing_prerequisite};

use crate::{case, launcher};
use shared::process::now_ns;

/// Spins a SCHED_FIFO thread of priority `prio` on every CPU this test may
/// use (its affinity, the set the launcher's children inherit) for `dur`.
/// Returns false when the scheduler refuses (not root).
fn cpu_hog(prio: u8, dur: Duration) -> bool {
    let (tx, rx) = std::sync::mpsc::channel();
    let mut hogs = Vec::new();
    let cpus = shared::affinity::usable_cpus();
    assert!(
        !cpus.is_empty(),
        "no usable CPU read back (sched_getaffinity)"
    );
    for cpu in cpus {
        let tx = tx.clone();
        hogs.push(std::thread::spawn(move || {
            // The processes' own calls: pinned to `cpu`, then SCHED_FIFO.
            let _ = shared::affinity::pin_to(&[cpu]);
            let ok = shared::process::sched_fifo(prio, &mut Vec::new());
            let _ = tx.send(ok);
            if !ok {
                return;
            }
            let end = now_ns() + dur.as_nanos() as u64;
            while now_ns() < end {
                std::hint::spin_loop();
            }
        }));
    }
    drop(tx);
    let granted = rx.iter().all(|ok| ok);
    for h in hogs {
        let _ = h.join();
    }
    granted
}

#[test]
fn overload_on_both_cores_counts_misses_and_triggers_the_safe_stop() {
    let limit = 10u32;
    let mut prio: u8 = 80;
    let c = case("overload", |s| {
        s.timing.duration_s = 30.0;
        s.runtime.max_consecutive_misses = Some(limit);
        prio = s.runtime.priority;
    });
    let (env, dir) = (&c.env, c.env.path("run"));
    let l = launcher(env, &c.scenario, "realtime", &dir);
    launched_children(&env.prefix, l.pid());
    std::thread::sleep(Duration::from_millis(1500));
    let hog = Duration::from_millis(400);
    if !cpu_hog((prio + 10).min(99), hog) {
        missing_prerequisite(
            "SCHED_FIFO refused to this test (not root); cannot out-prioritise the controller",
        );
        drop(l);
        return;
    }
    let (status, err) = l.wait_status(Duration::from_secs(60));
    eprintln!("fnnpid run stderr:\n{err}");
    assert_eq!(
        status.code(),
        Some(1),
        "the safe stop ends the run with a failure"
    );
    assert!(
        err.contains("consecutive deadline misses")
            && err.contains("runtime.max_consecutive_misses"),
        "the launcher says what happened:\n{err}"
    );
    assert!(!err.contains("panicked"), "no crash:\n{err}");
    let summary = json(&dir.join("summary.json"));
    let t = &summary["timing"];
    eprintln!("timing: {t}");
    assert!(t["misses"].as_u64().unwrap() >= u64::from(limit), "{t}");
    assert!(
        t["max_consecutive_misses"].as_u64().unwrap() >= u64::from(limit),
        "{t}"
    );
    assert!(
        t["ticks"].as_u64().unwrap() < 30_000,
        "the run stopped early: {t}"
    );
    crate::outcome_says(&dir, "consecutive deadline misses");
    assert_nothing_left(&env.prefix);
}
