//! Reads HdrHistogram interval logs (`.hlog`, the format HdrHistogram's own
//! tools read: one base64-encoded, compressed histogram per interval and tag)
//! and turns them into percentile curves for [`super::plot_percentiles`].

use std::path::Path;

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
            .ok_or_else(|| "an interval histogram is not base64".to_string())?;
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

/// (percent, value) points of a histogram, four per decade of 1/(1 − q) up to
/// the last quantile the sample count resolves, then the maximum at 100 %.
pub fn percentile_points(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    let n = h.len();
    if n == 0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    for step in 0..=40u32 {
        let rest = 10f64.powf(-f64::from(step) / 4.0);
        if rest * (n as f64) < 1.0 {
            break;
        }
        let q = 1.0 - rest;
        out.push((100.0 * q, h.value_at_quantile(q) as f64));
    }
    out.push((100.0, h.max() as f64));
    out
}

/// Decodes standard base64 (with or without padding); `None` on a bad character.
pub fn decode_base64(s: &str) -> Option<Vec<u8>> {
    fn val(c: u8) -> Option<u32> {
        Some(u32::from(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        }))
    }
    let bytes: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    let body = match bytes.iter().position(|&c| c == b'=') {
        Some(p) if bytes[p..].iter().all(|&c| c == b'=') => &bytes[..p],
        Some(_) => return None,
        None => &bytes[..],
    };
    let mut out = Vec::with_capacity(body.len() * 3 / 4);
    for chunk in body.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * i);
        }
        let b = acc.to_be_bytes();
        match chunk.len() {
            4 => out.extend_from_slice(&b[1..4]),
            3 => out.extend_from_slice(&b[1..3]),
            2 => out.push(b[1]),
            _ => return None,
        }
    }
    Some(out)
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
        assert!(decode_base64("T!==").is_none());
        assert_eq!(decode_base64("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(decode_base64("aGk=").unwrap(), b"hi");
        assert!(decode_base64("a$==").is_none());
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
    }
}
