//! The run's time series as CSV: one header line naming every column with its unit
//! (`name [unit]`), then one row per output interval.
//!
//! Durability: rows are appended to the open file and made durable (flush + fsync) in
//! chunks, at each call to [`TimeSeriesWriter::commit`], so a kill loses at most the rows
//! since the last commit (one output interval when the driver commits every interval).
//! On resume the file is cut back to the rows the checkpoint covers, atomically, so the
//! continued series is identical to an uninterrupted run's.
//!
//! Numbers are written in Rust's shortest round-trip form, so parsing a value back gives
//! the very same `f64`.

use std::fs::{File, OpenOptions};
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use super::atomic::{sync_parent, write_atomic};

/// One column: its name and unit (`"-"` for dimensionless).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Column {
    /// Machine-friendly name, e.g. `axial_strain`.
    pub name: &'static str,
    /// Unit, e.g. `Pa`; `-` when dimensionless.
    pub unit: &'static str,
}

/// The header line for `columns`: `name [unit]` joined by commas.
pub fn header_line(columns: &[Column]) -> String {
    columns
        .iter()
        .map(|c| format!("{} [{}]", c.name, c.unit))
        .collect::<Vec<_>>()
        .join(",")
}

/// Appends rows of numbers to a CSV file, durably in chunks.
#[derive(Debug)]
pub struct TimeSeriesWriter {
    path: PathBuf,
    width: usize,
    writer: BufWriter<File>,
    rows: u64,
    line: String,
}

impl TimeSeriesWriter {
    /// Start a new series at `path` (replacing any file there) with `columns`.
    ///
    /// # Errors
    /// I/O errors creating or writing the file.
    pub fn create(path: &Path, columns: &[Column]) -> io::Result<Self> {
        write_atomic(path, format!("{}\n", header_line(columns)).as_bytes())?;
        Self::open_append(path, columns.len(), 0)
    }

    /// Continue the series at `path` after its first `rows_kept` rows, dropping any rows
    /// written after them (by a run that was killed after its last checkpoint).
    ///
    /// # Errors
    /// [`io::ErrorKind::InvalidData`] if the header differs from `columns` or the file has
    /// fewer than `rows_kept` complete rows; I/O errors otherwise.
    pub fn resume(path: &Path, columns: &[Column], rows_kept: u64) -> io::Result<Self> {
        let file = File::open(path)?;
        let mut lines = BufReader::new(file).lines();
        let header = lines.next().transpose()?.unwrap_or_default();
        if header != header_line(columns) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "{}: header does not match this version's columns; found `{header}`",
                    path.display()
                ),
            ));
        }
        let mut kept = String::with_capacity(header.len() + 1);
        kept.push_str(&header);
        kept.push('\n');
        for k in 0..rows_kept {
            match lines.next().transpose()? {
                // A row is complete only with every field; a torn last line is not.
                Some(line) if line.split(',').count() == columns.len() => {
                    kept.push_str(&line);
                    kept.push('\n');
                }
                _ => {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        format!(
                            "{}: has {k} complete rows but the checkpoint covers {rows_kept}",
                            path.display()
                        ),
                    ));
                }
            }
        }
        write_atomic(path, kept.as_bytes())?;
        Self::open_append(path, columns.len(), rows_kept)
    }

    fn open_append(path: &Path, width: usize, rows: u64) -> io::Result<Self> {
        let file = OpenOptions::new().append(true).open(path)?;
        Ok(Self {
            path: path.to_path_buf(),
            width,
            writer: BufWriter::new(file),
            rows,
            line: String::new(),
        })
    }

    /// Rows written so far (including those kept on resume).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Append one row (buffered; durable after the next [`TimeSeriesWriter::commit`]).
    ///
    /// # Errors
    /// [`io::ErrorKind::InvalidInput`] if `values` does not match the column count.
    pub fn append(&mut self, values: &[f64]) -> io::Result<()> {
        if values.len() != self.width {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("row has {} values for {} columns", values.len(), self.width),
            ));
        }
        use std::fmt::Write as _;
        self.line.clear();
        for (k, v) in values.iter().enumerate() {
            if k > 0 {
                self.line.push(',');
            }
            let _ = write!(self.line, "{v}");
        }
        self.line.push('\n');
        self.writer.write_all(self.line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// Make every appended row durable: flush the buffer and fsync the file.
    ///
    /// # Errors
    /// I/O errors (for instance a full disk), with nothing already committed lost.
    pub fn commit(&mut self) -> io::Result<()> {
        self.writer.flush()?;
        self.writer.get_ref().sync_data()?;
        sync_parent(&self.path)
    }
}

/// Read a series written by [`TimeSeriesWriter`]: the header's column names and the rows.
///
/// # Errors
/// I/O errors and [`io::ErrorKind::InvalidData`] for a row that is not all numbers.
pub fn read_series(path: &Path) -> io::Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(|s| s.to_string())
        .collect();
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate() {
        let row: Result<Vec<f64>, _> = line.split(',').map(|s| s.parse::<f64>()).collect();
        match row {
            Ok(values) if values.len() == header.len() => rows.push(values),
            _ => {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!(
                        "{}: row {} is not {} numbers",
                        path.display(),
                        k + 1,
                        header.len()
                    ),
                ));
            }
        }
    }
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    const COLUMNS: &[Column] = &[
        Column {
            name: "step",
            unit: "-",
        },
        Column {
            name: "q",
            unit: "Pa",
        },
    ];

    #[test]
    fn values_round_trip_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("timeseries.csv");
        let mut w = TimeSeriesWriter::create(&path, COLUMNS).unwrap();
        let values = [
            0.1 + 0.2,
            1.0 / 3.0,
            6.02214076e23,
            -1e-300,
            12345.678901234567,
        ];
        for (k, v) in values.iter().enumerate() {
            w.append(&[k as f64, *v]).unwrap();
        }
        w.commit().unwrap();
        let (header, rows) = read_series(&path).unwrap();
        assert_eq!(header, vec!["step [-]", "q [Pa]"]);
        for (row, v) in rows.iter().zip(values) {
            assert_eq!(row[1].to_bits(), v.to_bits());
        }
    }

    #[test]
    fn resume_drops_rows_after_the_checkpoint_and_a_torn_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("timeseries.csv");
        let mut w = TimeSeriesWriter::create(&path, COLUMNS).unwrap();
        for k in 0..5 {
            w.append(&[k as f64, 10.0 * k as f64]).unwrap();
        }
        w.commit().unwrap();
        drop(w);
        // A kill in the middle of writing a line.
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(b"5,5").unwrap();
        drop(f);
        let mut resumed = TimeSeriesWriter::resume(&path, COLUMNS, 3).unwrap();
        assert_eq!(resumed.rows(), 3);
        resumed.append(&[3.0, 30.0]).unwrap();
        resumed.commit().unwrap();
        let (_, rows) = read_series(&path).unwrap();
        assert_eq!(rows.len(), 4);
        assert_eq!(rows[3], vec![3.0, 30.0]);
        assert!(TimeSeriesWriter::resume(&path, COLUMNS, 9).is_err());
    }
}
