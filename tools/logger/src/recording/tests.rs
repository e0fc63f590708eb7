use super::*;
use crate::{EndReason, Logger};
use ros2msg::topics;

fn state(tick: u64) -> PlantState {
    PlantState {
        tick,
        stamp_ns: 1_000_000_000 + tick * 1_000_000,
        q: [tick as f64, 0.5],
        dq: [0.1, -0.1],
        force: [1.5, -2.5],
        ..Default::default()
    }
}

fn cmd(tick: u64) -> JointCommand {
    JointCommand {
        tick,
        stamp_ns: 1_000_000_000 + tick * 1_000_000 + 300_000,
        tau: [1.0, 2.0],
        ..Default::default()
    }
}

fn tel(tick: u64) -> Telemetry {
    Telemetry {
        tick,
        state_tick: tick,
        ..Default::default()
    }
}

fn info() -> RecordingInfo {
    let mut i = RecordingInfo::new();
    i.metadata.insert("scenario".into(), "test".into());
    i.attachments.push((
        "scenario.toml".into(),
        "application/toml".into(),
        b"name = \"test\"\n".to_vec(),
    ));
    i
}

/// A logger recording a run of `ticks`, fed the ticks of `seen`.
fn run(dir: &Path, ticks: u64, seen: impl IntoIterator<Item = u64>) -> runfolder::LogFile {
    let mut log = Logger::create(dir, ticks).unwrap();
    log.record(&info()).unwrap();
    for k in seen {
        log.on_state(&state(k)).unwrap();
        log.on_command(&cmd(k)).unwrap();
        log.on_telemetry(&tel(k)).unwrap();
    }
    // Beyond the last tick and out of order: counted apart, not recorded.
    log.on_telemetry(&tel(ticks + 3)).unwrap();
    log.on_telemetry(&tel(0)).unwrap();
    log.finish(EndReason::LastTick).unwrap()
}

fn count(r: &Read, topic: &str) -> u64 {
    r.counts.get(topic).copied().unwrap_or(0)
}

#[test]
fn the_recording_holds_exactly_the_ticks_logged_and_the_accounting() {
    let dir = tempfile::tempdir().unwrap();
    let seen: Vec<u64> = (0..10).chain(15..20).collect();
    let log = run(dir.path(), 30, seen.clone());
    let r = read_recording(&dir.path().join(MCAP_FILE)).unwrap();
    assert_eq!(r.ticks(), seen, "one telemetry message per tick logged");
    assert_eq!(log.ticks_logged, r.telemetry.len() as u64);
    for (topic, _) in CHANNELS {
        assert_eq!(count(&r, topic), seen.len() as u64, "{topic}");
    }
    let acc = &r.metadata[ACCOUNTING_METADATA];
    let n = |k: &str| acc[k].parse::<u64>().unwrap();
    assert_eq!(n("ticks"), 30);
    assert_eq!(n("ticks_logged") + n("ticks_lost"), n("ticks"));
    assert_eq!((n("ticks_logged"), n("ticks_lost")), (15, 15));
    assert_eq!(n("gaps"), 2);
    assert_eq!(n("out_of_order"), 1);
    assert_eq!(n("beyond_last_tick"), 1);
    assert_eq!(acc["end"], "last-tick");
    let run_md = &r.metadata[RUN_METADATA];
    assert_eq!(
        run_md["contract_version"],
        shared::msg::CONTRACT_VERSION.to_string()
    );
    assert!(!run_md["git_revision"].is_empty());
    assert_eq!(run_md["scenario"], "test");
    assert_eq!(r.attachment_names(), ["scenario.toml", "log.json"]);
    let bag = &r.metadata["rosbag2"]["serialized_metadata"];
    assert!(
        bag.starts_with("version: 8\nstorage_identifier: mcap\n"),
        "{bag}"
    );
    assert_eq!(read_ticks(&dir.path().join(MCAP_FILE)).unwrap(), seen);
}

#[test]
fn messages_are_the_cdr_header_then_the_samples_bytes_at_their_stamps() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path(), 4, 0..4);
    let bytes = std::fs::read(dir.path().join(MCAP_FILE)).unwrap();
    let mut seen = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let k = u64::from(m.sequence);
        assert_eq!(&m.data[..4], &ros2msg::cdr::HEADER);
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(m.channel.message_encoding, "cdr");
        assert!(m.channel.metadata["topic_type_hash"].starts_with("RIHS01_"));
        let (body, time) = match m.channel.topic.as_str() {
            topics::STATE => (bytemuck::bytes_of(&state(k)).to_vec(), state(k).stamp_ns),
            topics::COMMAND => (bytemuck::bytes_of(&cmd(k)).to_vec(), cmd(k).stamp_ns),
            // No stamp of its own: the command's of its tick.
            topics::TELEMETRY => (bytemuck::bytes_of(&tel(k)).to_vec(), cmd(k).stamp_ns),
            _ => {
                assert_eq!(m.log_time, state(k).stamp_ns, "{}", m.channel.topic);
                seen += 1;
                continue;
            }
        };
        assert_eq!(&m.data[4..], &body[..], "{} {k}", m.channel.topic);
        assert_eq!(m.log_time, time, "{} {k}", m.channel.topic);
        seen += 1;
    }
    assert_eq!(seen, 4 * 5);
}

