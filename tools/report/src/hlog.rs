//! Reads HdrHistogram interval logs (`.hlog`, the format HdrHistogram's own
//! tools read: one base64-encoded, compressed histogram per interval and tag)
//! and turns them into percentile curves for [`super::plot_percentiles`].

use std::path::Path;

use base64::alphabet;
use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};
use base64::Engine;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::Histogram;

/// Sums every interval of `text` whose tag is `tag` (or every untagged one
/// when `tag` is `None`). `Ok(None)` when no interval matches.
pub fn merge_intervals(text: &[u8], tag: Option<&str>) -> Result<Option<Histogram<u64>>, String> {
    let mut total: Option<Histogram<u64>> = None;
    let mut de = Deserializer::new();
    for entry in IntervalLogIterator::new(text) {
        let entry = entry.map_err(|e| format!("not an HdrHistogram interval log: {e:?}"))?;
        let LogEntry::Interval(iv) = entry else {
            continue;
        };
        if iv.tag().map(|t| t.as_str()) != tag {
            continue;
        }
        let bytes = decode_base64(iv.encoded_histogram())
            .map_err(|e| format!("an interval histogram is not base64: {e}"))?;
        let h: Histogram<u64> = de
            .deserialize(&mut bytes.as_slice())
            .map_err(|e| format!("an interval histogram does not decode: {e:?}"))?;
        match &mut total {
            None => {
                let mut t = h;
                t.auto(true);
                total = Some(t);
            }
            Some(t) => t
                .add(&h)
                .map_err(|e| format!("cannot merge intervals: {e:?}"))?,
        }
    }
    Ok(total)
}

/// Reads `path` and merges the intervals tagged `tag` (see [`merge_intervals`]).
pub fn read(path: &Path, tag: Option<&str>) -> Result<Option<Histogram<u64>>, String> {
    let text = std::fs::read(path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
    merge_intervals(&text, tag).map_err(|e| format!("`{}`: {e}", path.display()))
}

/// Quantile steps per halving of the distance to 100 % in [`percentile_points`].
pub const TICKS_PER_HALF_DISTANCE: u32 = 4;

/// (percent, value) points of a histogram: HdrHistogram's own percentile
/// distribution (the rows of a `.hgrm`), [`TICKS_PER_HALF_DISTANCE`] steps per
/// halving of 1 − q, up to the last quantile the sample count resolves, then
/// the maximum at 100 %.
pub fn percentile_points(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    h.iter_quantiles(TICKS_PER_HALF_DISTANCE)
        .map(|v| {
            (
                100.0 * v.quantile_iterated_to(),
                v.value_iterated_to() as f64,
            )
        })
        .collect()
}

/// Standard base64 as interval logs write it, padded or not, any trailing bits.
const BASE64: GeneralPurpose = GeneralPurpose::new(
    &alphabet::STANDARD,
    GeneralPurposeConfig::new()
        .with_decode_padding_mode(DecodePaddingMode::Indifferent)
        .with_decode_allow_trailing_bits(true),
);

/// Decodes standard base64 (with or without padding, whitespace ignored);
/// the error names the bad byte and its offset.
pub fn decode_base64(s: &str) -> Result<Vec<u8>, base64::DecodeError> {
    let compact: String = s.split_ascii_whitespace().collect();
    BASE64.decode(compact)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
    use hdrhistogram::serialization::V2DeflateSerializer;
    use std::time::{Duration, SystemTime};

    #[test]
    fn base64_decodes() {
        assert_eq!(decode_base64("TWFu").unwrap(), b"Man");
        assert_eq!(decode_base64("TWE=").unwrap(), b"Ma");
        assert_eq!(decode_base64("TQ==").unwrap(), b"M");
        let e = decode_base64("T!==").expect_err("bad byte");
        assert_eq!(e.to_string(), "Invalid symbol 33, offset 1.");
        assert_eq!(decode_base64("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(decode_base64("aGk=").unwrap(), b"hi");
        assert!(decode_base64("a$==").is_err());
        assert_eq!(decode_base64("aGVs\nbG8").unwrap(), b"hello");
    }

    #[test]
    fn intervals_of_one_tag_are_summed() {
        let mut buf = Vec::new();
        let mut ser = V2DeflateSerializer::new();
        {
            let mut log = IntervalLogWriterBuilder::new()
                .with_start_time(SystemTime::UNIX_EPOCH)
                .begin_log_with(&mut buf, &mut ser)
                .unwrap();
            for (i, tag) in ["lateness", "compute", "lateness"].iter().enumerate() {
                let mut h = Histogram::<u64>::new(3).unwrap();
                for v in 1..=1000u64 {
                    h.record(v * (i as u64 + 1)).unwrap();
                }
                log.write_histogram(
                    &h,
                    Duration::from_secs(i as u64),
                    Duration::from_secs(1),
                    Tag::new(tag),
                )
                .unwrap();
            }
        }
        let h = merge_intervals(&buf, Some("lateness")).unwrap().unwrap();
        assert_eq!(h.len(), 2000);
        assert!(h.max() >= 2990 && h.max() <= 3010, "{}", h.max());
        assert!(merge_intervals(&buf, Some("nothing")).unwrap().is_none());
        let pts = percentile_points(&h);
        assert_eq!(pts.first().map(|p| p.0), Some(0.0));
        assert_eq!(pts.last().map(|p| p.0), Some(100.0));
        assert!(pts.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 <= w[1].1));
        assert_eq!(pts.last().map(|p| p.1), Some(h.max() as f64));
        // 2000 samples resolve 1 − q down to 1/2048 (q = 99.95 %): 11 halvings.
        assert_eq!(pts.len(), 46, "{pts:?}");
        assert!(percentile_points(&Histogram::new(3).unwrap()).is_empty());
    }
}
