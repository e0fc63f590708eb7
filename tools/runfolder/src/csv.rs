//! The one reader of the run folder's CSV files (`ticks.csv`,
//! `telemetry.csv`): a header row, then one row a line. Columns are found by
//! name, so a file with extra columns still reads; a missing column, a row
//! whose field count is not the header's, or a value its parser refuses is an
//! error naming the file and the line.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use crate::RunFolderError;

/// Reads `path` and parses each non-empty row with `parse`, which gets the
/// row's cells of `columns`, in that order, and says what is wrong with them.
pub fn read_rows<T>(
    path: &Path,
    columns: &[&str],
    mut parse: impl FnMut(&[&str]) -> Result<T, String>,
) -> Result<Vec<T>, RunFolderError> {
    let read_err = |source| RunFolderError::Read {
        path: path.to_path_buf(),
        source,
    };
    let csv_err = |line: usize, message: String| RunFolderError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    };
    let file = File::open(path).map_err(read_err)?;
    let mut lines = BufReader::new(file).lines();
    let header = match lines.next() {
        Some(h) => h.map_err(read_err)?,
        None => return Err(csv_err(1, "empty file (a header row is expected)".into())),
    };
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
    for (i, line) in lines.enumerate() {
        let lineno = i + 2;
        let line = line.map_err(read_err)?;
        let line = line.trim_end();
        if line.is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != names.len() {
            return Err(csv_err(
                lineno,
                format!("{} fields, the header has {}", cells.len(), names.len()),
            ));
        }
        let picked: Vec<&str> = index.iter().map(|&c| cells[c]).collect();
        out.push(parse(&picked).map_err(|m| csv_err(lineno, m))?);
    }
    Ok(out)
}

/// Parses `cell` of column `name` as a `T`, or says which column holds what.
pub fn cell<T: std::str::FromStr>(name: &str, cell: &str, what: &str) -> Result<T, String> {
    cell.parse()
        .map_err(|_| format!("`{name}` is not {what}: `{cell}`"))
}