#[test]
fn joint_state_and_wrench_carry_the_states_values() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path(), 1, [0]);
    let bytes = std::fs::read(dir.path().join(MCAP_FILE)).unwrap();
    let mut want = Vec::new();
    let s = state(0);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            topics::JOINT_STATES => {
                ros2msg::encode_joint_state(
                    &ros2msg::JointStateRef {
                        stamp: Time::from_ns(s.stamp_ns),
                        frame_id: "",
                        name: &JOINT_NAMES,
                        position: &s.q,
                        velocity: &s.dq,
                        effort: &[],
                    },
                    &mut want,
                );
                assert_eq!(&m.data[..], &want[..]);
            }
            topics::CONTACT_WRENCH => {
                let f = |at: usize| f64::from_le_bytes(m.data[at..at + 8].try_into().unwrap());
                // Header: stamp (8), "world\0" with its length (4 + 6), then
                // padding to 8 after the encapsulation: force x at 4 + 24.
                assert_eq!((f(28), f(36), f(44)), (1.5, -2.5, 0.0));
            }
            _ => {}
        }
    }
}

#[test]
fn metadata_yaml_lists_every_topic_with_its_count() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path(), 5, 0..5);
    let y = std::fs::read_to_string(dir.path().join(METADATA_FILE)).unwrap();
    assert!(y.starts_with("rosbag2_bagfile_information:\n  version: 8\n"));
    assert!(y.contains("  storage_identifier: mcap\n"));
    assert!(y.contains("  message_count: 25\n"), "{y}");
    assert!(y.contains("nanoseconds_since_epoch: 1000000000\n"), "{y}");
    assert!(y.contains("nanoseconds: 4300000\n"), "{y}");
    for (topic, schema) in CHANNELS {
        assert!(y.contains(&format!("name: \"{topic}\"")), "{topic}");
        assert!(y.contains(&format!("type: \"{}\"", schema.name)));
    }
    assert_eq!(y.matches("message_count: 5\n").count(), 5);
    assert_eq!(y.matches("serialization_format: cdr").count(), 5);
    assert!(y.contains("\"ticks_logged\": \"5\""), "{y}");
}

#[test]
fn without_record_no_mcap_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Logger::create(dir.path(), 2).unwrap();
    log.on_telemetry(&tel(0)).unwrap();
    log.finish(EndReason::LastTick).unwrap();
    assert!(!dir.path().join(MCAP_FILE).exists());
    assert!(!dir.path().join(METADATA_FILE).exists());
}

#[test]
fn a_recording_that_cannot_be_read_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(MCAP_FILE);
    assert!(matches!(read_ticks(&path), Err(ReadError::Io { .. })));
    std::fs::write(&path, b"not an mcap").unwrap();
    assert!(matches!(read_ticks(&path), Err(ReadError::Mcap { .. })));
}

/// The rows and telemetry read from `run.mcap` are `ticks.csv`'s and
/// `telemetry.csv`'s, also for a messy stream: telemetry before its state,
/// states lost, late or overwritten in the ring, stale ticks, samples out of
/// order or beyond the last tick, a run longer than the join's ring.
#[test]
fn the_rows_read_from_the_mcap_are_ticks_csv_bit_for_bit() {
    assert_eq!(crate::RING, runfolder::join::RING, "one join rule");
    let dir = tempfile::tempdir().unwrap();
    let ticks = 3 * crate::RING as u64;
    let mut log = Logger::create(dir.path(), ticks).unwrap();
    log.record(&info()).unwrap();
    let stale = |k: u64| if k % 97 == 5 { k - 1 } else { k };
    for k in 0..ticks {
        let t = Telemetry {
            state_tick: stale(k),
            tau: [k as f64 * 0.25, -1.0 / (k + 1) as f64],
            delay_measured: (k % 3) as u32,
            ..tel(k)
        };
        if k % 7 == 0 {
            // Telemetry before its state.
            log.on_telemetry(&t).unwrap();
            log.on_state(&state(k)).unwrap();
        } else {
            if k % 11 != 3 && k % 13 != 4 {
                log.on_state(&state(k)).unwrap();
            }
            if k % 13 == 4 && k > 1 {
                // A state arriving after the next one: its row was written NaN.
                log.on_state(&state(k - 1)).unwrap();
            }
            if k % 29 != 1 {
                log.on_telemetry(&t).unwrap();
            }
        }
        log.on_command(&cmd(k)).unwrap();
        if k == 2 * crate::RING as u64 {
            // A state far behind: overwrites a slot of the ring.
            log.on_state(&state(k - crate::RING as u64 + 9)).unwrap();
            log.on_telemetry(&tel(k - 1)).unwrap();
        }
    }
    log.on_telemetry(&tel(ticks + 1)).unwrap();
    let summary = log.finish(EndReason::LastTick).unwrap();
    let csv_rows = runfolder::read_ticks(&dir.path().join(runfolder::TICKS_FILE)).unwrap();
    let r = read_recording(&dir.path().join(MCAP_FILE)).unwrap();
    let text = |rows: &[runfolder::record::TickRecord]| {
        let mut s = String::new();
        rows.iter().for_each(|x| x.write_csv(&mut s));
        s
    };
    assert_eq!(r.rows.len(), csv_rows.len());
    assert!(text(&r.rows) == text(&csv_rows), "rows differ");
    assert_eq!(r.rows_incomplete, summary.rows_incomplete);
    assert!(summary.rows_incomplete > 0, "the stream lost states");
    let tel_csv =
        runfolder::telemetry::read_telemetry(&dir.path().join(runfolder::TELEMETRY_FILE)).unwrap();
    assert_eq!(r.telemetry, tel_csv);
}
