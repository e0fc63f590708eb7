//! [`recover`] and [`salvage`]: a recording cut at many points, mid-chunk
//! among them, gives back a prefix of what was written, with its counts.

use super::tests::write_mcap;
use super::*;
use crate::ROSBAG_METADATA_FILE;

const N: u64 = 600;

/// A complete recording of `N` ticks at `dir/run.mcap`; its bytes.
fn complete(dir: &Path) -> Vec<u8> {
    let path = dir.join(MCAP_FILE);
    write_mcap(&path, N);
    std::fs::read(&path).unwrap()
}

#[test]
fn a_complete_recording_is_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = complete(dir.path());
    let path = dir.path().join(MCAP_FILE);
    assert_eq!(recover(&path).unwrap(), Recovered::Complete);
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    // No bag record in it: nothing to write metadata.yaml from.
    assert_eq!(salvage(dir.path()).unwrap(), Salvaged::Complete(false));
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    let empty = tempfile::tempdir().unwrap();
    assert_eq!(salvage(empty.path()).unwrap(), Salvaged::NoRecording);
}

#[test]
fn a_cut_recording_gives_back_a_prefix_with_its_counts() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = complete(dir.path());
    let whole = read_recording(&dir.path().join(MCAP_FILE)).unwrap();
    let mut last_kept = 0;
    // Cuts from early on to just before the summary, most of them mid-chunk.
    let cuts: Vec<usize> = (1..=12).map(|k| bytes.len() * k / 14).collect();
    for cut in cuts {
        let run = tempfile::tempdir().unwrap();
        let path = run.path().join(MCAP_FILE);
        std::fs::write(&path, &bytes[..cut]).unwrap();
        assert!(read_recording(&path).is_err(), "cut at {cut} still reads");
        let s = match salvage(run.path()) {
            Ok(Salvaged::Recovered(s)) => s,
            Err(ReadError::Unrecoverable { path: p, why }) => {
                assert_eq!(p, path);
                assert!(
                    cut < bytes.len() / 3,
                    "cut at {cut} of {}: {why}",
                    bytes.len()
                );
                continue;
            }
            other => panic!("cut at {cut}: {other:?}"),
        };
        let r = read_recording(&path).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        // A prefix: ticks 0.. in order, rows as the whole file's.
        let ticks = r.ticks();
        assert!(!ticks.is_empty(), "cut at {cut}");
        assert_eq!(ticks, (0..ticks.len() as u64).collect::<Vec<_>>());
        assert_eq!(r.telemetry[..], whole.telemetry[..ticks.len()]);
        assert!(ticks.len() as u64 >= last_kept, "a later cut keeps less");
        last_kept = ticks.len() as u64;
        assert!(last_kept < N, "cut at {cut} kept everything");
        // Counts: the salvage's, the file's, the bag's.
        assert_eq!(s.counts, r.counts);
        assert_eq!(s.messages, r.counts.values().sum::<u64>());
        assert_eq!(s.bag.message_count(), s.messages);
        assert_eq!(s.file_bytes, cut as u64);
        let rec = &r.metadata[RECOVERED_METADATA];
        assert_eq!(rec["messages_kept"], s.messages.to_string());
        assert!(rec["tail"].starts_with("lost"));
        assert_eq!(r.metadata["fnnpid.run"]["mode"], "realtime");
        assert!(r.metadata.contains_key(rosbag::RECORD));
        assert_eq!(r.attachment_names(), ["scenario.toml"]);
        let yaml = std::fs::read_to_string(run.path().join(ROSBAG_METADATA_FILE)).unwrap();
        assert!(
            yaml.contains(&format!("  message_count: {}\n", s.messages)),
            "{yaml}"
        );
        assert!(yaml.contains("\"recovered\": \"true\""), "{yaml}");
        // Recovered once: complete now, its metadata.yaml kept.
        let again = std::fs::read(&path).unwrap();
        assert_eq!(salvage(run.path()).unwrap(), Salvaged::Complete(false));
        assert_eq!(std::fs::read(&path).unwrap(), again);
        std::fs::remove_file(run.path().join(ROSBAG_METADATA_FILE)).unwrap();
        assert_eq!(salvage(run.path()).unwrap(), Salvaged::Complete(true));
        let rewritten = std::fs::read_to_string(run.path().join(ROSBAG_METADATA_FILE)).unwrap();
        assert_eq!(rewritten, yaml, "metadata.yaml from the bag record");
    }
    assert!(last_kept > 0, "no cut was recovered");
}

#[test]
fn a_recording_with_nothing_to_recover_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = complete(dir.path());
    let path = dir.path().join(MCAP_FILE);
    for cut in [0, 5, 40] {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let e = recover(&path).unwrap_err();
        assert!(matches!(e, ReadError::Unrecoverable { .. }), "{cut}: {e}");
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
        assert_eq!(
            std::fs::read(&path).unwrap(),
            &bytes[..cut],
            "left as it was"
        );
    }
    std::fs::write(&path, b"not an mcap at all").unwrap();
    assert!(matches!(
        recover(&path),
        Err(ReadError::Unrecoverable { .. })
    ));
}
