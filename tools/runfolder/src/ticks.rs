//! `ticks.csv`: its writer ([`TicksWriter`], allocation-free per row) and
//! its reader ([`read_ticks`]).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::csv;
use crate::record::{self, TickRecord, COLUMNS};
use crate::RunFolderError;

/// Buffered writer of `ticks.csv`. After the first row it allocates nothing
/// per row (one reused line buffer), so a logger can call it at loop rate.
#[derive(Debug)]
pub struct TicksWriter {
    path: PathBuf,
    out: BufWriter<File>,
    line: String,
    rows: u64,
}

impl TicksWriter {
    pub(crate) fn create(path: &Path) -> Result<TicksWriter, RunFolderError> {
        let werr = |source| RunFolderError::Write {
            path: path.to_path_buf(),
            source,
        };
        let file = File::create(path).map_err(werr)?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        out.write_all(TickRecord::header().as_bytes())
            .and_then(|()| out.write_all(b"\n"))
            .map_err(werr)?;
        Ok(TicksWriter {
            path: path.to_path_buf(),
            out,
            line: String::with_capacity(512),
            rows: 0,
        })
    }

    /// Appends one row.
    pub fn push(&mut self, rec: &TickRecord) -> Result<(), RunFolderError> {
        self.line.clear();
        rec.write_csv(&mut self.line);
        self.out
            .write_all(self.line.as_bytes())
            .map_err(|source| RunFolderError::Write {
                path: self.path.clone(),
                source,
            })?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes to disk and returns the number of rows written.
    pub fn finish(mut self) -> Result<u64, RunFolderError> {
        let werr = |source| RunFolderError::Write {
            path: self.path.clone(),
            source,
        };
        self.out.flush().map_err(werr)?;
        self.out.get_ref().sync_all().map_err(werr)?;
        Ok(self.rows)
    }
}

/// Parses a `ticks.csv` back into records ([`csv::read_rows`]: columns found
/// by name, errors naming the line). A file written before contract v2 has
/// no [`DELAY_COLUMNS`](record::DELAY_COLUMNS): they read as NaN.
pub fn read_ticks(path: &Path) -> Result<Vec<TickRecord>, RunFolderError> {
    let header = csv::header(path)?;
    let wanted: Vec<&str> = COLUMNS
        .iter()
        .copied()
        .filter(|c| !record::DELAY_COLUMNS.contains(c) || header.iter().any(|h| h == c))
        .collect();
    read_ticks_columns(path, &wanted)
}

/// Parses only the `wanted` columns of a `ticks.csv` (names of [`COLUMNS`],
/// `tick` among them); every other value of the records is NaN. Float
/// parsing is most of a read's cost, so a reader that needs few columns
/// (the summary's metrics, [`metrics::Metrics::of_ticks_file`]) pays for few.
pub(crate) fn read_ticks_columns(
    path: &Path,
    wanted: &[&str],
) -> Result<Vec<TickRecord>, RunFolderError> {
    let at: Vec<usize> = wanted
        .iter()
        .filter_map(|w| COLUMNS.iter().position(|c| c == w))
        .collect();
    debug_assert_eq!(
        at.len(),
        wanted.len(),
        "every wanted column is a ticks.csv column"
    );
    debug_assert_eq!(at.first(), Some(&0), "`tick` comes first");
    let mut vals = [f64::NAN; COLUMNS.len()];
    csv::read_rows(path, wanted, |cells| {
        let tick = csv::cell(COLUMNS[0], cells[0], "a tick number")?;
        for (&i, c) in at.iter().zip(cells).skip(1) {
            vals[i] = csv::cell(COLUMNS[i], c, "a number")?;
        }
        Ok(record_from(tick, &vals))
    })
}

/// Builds a record from the values of one row, in [`COLUMNS`] order.
fn record_from(tick: u64, v: &[f64; COLUMNS.len()]) -> TickRecord {
    TickRecord {
        tick,
        t: v[1],
        q: [v[2], v[3]],
        dq: [v[4], v[5]],
        x: [v[6], v[7]],
        x_ref: [v[8], v[9]],
        x_cmd: [v[10], v[11]],
        f_n: v[12],
        f_ref: v[13],
        tau: [v[14], v[15]],
        gains_position: [v[16], v[17], v[18]],
        gains_force: [v[19], v[20], v[21]],
        penetration: v[22],
        applied_age: v[23],
        delay_measured: v[24],
        delay_used: v[25],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RunFolder, TICKS_FILE};

    /// Each header name labels the value of the field it names: a record
    /// whose every field holds its own column's number (the tick 100, none
    /// the default), against the header and the line as they must read.
    #[test]
    fn every_column_holds_the_field_it_names() {
        let r = TickRecord {
            tick: 100,
            t: 1.0,
            q: [2.0, 3.0],
            dq: [4.0, 5.0],
            x: [6.0, 7.0],
            x_ref: [8.0, 9.0],
            x_cmd: [10.0, 11.0],
            f_n: 12.0,
            f_ref: 13.0,
            tau: [14.0, 15.0],
            gains_position: [16.0, 17.0, 18.0],
            gains_force: [19.0, 20.0, 21.0],
            penetration: 22.0,
            applied_age: 23.0,
            delay_measured: 24.0,
            delay_used: 25.0,
        };
        assert_eq!(
            TickRecord::header(),
            "tick,t,q1,q2,dq1,dq2,x,y,x_ref,y_ref,x_cmd,y_cmd,f_n,f_ref,\
             tau1,tau2,kp,ki,kd,kp_f,ki_f,kd_f,penetration,applied_age,delay_measured,delay_used"
        );
        let mut line = String::new();
        r.write_csv(&mut line);
        assert_eq!(
            line,
            "100,1.0,2.0,3.0,4.0,5.0,6.0,7.0,8.0,9.0,10.0,11.0,12.0,13.0,\
             14.0,15.0,16.0,17.0,18.0,19.0,20.0,21.0,22.0,23.0,24.0,25.0\n"
        );
    }

    #[test]
    fn a_ticks_csv_of_contract_v1_reads_with_its_delay_columns_nan() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join(TICKS_FILE);
        let old = TickRecord::header().replace(",applied_age,delay_measured,delay_used", "");
        let row = "3,0.003,0.1,0.2,0,0,0.7,0.4,0.7,0.4,0.7,0.4,9.5,10,1.5,-1.5,1,2,3,4,5,6,0";
        std::fs::write(&p, format!("{old}\n{row}\n")).unwrap();
        let back = read_ticks(&p).unwrap();
        assert_eq!(
            (back[0].tick, back[0].f_n, back[0].tau),
            (3, 9.5, [1.5, -1.5])
        );
        assert!(back[0].applied_age.is_nan() && back[0].delay_used.is_nan());
        assert_eq!(back[0].applied(), None);
        let mut r = back[0];
        r.applied_age = 2.0;
        assert_eq!(r.applied(), Some(2));
    }

