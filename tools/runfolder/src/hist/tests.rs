use super::*;

/// `cyclictest -h 120 -l 300 -m -q -i 500 -t 2` on the development machine.
const CYCLICTEST_T2: &str = include_str!("cyclictest-t2.txt");

fn ns_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000_000, 3).unwrap()
}

#[test]
fn cyclictest_output_parses_and_is_written_back_byte_for_byte() {
    let h = CyclicHist::parse(CYCLICTEST_T2).unwrap();
    assert_eq!(h.columns.len(), 2);
    let c = &h.columns[0];
    assert_eq!(c.counts.len(), 120);
    assert_eq!(c.total(), 297);
    assert_eq!(
        (c.min_us, c.avg_us, c.max_us, c.overflows),
        (49, 77, 2187, 3)
    );
    assert_eq!(c.overflow_cycles, Some((vec![0, 60, 102], 0)));
    assert_eq!(h.columns[1].max_us, 6043);
    // Everything from `# Histogram` on, as cyclictest printed it.
    let from = CYCLICTEST_T2.find("# Histogram\n").unwrap();
    assert_eq!(h.to_text(), &CYCLICTEST_T2[from..]);
}

#[test]
fn a_histogram_of_nanoseconds_round_trips_counts_min_and_max() {
    let mut ns = ns_histogram();
    for us in [3u64, 3, 4, 17, 17, 17, 250] {
        ns.record(us * 1000 + 400).unwrap();
    }
    ns.record(30_000_000).unwrap(); // 30 ms: an overflow of 20 000 buckets
    let h = CyclicHist::of_histogram(&ns, LATENESS_HIST_BUCKETS, &["loop"]);
    let c = &h.columns[0];
    assert_eq!(
        (c.counts[3], c.counts[4], c.counts[17], c.counts[250]),
        (2, 1, 3, 1)
    );
    assert_eq!((c.total(), c.overflows), (7, 1));
    // The max as the histogram holds it: its highest equivalent value at 3
    // significant digits (30 ms reads as 30.015 ms), as timing.json's max.
    assert_eq!(c.min_us, 3);
    assert_eq!(c.max_us, ns.highest_equivalent(30_000_000) / 1000);
    assert!((30_000..=30_030).contains(&c.max_us), "{}", c.max_us);
    let text = h.to_text();
    assert!(text.starts_with("# Histogram\n# loop\n000000 000000\n"));
    assert!(!text.contains("cycle number"), "no cycles known: {text}");
    let back = CyclicHist::parse(&text).unwrap();
    assert_eq!(back.columns, h.columns);
    // And back into nanoseconds: every wake-up, the overflow at the max.
    let mut again = ns_histogram();
    back.columns[0].record_into(&mut again, u64::MAX);
    assert_eq!(again.len(), 8);
    assert_eq!(again.value_at_quantile(0.5) / 1000, 17);
}

#[test]
fn sparse_rows_and_other_lines_are_read_and_merges_add_up() {
    let text = "T: 0 ( 1) P:80 I:1000 C: 100 Min: 1 Act: 2 Avg: 2 Max: 1500\n\
                000001 000005\n000002 000090\n001500 000001\n\
                # Min Latencies: 00001\n# Avg Latencies: 00002\n\
                # Max Latencies: 01500\n# Histogram Overflows: 00000\n";
    let a = CyclicHist::parse(text).unwrap();
    let c = &a.columns[0];
    assert_eq!(
        (c.counts.len(), c.total(), c.overflow_cycles.clone()),
        (1501, 96, None)
    );
    let mut m = c.clone();
    let mut b = c.clone();
    b.min_us = 0;
    b.max_us = 3000;
    b.avg_us = 4;
    b.overflows = 4;
    m.merge(&b);
    assert_eq!(
        (m.total(), m.overflows, m.min_us, m.max_us),
        (192, 4, 0, 3000)
    );
    assert_eq!(m.avg_us, (2 * 96 + 4 * 100) / 196);
}

#[test]
fn refuses_text_without_rows_max_or_with_ragged_columns() {
    assert!(matches!(
        CyclicHist::parse("# Max Latencies: 00010\n"),
        Err(HistError::NoRows)
    ));
    assert!(matches!(
        CyclicHist::parse("000001 000002\n"),
        Err(HistError::Missing("Max Latencies"))
    ));
    assert!(matches!(
        CyclicHist::parse("000001 000002\n000002 000001\t000004\n"),
        Err(HistError::Columns { line: 2, .. })
    ));
}

#[test]
fn percentile_points_end_at_the_maximum() {
    let mut h = ns_histogram();
    for v in 1..=10_000u64 {
        h.record(v).unwrap();
    }
    let d = percentile_points(&h);
    assert_eq!(d.first().map(|p| p.0), Some(0.0));
    assert_eq!(d.last().copied(), Some((100.0, h.max() as f64)));
    assert!(d.windows(2).all(|w| w[0].1 <= w[1].1 && w[0].0 <= w[1].0));
    assert!(percentile_points(&ns_histogram()).is_empty());
}
