//! VTK XML PolyData (`.vtp`) snapshots for ParaView, and `.pvd` collections that index
//! them by time.
//!
//! One builder serves particles (closed outlines as polygons), contact force chains (lines)
//! and pores (polygons), each with per-cell data arrays. Files are ASCII (portable and easy
//! to check) and written atomically. Invariant: every cell-data array has one value per
//! cell, checked before writing.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

use glam::DVec2;

use super::atomic::{write_atomic, write_atomic_with};

/// Points, lines, polygons and per-cell data of one `.vtp` piece.
#[derive(Clone, Debug, Default)]
pub struct PolyData {
    points: Vec<DVec2>,
    lines: Vec<u32>,
    line_offsets: Vec<u32>,
    polys: Vec<u32>,
    poly_offsets: Vec<u32>,
    line_data: Vec<(String, Vec<f64>)>,
    poly_data: Vec<(String, Vec<f64>)>,
}

impl PolyData {
    /// An empty piece.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a closed polygon through `outline` (counter-clockwise); returns its cell index.
    pub fn add_polygon(&mut self, outline: &[DVec2]) -> usize {
        for p in outline {
            self.polys.push(self.points.len() as u32);
            self.points.push(*p);
        }
        self.poly_offsets.push(self.polys.len() as u32);
        self.poly_offsets.len() - 1
    }

    /// Add a straight line from `a` to `b`; returns its cell index.
    pub fn add_line(&mut self, a: DVec2, b: DVec2) -> usize {
        for p in [a, b] {
            self.lines.push(self.points.len() as u32);
            self.points.push(p);
        }
        self.line_offsets.push(self.lines.len() as u32);
        self.line_offsets.len() - 1
    }

    /// Attach a data array (one value per polygon) named `name`.
    pub fn polygon_data(&mut self, name: &str, values: Vec<f64>) {
        self.poly_data.push((name.to_string(), values));
    }

    /// Attach a data array (one value per line) named `name`.
    pub fn line_data(&mut self, name: &str, values: Vec<f64>) {
        self.line_data.push((name.to_string(), values));
    }

    /// Number of polygons.
    pub fn polygon_count(&self) -> usize {
        self.poly_offsets.len()
    }

    /// Number of lines.
    pub fn line_count(&self) -> usize {
        self.line_offsets.len()
    }

    /// The XML document.
    ///
    /// # Errors
    /// [`io::ErrorKind::InvalidInput`] if a data array's length differs from its cell count,
    /// or if both lines and polygons carry data (VTK orders cell data lines-then-polygons,
    /// so mixed pieces get all their data as one array each; keep one kind per file).
    pub fn to_xml(&self) -> io::Result<String> {
        self.check()?;
        let mut bytes = Vec::with_capacity(64 * self.points.len() + 1024);
        self.write_xml(&mut bytes)?;
        String::from_utf8(bytes).map_err(|e| invalid(e.to_string()))
    }

    /// Checks the data arrays against the cells (see [`PolyData::to_xml`]).
    fn check(&self) -> io::Result<()> {
        for (name, values) in &self.poly_data {
            if values.len() != self.polygon_count() {
                return Err(invalid(format!(
                    "polygon data `{name}` has {} values for {} polygons",
                    values.len(),
                    self.polygon_count()
                )));
            }
        }
        for (name, values) in &self.line_data {
            if values.len() != self.line_count() {
                return Err(invalid(format!(
                    "line data `{name}` has {} values for {} lines",
                    values.len(),
                    self.line_count()
                )));
            }
        }
        if !self.poly_data.is_empty() && !self.line_data.is_empty() {
            return Err(invalid(
                "a piece carries either line or polygon data".into(),
            ));
        }
        Ok(())
    }

    /// Writes the XML document of a checked piece ([`PolyData::check`]) to `x` as it goes
    /// (a snapshot of 10,000 ellipses is about 16 MB of text, which a string of it would
    /// hold at once).
    fn write_xml(&self, x: &mut impl Write) -> io::Result<()> {
        x.write_all(b"<?xml version=\"1.0\"?>\n")?;
        x.write_all(
            b"<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n",
        )?;
        writeln!(
            x,
            "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
            self.points.len(),
            self.line_count(),
            self.polygon_count()
        )?;
        x.write_all(
            b"<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
        )?;
        for p in &self.points {
            writeln!(x, "{} {} 0", p.x, p.y)?;
        }
        x.write_all(b"</DataArray>\n</Points>\n")?;
        write_cells(x, "Lines", &self.lines, &self.line_offsets)?;
        write_cells(x, "Polys", &self.polys, &self.poly_offsets)?;
        let data = if self.line_data.is_empty() {
            &self.poly_data
        } else {
            &self.line_data
        };
        if !data.is_empty() {
            writeln!(x, "<CellData Scalars=\"{}\">", data[0].0)?;
            for (name, values) in data {
                writeln!(
                    x,
                    "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">"
                )?;
                for v in values {
                    write!(x, "{v} ")?;
                }
                x.write_all(b"\n</DataArray>\n")?;
            }
            x.write_all(b"</CellData>\n")?;
        }
        x.write_all(b"</Piece>\n</PolyData>\n</VTKFile>\n")
    }

    /// Write the piece to `path` atomically, streaming the XML to the file.
    ///
    /// # Errors
    /// As [`PolyData::to_xml`], and I/O errors.
    pub fn write(&self, path: &Path) -> io::Result<()> {
        // Checked before the file is opened, so a bad piece leaves no file behind.
        self.check()?;
        write_atomic_with(path, |writer| self.write_xml(writer))
    }
}

fn write_cells(
    x: &mut impl Write,
    tag: &str,
    connectivity: &[u32],
    offsets: &[u32],
) -> io::Result<()> {
    if offsets.is_empty() {
        return Ok(());
    }
    writeln!(x, "<{tag}>")?;
    x.write_all(b"<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n")?;
    for c in connectivity {
        write!(x, "{c} ")?;
    }
    x.write_all(b"\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n")?;
    for o in offsets {
        write!(x, "{o} ")?;
    }
    writeln!(x, "\n</DataArray>\n</{tag}>")
}

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

/// A ParaView collection (`.pvd`) listing snapshot files with their times.
///
/// # Errors
/// I/O errors.
pub fn write_collection(path: &Path, entries: &[(f64, String)]) -> io::Result<()> {
    let mut x = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\">\n<Collection>\n",
    );
    for (time, file) in entries {
        let _ = writeln!(
            x,
            "<DataSet timestep=\"{time}\" group=\"\" part=\"0\" file=\"{file}\"/>"
        );
    }
    x.push_str("</Collection>\n</VTKFile>\n");
    write_atomic(path, x.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygons_and_data_are_counted_consistently() {
        let mut piece = PolyData::new();
        piece.add_polygon(&[DVec2::ZERO, DVec2::X, DVec2::Y]);
        piece.add_polygon(&[
            DVec2::ONE,
            DVec2::new(2.0, 1.0),
            DVec2::new(2.0, 2.0),
            DVec2::new(1.0, 2.0),
        ]);
        piece.polygon_data("pressure", vec![1.0, 2.0]);
        let xml = piece.to_xml().unwrap();
        assert!(xml.contains("NumberOfPoints=\"7\""));
        assert!(xml.contains("NumberOfPolys=\"2\""));
        assert!(xml.contains("3 7"), "offsets: {xml}");
        piece.polygon_data("bad", vec![1.0]);
        assert!(piece.to_xml().is_err());
    }
}
