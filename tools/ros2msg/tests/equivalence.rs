//! The CDR body of each contract message is its `#[repr(C)]` bytes: a
//! decoder driven by the `.msg` text alone (CDR rules, field by field)
//! reads every field of `encode_exact(as_bytes())` back by name.

use ros2msg::{cdr, schema, Schema};
use shared::msg::{JointCommand, PlantState, Telemetry};

/// A number as the test compares it.
#[derive(Debug, PartialEq)]
enum N {
    I(i128),
    F(f64),
}

/// Decodes `cdr` (header included) by the fields of `s.msg`, as `(name, values)`.
fn decode(s: &Schema, cdr: &[u8]) -> Vec<(String, Vec<N>)> {
    assert_eq!(&cdr[..4], &cdr::HEADER);
    let body = &cdr[4..];
    let mut at = 0usize;
    let mut out = Vec::new();
    for line in s.msg.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() || line.contains('=') {
            continue; // comment or constant
        }
        let (ty, name) = line.split_once(' ').expect("type and name");
        let (base, count) = match ty.split_once('[') {
            Some((b, n)) => (
                b,
                n.trim_end_matches(']')
                    .parse::<usize>()
                    .expect("fixed array"),
            ),
            None => (ty, 1),
        };
        let size = match base {
            "uint64" | "int64" | "float64" => 8,
            "uint32" | "int32" => 4,
            other => panic!("type {other} not expected in {}", s.name),
        };
        let mut values = Vec::new();
        for _ in 0..count {
            at = at.div_ceil(size) * size;
            let b = &body[at..at + size];
            values.push(match base {
                "uint64" => N::I(u64::from_le_bytes(b.try_into().unwrap()).into()),
                "int64" => N::I(i64::from_le_bytes(b.try_into().unwrap()).into()),
                "float64" => N::F(f64::from_le_bytes(b.try_into().unwrap())),
                "uint32" => N::I(u32::from_le_bytes(b.try_into().unwrap()).into()),
                _ => N::I(i32::from_le_bytes(b.try_into().unwrap()).into()),
            });
            at += size;
        }
        out.push((name.trim().to_string(), values));
    }
    assert_eq!(at, body.len(), "{}: every byte is a field", s.name);
    out
}

fn f(v: &[f64]) -> Vec<N> {
    v.iter().map(|x| N::F(*x)).collect()
}

fn i(v: impl Into<i128>) -> Vec<N> {
    vec![N::I(v.into())]
}

fn check(s: &Schema, bytes: &[u8], want: Vec<(&str, Vec<N>)>) {
    let mut buf = Vec::new();
    cdr::encode_exact(bytes, &mut buf);
    let got = decode(s, &buf);
    let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
    let want_names: Vec<&str> = want.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, want_names, "{}: fields in order", s.name);
    for ((name, g), (_, w)) in got.iter().zip(&want) {
        assert_eq!(g, w, "{}.{name}", s.name);
    }
}

#[test]
fn a_plant_state_is_its_bytes_after_the_header() {
    let m = PlantState {
        tick: 1 << 40 | 3,
        stamp_ns: 123_456_789_012,
        t: 0.25,
        q: [0.1, 0.2],
        dq: [0.3, 0.4],
        ee: [0.5, 0.6],
        ee_vel: [0.7, 0.8],
        force: [0.9, 1.0],
        f_n: 1.1,
        penetration: 1.2,
        flags: 5,
        applied_age: 7,
    };
    check(
        &schema::PLANT_STATE,
        m.as_bytes(),
        vec![
            ("tick", i(m.tick)),
            ("stamp_ns", i(m.stamp_ns)),
            ("t", f(&[m.t])),
            ("q", f(&m.q)),
            ("dq", f(&m.dq)),
            ("ee", f(&m.ee)),
            ("ee_vel", f(&m.ee_vel)),
            ("force", f(&m.force)),
            ("f_n", f(&[m.f_n])),
            ("penetration", f(&[m.penetration])),
            ("flags", i(m.flags)),
            ("applied_age", i(m.applied_age)),
        ],
    );
}

