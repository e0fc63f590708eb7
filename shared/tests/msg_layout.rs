//! The byte layout of every message, as documented in `docs/CONTRACT.md`.
//!
//! A peer in another language builds its structures from that page; this test
//! keeps the page and the types from drifting apart. If it fails, fix the page
//! (and raise `CONTRACT_VERSION` if the layout changed on purpose).

use std::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use shared::msg::{JointCommand, PlantState, Telemetry, CONTRACT_VERSION};

/// Reads the `| field | ... | offset |` table of one message from CONTRACT.md.
fn documented(message: &str) -> Vec<(String, usize, usize)> {
    let page = include_str!("../../docs/CONTRACT.md");
    let start = page
        .find(&format!("### `{message}`"))
        .unwrap_or_else(|| panic!("docs/CONTRACT.md has no section ### `{message}`"));
    let mut rows = Vec::new();
    for line in page[start..].lines().skip(1) {
        if line.starts_with("### ") || line.starts_with("## ") {
            break;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // | field | type | unit | meaning | offset | size |
        if cells.len() >= 7 && cells[1].starts_with('`') {
            let (Ok(off), Ok(size)) = (cells[5].parse(), cells[6].parse()) else {
                continue;
            };
            rows.push((cells[1].trim_matches('`').to_string(), off, size));
        }
    }
    rows
}

macro_rules! check_fields {
    ($ty:ty, $doc:expr, [$($field:ident: $fty:ty),* $(,)?]) => {{
        let doc = $doc;
        let real: Vec<(String, usize, usize)> = vec![
            $((stringify!($field).to_string(), offset_of!($ty, $field), size_of::<$fty>())),*
        ];
        assert_eq!(doc, real, "docs/CONTRACT.md table for {} (left) differs from the type (right)", stringify!($ty));
        // no hidden padding: fields tile the struct
        let sum: usize = real.iter().map(|r| r.2).sum();
        assert_eq!(sum, size_of::<$ty>(), "{} has padding", stringify!($ty));
    }};
}

#[test]
fn plant_state_layout() {
    assert_eq!(size_of::<PlantState>(), 128);
    assert_eq!(align_of::<PlantState>(), 8);
    check_fields!(PlantState, documented("PlantState"), [
        tick: u64, stamp_ns: u64, t: f64, q: [f64; 2], dq: [f64; 2], ee: [f64; 2],
        ee_vel: [f64; 2], force: [f64; 2], f_n: f64, penetration: f64, flags: u32, applied_age: u32,
    ]);
}

#[test]
fn joint_command_layout() {
    assert_eq!(size_of::<JointCommand>(), 48);
    assert_eq!(align_of::<JointCommand>(), 8);
    check_fields!(JointCommand, documented("JointCommand"), [
        tick: u64, stamp_ns: u64, tau: [f64; 2], state_stamp_ns: u64, flags: u32, reserved: u32,
    ]);
}

#[test]
fn telemetry_layout() {
    assert_eq!(size_of::<Telemetry>(), 200);
    assert_eq!(align_of::<Telemetry>(), 8);
    check_fields!(Telemetry, documented("Telemetry"), [
        tick: u64, state_tick: u64, t: f64, x_ref: [f64; 2], x_cmd: [f64; 2], f_ref: f64,
        gains_position: [f64; 3], gains_force: [f64; 3], tau: [f64; 2], lateness_ns: i64,
        compute_ns: u64, cycle_ns: u64, state_age_ns: u64, misses: u64, stale: u64,
        rejected: u64, consecutive_misses: u32, flags: u32, delay_measured: u32, delay_used: u32,
    ]);
}

#[test]
fn type_names_carry_the_contract_version() {
    // SAFETY: reading the derived type name has no precondition.
    let names = unsafe {
        [
            <PlantState as ZeroCopySend>::type_name(),
            <JointCommand as ZeroCopySend>::type_name(),
            <Telemetry as ZeroCopySend>::type_name(),
        ]
    };
    let v = CONTRACT_VERSION;
    assert_eq!(
        names,
        [
            format!("fnnpid.PlantState.v{v}").as_str(),
            format!("fnnpid.JointCommand.v{v}").as_str(),
            format!("fnnpid.Telemetry.v{v}").as_str(),
        ]
    );
    let page = include_str!("../../docs/CONTRACT.md");
    for n in names {
        assert!(page.contains(n), "docs/CONTRACT.md does not name `{n}`");
    }
}

#[test]
fn the_flags_of_contract_2_are_where_the_page_says() {
    use shared::msg::{state_flags, telemetry_flags};
    assert_eq!(state_flags::APPLIED_REPORTED, 1 << 2);
    assert_eq!(telemetry_flags::DELAY_DECLARED, 1 << 9);
    let page = include_str!("../../docs/CONTRACT.md");
    for bit in ["bit 2 APPLIED_REPORTED", "9 DELAY_DECLARED"] {
        assert!(page.contains(bit), "docs/CONTRACT.md does not name `{bit}`");
    }
    // A state reports the command applied only with its flag.
    let s = PlantState {
        tick: 9,
        applied_age: 3,
        ..PlantState::default()
    };
    assert_eq!(s.applied(), None);
    let s = PlantState {
        flags: state_flags::APPLIED_REPORTED,
        ..s
    };
    assert_eq!(s.applied(), Some(3));
}