    #[test]
    fn ticks_round_trip_bit_for_bit() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let rf = RunFolder::create(&dir).unwrap();
        let mut recs = Vec::new();
        let mut x = 0.1f64;
        for tick in 0..200u64 {
            x = (x * 3.999_999_7 * (1.0 - x)).abs();
            let v = |k: f64| (x * k).sin() * 10f64.powi((tick % 17) as i32 - 8);
            recs.push(TickRecord {
                tick,
                t: tick as f64 * 1e-3,
                q: [v(1.0), v(2.0)],
                dq: [v(3.0), -v(4.0)],
                x: [v(5.0), v(6.0)],
                x_ref: [v(7.0), v(8.0)],
                x_cmd: [v(9.0), v(10.0)],
                f_n: v(11.0),
                f_ref: 10.0,
                tau: [f64::MIN_POSITIVE, -0.0],
                gains_position: [v(12.0), 1e-300, 5e-324],
                gains_force: [f64::MAX, v(13.0), 1.0 / 3.0],
                penetration: v(14.0),
                applied_age: if tick % 3 == 0 { -1.0 } else { 1.0 },
                delay_measured: (tick % 4) as f64,
                delay_used: 2.0,
            });
        }
        let mut w = rf.ticks_writer().unwrap();
        for r in &recs {
            w.push(r).unwrap();
        }
        assert_eq!(w.finish().unwrap(), 200);
        let back = read_ticks(&dir.join(TICKS_FILE)).unwrap();
        assert_eq!(back.len(), recs.len());
        for (a, b) in recs.iter().zip(&back) {
            assert_eq!(a.tick, b.tick);
            let bits = |r: &TickRecord| {
                let mut s = String::new();
                r.write_csv(&mut s);
                s
            };
            assert_eq!(bits(a), bits(b));
            assert_eq!(a.tau[1].to_bits(), b.tau[1].to_bits());
            assert_eq!(a.gains_position[2].to_bits(), b.gains_position[2].to_bits());
        }
    }

    #[test]
    fn bad_csv_names_the_line() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let p = dir.join(TICKS_FILE);
        std::fs::write(&p, "tick,t\n0,0\n").unwrap();
        let e = read_ticks(&p).unwrap_err().to_string();
        assert!(e.contains("missing column `q1`"), "{e}");
        let mut text = TickRecord::header();
        text.push('\n');
        TickRecord::default().write_csv(&mut text);
        text.push_str(&text.clone().lines().nth(1).unwrap().replace("0.0", "x"));
        text.push('\n');
        std::fs::write(&p, text).unwrap();
        let e = read_ticks(&p).unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
    }
}