#[test]
fn a_joint_command_is_its_bytes_after_the_header() {
    let m = JointCommand {
        tick: 9,
        stamp_ns: 10,
        tau: [-1.5, 2.5],
        state_stamp_ns: 11,
        flags: 12,
        reserved: 0,
    };
    check(
        &schema::JOINT_COMMAND,
        m.as_bytes(),
        vec![
            ("tick", i(m.tick)),
            ("stamp_ns", i(m.stamp_ns)),
            ("tau", f(&m.tau)),
            ("state_stamp_ns", i(m.state_stamp_ns)),
            ("flags", i(m.flags)),
            ("reserved", i(m.reserved)),
        ],
    );
}

#[test]
fn a_telemetry_is_its_bytes_after_the_header() {
    let m = Telemetry {
        tick: 1,
        state_tick: 2,
        t: 3.0,
        x_ref: [4.0, 5.0],
        x_cmd: [6.0, 7.0],
        f_ref: 8.0,
        gains_position: [9.0, 10.0, 11.0],
        gains_force: [12.0, 13.0, 14.0],
        tau: [15.0, 16.0],
        lateness_ns: -17,
        compute_ns: 18,
        cycle_ns: 19,
        state_age_ns: 20,
        misses: 21,
        stale: 22,
        rejected: 23,
        consecutive_misses: 24,
        flags: 25,
        delay_measured: 26,
        delay_used: 27,
    };
    check(
        &schema::TELEMETRY,
        m.as_bytes(),
        vec![
            ("tick", i(m.tick)),
            ("state_tick", i(m.state_tick)),
            ("t", f(&[m.t])),
            ("x_ref", f(&m.x_ref)),
            ("x_cmd", f(&m.x_cmd)),
            ("f_ref", f(&[m.f_ref])),
            ("gains_position", f(&m.gains_position)),
            ("gains_force", f(&m.gains_force)),
            ("tau", f(&m.tau)),
            ("lateness_ns", i(m.lateness_ns)),
            ("compute_ns", i(m.compute_ns)),
            ("cycle_ns", i(m.cycle_ns)),
            ("state_age_ns", i(m.state_age_ns)),
            ("misses", i(m.misses)),
            ("stale", i(m.stale)),
            ("rejected", i(m.rejected)),
            ("consecutive_misses", i(m.consecutive_misses)),
            ("flags", i(m.flags)),
            ("delay_measured", i(m.delay_measured)),
            ("delay_used", i(m.delay_used)),
        ],
    );
}

#[test]
fn the_msg_constants_are_the_contract_flags() {
    use shared::msg::{command_flags as c, state_flags as s, telemetry_flags as t};
    let has = |sch: &Schema, name: &str, v: u32| {
        assert!(
            sch.msg.contains(&format!("uint32 {name}={v}\n")),
            "{} {name}",
            sch.name
        )
    };
    has(&schema::PLANT_STATE, "FORCE_CLIPPED", s::FORCE_CLIPPED);
    has(&schema::PLANT_STATE, "SAFE_MODE", s::SAFE_MODE);
    has(
        &schema::PLANT_STATE,
        "APPLIED_REPORTED",
        s::APPLIED_REPORTED,
    );
    has(&schema::JOINT_COMMAND, "SAFE_STOP", c::SAFE_STOP);
    has(&schema::JOINT_COMMAND, "SATURATED", c::SATURATED);
    has(&schema::JOINT_COMMAND, "SAFE", c::SAFE);
    has(&schema::JOINT_COMMAND, "FINAL", c::FINAL);
    for (n, v) in [
        ("MISS", t::MISS),
        ("STALE", t::STALE),
        ("REJECTED", t::REJECTED),
        ("SAFE_STOP", t::SAFE_STOP),
        ("SATURATED", t::SATURATED),
        ("HOLD", t::HOLD),
        ("SAFE", t::SAFE),
        ("FINAL", t::FINAL),
        ("SKIPPED", t::SKIPPED),
        ("DELAY_DECLARED", t::DELAY_DECLARED),
    ] {
        has(&schema::TELEMETRY, n, v);
    }
}
