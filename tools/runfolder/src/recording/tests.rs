use std::collections::BTreeMap;
use std::io::BufWriter;

use mcap::records::{MessageHeader, Metadata};
use shared::msg::{PlantState, Telemetry};

use super::*;
use crate::join;

pub(super) fn state(tick: u64) -> PlantState {
    PlantState {
        dq: [1.0 / 3.0, 0.0],
        f_n: 2.5,
        ..join::tests::state(tick)
    }
}

pub(super) fn tel(tick: u64, state_tick: u64) -> Telemetry {
    Telemetry {
        tick,
        state_tick,
        t: tick as f64 * 1e-3,
        tau: [0.5, -0.25 * tick as f64],
        flags: u32::from(tick != state_tick),
        ..Default::default()
    }
}

fn cdr(bytes: &[u8]) -> Vec<u8> {
    let mut v = CDR_HEADER.to_vec();
    v.extend_from_slice(bytes);
    v
}

/// An MCAP as the logger writes one: states 0..n but 3 (lost), telemetry
/// 0..n (tick 5 stale on state 4), the run metadata and two attachments.
pub(super) fn write_mcap(path: &Path, n: u64) -> Vec<Telemetry> {
    let file = BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Lz4))
        .chunk_size(Some(4096))
        .create(file)
        .unwrap();
    let mut ids = Vec::new();
    for (topic, schema) in [
        (topics::STATE, ros2msg::PLANT_STATE),
        (topics::TELEMETRY, ros2msg::TELEMETRY),
    ] {
        let sid = w
            .add_schema(schema.name, "ros2msg", schema.schema.as_bytes())
            .unwrap();
        ids.push(w.add_channel(sid, topic, "cdr", &BTreeMap::new()).unwrap());
    }
    w.write_metadata(&Metadata {
        name: "fnnpid.run".into(),
        metadata: BTreeMap::from([("mode".into(), "realtime".into())]),
    })
    .unwrap();
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "scenario.toml".into(),
        media_type: "application/toml".into(),
        data: b"name = \"x\"\n".as_slice().into(),
    })
    .unwrap();
    let mut sent = Vec::new();
    for k in 0..n {
        let put = |w: &mut mcap::Writer<_>, c: usize, seq: u64, data: &[u8]| {
            let h = MessageHeader {
                channel_id: ids[c],
                sequence: seq as u32,
                log_time: k,
                publish_time: k,
            };
            w.write_to_known_channel(&h, data).unwrap();
        };
        if k != 3 {
            put(&mut w, 0, k, &cdr(bytemuck::bytes_of(&state(k))));
        }
        let t = tel(k, if k == 5 { 4 } else { k });
        put(&mut w, 1, k, &cdr(bytemuck::bytes_of(&t)));
        sent.push(t);
    }
    w.attach(&mcap::Attachment {
        log_time: n,
        create_time: n,
        name: "log.json".into(),
        media_type: "application/json".into(),
        data: b"{}".as_slice().into(),
    })
    .unwrap();
    w.finish().unwrap();
    sent
}

/// What the logger writes into `ticks.csv` for the same samples.
fn joined(sent: &[Telemetry]) -> Vec<TickRecord> {
    sent.iter()
        .map(|t| {
            let s = (t.state_tick != 3).then(|| state(t.state_tick));
            join::row(t, s.as_ref())
        })
        .collect()
}

/// Same values, NaN equal to NaN.
fn same(a: &[TickRecord], b: &[TickRecord]) -> bool {
    let csv = |rows: &[TickRecord]| {
        let mut s = String::new();
        rows.iter().for_each(|r| r.write_csv(&mut s));
        s
    };
    csv(a) == csv(b)
}

#[test]
fn a_recording_reads_back_as_the_rows_the_logger_joined() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(MCAP_FILE);
    let sent = write_mcap(&path, 40);
    let r = read_recording(&path).unwrap();
    assert_eq!(r.ticks(), (0..40).collect::<Vec<_>>());
    assert_eq!(r.counts[topics::STATE], 39);
    assert_eq!(r.counts[topics::TELEMETRY], 40);
    assert!(same(&r.rows, &joined(&sent)));
    assert_eq!(r.rows_incomplete, 1, "state 3 was lost");
    assert!(r.rows[3].q[0].is_nan());
    assert_eq!(r.rows[5].q, state(4).q, "tick 5 used state 4");
    assert_eq!(r.telemetry[5].state_tick, 4);
    assert_eq!(r.telemetry[5].flags, 1);
    assert_eq!(r.metadata["fnnpid.run"]["mode"], "realtime");
    assert_eq!(r.attachment_names(), ["scenario.toml", "log.json"]);
    assert_eq!(r.attachment("log.json").unwrap().data, b"{}");
}

