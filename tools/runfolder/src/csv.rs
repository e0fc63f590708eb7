//! The one reader of the run folder's CSV files (`ticks.csv`,
//! `telemetry.csv`): a header row, then one row a line. Columns are found by
//! name, so a file with extra columns still reads; a missing column, a row
//! whose field count is not the header's, or a value its parser refuses is an
//! error naming the file and the line.
//!
//! And the writers of their cells: [`push_f64`] (shortest round-trip digits,
//! by `ryu`) and [`push_int`] (`itoa`). The logger formats every row of a run
//! as fast as the loop produces it, on the same two CPUs: with `format!` half
//! of its time went to `core::fmt`'s float formatting.

use std::path::Path;

use crate::RunFolderError;

/// Reads `path` and parses each non-empty row with `parse`, which gets the
/// row's cells of `columns`, in that order, and says what is wrong with them.
///
/// The file is read in one call and its rows are split in place, with no
/// allocation per row: `fnnpid run` reads `ticks.csv` back for its summary
/// after every run (35 MB for 100 000 ticks; `cargo run --release -p
/// runfolder --example read_ticks -- RUN` times it). Parsing the file in
/// two pieces on two threads measured no faster on the 2-CPU VM.
pub fn read_rows<T>(
    path: &Path,
    columns: &[&str],
    mut parse: impl FnMut(&[&str]) -> Result<T, String>,
) -> Result<Vec<T>, RunFolderError> {
    let csv_err = |line: usize, message: String| RunFolderError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|source| RunFolderError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    if text.is_empty() {
        return Err(csv_err(1, "empty file (a header row is expected)".into()));
    }
    let mut lines = text.split('\n');
    let header = lines.next().unwrap_or_default();
    let names: Vec<&str> = header.trim_end().split(',').collect();
    let index = columns
        .iter()
        .map(|want| {
            names
                .iter()
                .position(|n| n == want)
                .ok_or_else(|| csv_err(1, format!("missing column `{want}`")))
        })
        .collect::<Result<Vec<usize>, _>>()?;
    let mut out = Vec::new();
    let mut cells: Vec<&str> = Vec::with_capacity(names.len());
    let mut picked: Vec<&str> = Vec::with_capacity(index.len());
    for (i, line) in lines.enumerate() {
        let lineno = i + 2;
        let line = line.trim_end();
        if line.is_empty() {
            continue;
        }
        cells.clear();
        cells.extend(line.split(','));
        if cells.len() != names.len() {
            return Err(csv_err(
                lineno,
                format!("{} fields, the header has {}", cells.len(), names.len()),
            ));
        }
        picked.clear();
        picked.extend(index.iter().map(|&c| cells[c]));
        out.push(parse(&picked).map_err(|m| csv_err(lineno, m))?);
    }
    Ok(out)
}

/// The column names of `path`'s header row (its first line only).
pub fn header(path: &Path) -> Result<Vec<String>, RunFolderError> {
    use std::io::BufRead;
    let read_err = |source| RunFolderError::Read {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let mut line = String::new();
    std::io::BufReader::new(file)
        .read_line(&mut line)
        .map_err(read_err)?;
    Ok(line.trim_end().split(',').map(str::to_string).collect())
}

/// Appends `v` with the fewest digits that parse back to the same bits
/// (`ryu`; `NaN`, `inf`, `-inf` for the non-finite). Allocation-free beyond
/// `out`'s own growth.
pub fn push_f64(out: &mut String, v: f64) {
    out.push_str(ryu::Buffer::new().format(v));
}

/// Appends the decimal digits of `v`.
pub fn push_int(out: &mut String, v: impl itoa::Integer) {
    out.push_str(itoa::Buffer::new().format(v));
}

/// Parses `cell` of column `name` as a `T`, or says which column holds what.
pub fn cell<T: std::str::FromStr>(name: &str, cell: &str, what: &str) -> Result<T, String> {
    cell.parse()
        .map_err(|_| format!("`{name}` is not {what}: `{cell}`"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every f64 written by [`push_f64`] parses back to its own bits: the
    /// edge values and 200 000 bit patterns (a fixed xorshift sequence, so
    /// subnormals, huge and tiny exponents all occur).
    #[test]
    fn floats_round_trip_bit_for_bit() {
        let edges = [
            0.0,
            -0.0,
            1.0,
            1e-5,
            9.99e-5,
            1e16,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
        ];
        let mut x = 0x9e37_79b9_7f4a_7c15_u64;
        let patterns = (0..200_000).map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            f64::from_bits(x)
        });
        let mut out = String::new();
        for v in edges.into_iter().chain(patterns) {
            out.clear();
            push_f64(&mut out, v);
            let back: f64 = out.parse().unwrap_or_else(|e| panic!("`{out}`: {e}"));
            if v.is_nan() {
                assert!(back.is_nan(), "`{out}`");
            } else {
                assert_eq!(back.to_bits(), v.to_bits(), "`{out}`");
            }
        }
        for (v, text) in [
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (-f64::INFINITY, "-inf"),
        ] {
            out.clear();
            push_f64(&mut out, v);
            assert_eq!(out, text);
        }
    }

    #[test]
    fn integers_are_their_decimal_digits() {
        let mut out = String::new();
        push_int(&mut out, u64::MAX);
        out.push(',');
        push_int(&mut out, i64::MIN);
        assert_eq!(out, format!("{},{}", u64::MAX, i64::MIN));
    }

    /// Columns `b` and `a` of each row.
    type Pairs = Vec<(u32, u32)>;

    /// `b` and `a` of each row of a file with `text`, or the error's text.
    fn read(text: &str) -> Result<Pairs, String> {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("t.csv");
        std::fs::write(&path, text).expect("write");
        read_rows(&path, &["b", "a"], |c| {
            Ok((cell("b", c[0], "a number")?, cell("a", c[1], "a number")?))
        })
        .map_err(|e| e.to_string().replace(&path.display().to_string(), "F"))
    }

    /// Rows read back in order, columns by name, blank lines and CRLF line
    /// ends skipped, a last line without its line end kept; each error names
    /// the line of the file (the header is line 1) and what is wrong.
    #[test]
    fn rows_and_the_line_of_each_error() {
        let cases: [(&str, Result<Pairs, &str>); 8] = [
            ("a,b\n1,2\n3,4\n", Ok(vec![(2, 1), (4, 3)])),
            ("a,b\r\n1,2\r\n\r\n3,4", Ok(vec![(2, 1), (4, 3)])),
            ("a,b,c\n", Ok(vec![])),
            ("", Err("`F` line 1: empty file (a header row is expected)")),
            ("a,c\n1,2\n", Err("`F` line 1: missing column `b`")),
            (
                "a,b\n1,2\n3\n",
                Err("`F` line 3: 1 fields, the header has 2"),
            ),
            (
                "a,b\n1,2\n\n5,x\n",
                Err("`F` line 4: `b` is not a number: `x`"),
            ),
            (
                "a,b\n1,2,3\n",
                Err("`F` line 2: 3 fields, the header has 2"),
            ),
        ];
        for (text, want) in cases {
            assert_eq!(read(text), want.map_err(String::from), "{text:?}");
        }
    }
}