#[test]
fn an_attachment_added_keeps_every_record_and_replaces_its_namesake() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(MCAP_FILE);
    write_mcap(&path, 300);
    let before = read_recording(&path).unwrap();
    add_attachment(&path, "summary.json", "application/json", b"{\"a\":1}").unwrap();
    let after = read_recording(&path).unwrap();
    assert_eq!(after.counts, before.counts);
    assert_eq!(after.metadata, before.metadata);
    assert_eq!(after.telemetry, before.telemetry);
    assert!(same(&after.rows, &before.rows));
    assert_eq!(
        after.attachment_names(),
        ["scenario.toml", "log.json", "summary.json"]
    );
    add_attachment(&path, "summary.json", "application/json", b"{\"a\":2}").unwrap();
    let again = read_recording(&path).unwrap();
    assert_eq!(again.attachments.len(), 3, "replaced, not added twice");
    assert_eq!(again.attachment("summary.json").unwrap().data, b"{\"a\":2}");
    assert!(!dir.path().join("run.mcap.tmp").exists());
    // Still a file the crate's indexed reader opens.
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.stats.unwrap().message_count, 599);
}

#[test]
fn a_truncated_or_corrupt_recording_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(MCAP_FILE);
    assert!(matches!(read_recording(&path), Err(ReadError::Io { .. })));
    write_mcap(&path, 300);
    let bytes = std::fs::read(&path).unwrap();
    for cut in [bytes.len() - 1, bytes.len() / 2, 12, 3] {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let e = read_recording(&path)
            .map(|r| r.rows.len())
            .expect_err(&format!("cut at {cut} of {}", bytes.len()));
        assert!(matches!(e, ReadError::Mcap { .. }), "cut at {cut}: {e}");
        assert!(e.to_string().contains("run.mcap"), "{e}");
        assert!(e.is_input());
        let e = add_attachment(&path, "x", "text/plain", b"").unwrap_err();
        assert!(matches!(e, ReadError::Mcap { .. }), "cut at {cut}: {e}");
        assert_eq!(
            std::fs::read(&path).unwrap(),
            &bytes[..cut],
            "left as it was"
        );
    }
    std::fs::write(&path, b"not an mcap").unwrap();
    assert!(matches!(read_recording(&path), Err(ReadError::Mcap { .. })));
}

#[test]
fn a_message_that_is_not_its_sample_says_which() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(MCAP_FILE);
    let file = BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let ch = w
        .add_channel(0, topics::TELEMETRY, "cdr", &BTreeMap::new())
        .unwrap();
    let h = MessageHeader {
        channel_id: ch,
        sequence: 7,
        log_time: 0,
        publish_time: 0,
    };
    w.write_to_known_channel(&h, &cdr(&[0; 12])).unwrap();
    w.finish().unwrap();
    drop(w);
    let e = read_recording(&path).unwrap_err().to_string();
    assert!(
        e.contains("run.mcap") && e.contains("message 7") && e.contains("/fnnpid/telemetry"),
        "{e}"
    );
}

#[test]
fn a_run_is_read_from_ticks_csv_when_there_else_from_run_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let e = read_run(dir.path(), Source::Auto).unwrap_err();
    assert!(matches!(e, ReadError::NoTicks { .. }), "{e}");
    let sent = write_mcap(&dir.path().join(MCAP_FILE), 20);
    let m = read_run(dir.path(), Source::Auto).unwrap();
    assert!(m.file.ends_with(MCAP_FILE));
    assert!(same(&m.rows, &joined(&sent)));
    assert_eq!(m.telemetry.as_ref().map(Vec::len), Some(20));
    assert_eq!(m.attachments.len(), 2);
    let mut w = crate::RunFolder::create(dir.path())
        .unwrap()
        .ticks_writer()
        .unwrap();
    for r in &m.rows {
        w.push(r).unwrap();
    }
    w.finish().unwrap();
    let c = read_run(dir.path(), Source::Auto).unwrap();
    assert!(c.file.ends_with(TICKS_FILE));
    assert!(same(&c.rows, &m.rows));
    assert!(c.telemetry.is_none(), "no telemetry.csv");
    assert!(read_run(dir.path(), Source::Mcap)
        .unwrap()
        .file
        .ends_with(MCAP_FILE));
    std::fs::remove_file(dir.path().join(MCAP_FILE)).unwrap();
    assert!(read_run(dir.path(), Source::Csv).is_ok());
    let e = read_run(dir.path(), Source::Mcap).unwrap_err().to_string();
    assert!(e.contains("run.mcap"), "{e}");
    assert_eq!("mcap".parse::<Source>(), Ok(Source::Mcap));
    assert!("json".parse::<Source>().is_err());
}
