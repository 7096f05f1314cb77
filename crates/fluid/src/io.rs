//! Reading and writing a network as a `pores.csv` / `throats.csv` pair, the format the
//! OpenPNM baseline exports (`bench/openpnm/README.md`), so a network from OpenPNM (or any
//! program that writes these two files) can be solved here and ours can be checked there.
//!
//! `pores.csv`: `pore, x_m, y_m, is_top, is_bottom, is_xmin, is_xmax` (flags 0/1), optional
//! `area_m2` (needed for transient runs), `degree` and `pressure_pa` (written, read when
//! present). `throats.csv`: `throat, pore1, pore2, length_m`, optional `diameter_m`,
//! `conductance_m3_per_pa_s` and `flow_m3_per_s` (flow from pore1 to pore2).
//! Columns are found by name, in any order; unknown columns are ignored. Rows may come in
//! any order but the ids must be exactly 0..n−1.
//!
//! Invariant: files are written to a temporary file in the target directory and renamed
//! into place, so a reader never sees a half-written file.

use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::error::{FluidError, Result, require_len};
use crate::network::{Conduit, Network, validate_conduits};

/// The contents of a `pores.csv` / `throats.csv` pair.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NetworkFile {
    /// Pore centroids, m.
    pub centroids: Vec<DVec2>,
    /// Pore areas, m² (column `area_m2`), if present.
    pub areas: Option<Vec<f64>>,
    /// `is_top` flags.
    pub is_top: Vec<bool>,
    /// `is_bottom` flags.
    pub is_bottom: Vec<bool>,
    /// `is_xmin` flags.
    pub is_xmin: Vec<bool>,
    /// `is_xmax` flags.
    pub is_xmax: Vec<bool>,
    /// Pore pressures, Pa (column `pressure_pa`), if present.
    pub pressures: Option<Vec<f64>>,
    /// Conduits (pore pair and length).
    pub conduits: Vec<Conduit>,
    /// Conduit diameters, m (column `diameter_m`), if present.
    pub diameters: Option<Vec<f64>>,
    /// Conduit conductances, m³/(Pa·s), if present.
    pub conductances: Option<Vec<f64>>,
    /// Conduit flows from pore1 to pore2, m³/s, if present.
    pub flows: Option<Vec<f64>>,
}

impl NetworkFile {
    /// Number of pores.
    pub fn n_pores(&self) -> usize {
        self.centroids.len()
    }

    /// Indices of the pores flagged `is_top`.
    pub fn top_pores(&self) -> Vec<usize> {
        flagged(&self.is_top)
    }

    /// Indices of the pores flagged `is_bottom`.
    pub fn bottom_pores(&self) -> Vec<usize> {
        flagged(&self.is_bottom)
    }

    /// The [`Network`] of this file (no pore drained).
    ///
    /// # Errors
    /// [`FluidError::Csv`] if the pore file has no `area_m2` column; network validation
    /// errors otherwise.
    pub fn to_network(&self) -> Result<Network> {
        let areas = self.areas.clone().ok_or_else(|| FluidError::Csv {
            path: "pores.csv".into(),
            message: "column `area_m2` is required to build a network for transient runs \
                      (steady solves need only the conduits)"
                .into(),
        })?;
        Network::new(areas, self.centroids.clone(), self.conduits.clone())
    }

    /// A file describing `network`, with `is_top`/`is_bottom` set from its drained pores
    /// above/below the mid-height of the centroids and the x flags unset, and optional
    /// per-pore pressures and per-conduit diameters, conductances and flows.
    pub fn from_network(network: &Network) -> Self {
        let n = network.n_pores();
        let (lo, hi) = network
            .centroids()
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                (lo.min(c.y), hi.max(c.y))
            });
        let mid = 0.5 * (lo + hi);
        let is_top = (0..n)
            .map(|i| network.is_drained(i) && network.centroids()[i].y >= mid)
            .collect();
        let is_bottom = (0..n)
            .map(|i| network.is_drained(i) && network.centroids()[i].y < mid)
            .collect();
        Self {
            centroids: network.centroids().to_vec(),
            areas: Some(network.areas().to_vec()),
            is_top,
            is_bottom,
            is_xmin: vec![false; n],
            is_xmax: vec![false; n],
            pressures: None,
            conduits: network.conduits().to_vec(),
            diameters: None,
            conductances: None,
            flows: None,
        }
    }

    fn validate(&self) -> Result<()> {
        let n = self.n_pores();
        for (what, len) in [
            ("is_top", self.is_top.len()),
            ("is_bottom", self.is_bottom.len()),
            ("is_xmin", self.is_xmin.len()),
            ("is_xmax", self.is_xmax.len()),
        ] {
            require_len(what, n, len)?;
        }
        if let Some(a) = &self.areas {
            require_len("areas", n, a.len())?;
        }
        if let Some(p) = &self.pressures {
            require_len("pressures", n, p.len())?;
        }
        let m = self.conduits.len();
        for (what, v) in [
            ("diameters", &self.diameters),
            ("conductances", &self.conductances),
            ("flows", &self.flows),
        ] {
            if let Some(v) = v {
                require_len(what, m, v.len())?;
            }
        }
        validate_conduits(n, &self.conduits)
    }
}

fn flagged(flags: &[bool]) -> Vec<usize> {
    flags
        .iter()
        .enumerate()
        .filter(|(_, f)| **f)
        .map(|(i, _)| i)
        .collect()
}

/// One parsed CSV table: header → column index, and the records.
struct Table {
    path: String,
    columns: HashMap<String, usize>,
    records: Vec<csv::StringRecord>,
}

impl Table {
    fn read(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| csv_error(&name, e))?;
        let columns = reader
            .headers()
            .map_err(|e| csv_error(&name, e))?
            .iter()
            .enumerate()
            .map(|(i, h)| (h.to_string(), i))
            .collect();
        let records = reader
            .records()
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| csv_error(&name, e))?;
        Ok(Self {
            path: name,
            columns,
            records,
        })
    }

    fn column(&self, name: &str) -> Result<usize> {
        self.columns
            .get(name)
            .copied()
            .ok_or_else(|| FluidError::Csv {
                path: self.path.clone(),
                message: format!("missing required column `{name}`"),
            })
    }

    fn optional(&self, name: &str) -> Option<usize> {
        self.columns.get(name).copied()
    }

    fn parse<T: std::str::FromStr>(&self, row: usize, column: usize, name: &str) -> Result<T> {
        let text = self.records[row].get(column).unwrap_or("");
        text.parse().map_err(|_| FluidError::Csv {
            path: self.path.clone(),
            // Data rows start on line 2 (line 1 is the header).
            message: format!("line {}: column `{name}`: cannot parse `{text}`", row + 2),
        })
    }

    fn floats(&self, name: &str, order: &[usize]) -> Result<Vec<f64>> {
        let col = self.column(name)?;
        order
            .iter()
            .map(|&row| self.parse(row, col, name))
            .collect()
    }

    fn optional_floats(&self, name: &str, order: &[usize]) -> Result<Option<Vec<f64>>> {
        match self.optional(name) {
            Some(_) => self.floats(name, order).map(Some),
            None => Ok(None),
        }
    }

    fn flags(&self, name: &str, order: &[usize]) -> Result<Vec<bool>> {
        let col = self.column(name)?;
        order
            .iter()
            .map(|&row| {
                let text = self.records[row].get(col).unwrap_or("");
                match text {
                    "1" | "True" | "true" => Ok(true),
                    "0" | "False" | "false" => Ok(false),
                    _ => Err(FluidError::Csv {
                        path: self.path.clone(),
                        message: format!(
                            "line {}: column `{name}`: expected 0 or 1, got `{text}`",
                            row + 2
                        ),
                    }),
                }
            })
            .collect()
    }

    /// Row of each id 0..n−1 of column `id`; errors on a gap or a repeat.
    fn order_by_id(&self, id: &str) -> Result<Vec<usize>> {
        let col = self.column(id)?;
        let n = self.records.len();
        let mut order = vec![usize::MAX; n];
        for row in 0..n {
            let i: usize = self.parse(row, col, id)?;
            if i >= n || order[i] != usize::MAX {
                return Err(FluidError::Csv {
                    path: self.path.clone(),
                    message: format!(
                        "line {}: `{id}` = {i} is repeated or not in 0..{n}: ids must be exactly 0..n-1",
                        row + 2
                    ),
                });
            }
            order[i] = row;
        }
        Ok(order)
    }
}

fn csv_error(path: &str, e: csv::Error) -> FluidError {
    match e.kind() {
        csv::ErrorKind::Io(io) => FluidError::Io {
            path: path.to_string(),
            message: io.to_string(),
        },
        _ => FluidError::Csv {
            path: path.to_string(),
            message: e.to_string(),
        },
    }
}

/// Reads a `pores.csv` / `throats.csv` pair.
///
/// # Errors
/// [`FluidError::Io`] if a file cannot be read; [`FluidError::Csv`] for a missing required
/// column, an unparsable value or bad ids; network validation errors for conduits naming
/// missing pores, self-conduits or non-positive lengths.
pub fn read_network_csv(pores: impl AsRef<Path>, throats: impl AsRef<Path>) -> Result<NetworkFile> {
    let pt = Table::read(pores.as_ref())?;
    let po = pt.order_by_id("pore")?;
    let xs = pt.floats("x_m", &po)?;
    let ys = pt.floats("y_m", &po)?;
    let tt = Table::read(throats.as_ref())?;
    let to = tt.order_by_id("throat")?;
    let (c1, c2) = (tt.column("pore1")?, tt.column("pore2")?);
    let lengths = tt.floats("length_m", &to)?;
    let mut conduits = Vec::with_capacity(to.len());
    for (&row, &length) in to.iter().zip(&lengths) {
        conduits.push(Conduit {
            pores: [tt.parse(row, c1, "pore1")?, tt.parse(row, c2, "pore2")?],
            length,
        });
    }
    let file = NetworkFile {
        centroids: xs
            .iter()
            .zip(&ys)
            .map(|(&x, &y)| DVec2::new(x, y))
            .collect(),
        areas: pt.optional_floats("area_m2", &po)?,
        is_top: pt.flags("is_top", &po)?,
        is_bottom: pt.flags("is_bottom", &po)?,
        is_xmin: pt.flags("is_xmin", &po)?,
        is_xmax: pt.flags("is_xmax", &po)?,
        pressures: pt.optional_floats("pressure_pa", &po)?,
        conduits,
        diameters: tt.optional_floats("diameter_m", &to)?,
        conductances: tt.optional_floats("conductance_m3_per_pa_s", &to)?,
        flows: tt.optional_floats("flow_m3_per_s", &to)?,
    };
    file.validate()?;
    Ok(file)
}

/// Writes `file` as a `pores.csv` / `throats.csv` pair (each via a temporary file and a
/// rename). Optional columns are written when present; `degree` is always written.
/// Floats use the shortest representation that reads back to the same value.
///
/// # Errors
/// [`FluidError::LengthMismatch`] or conduit validation errors for an inconsistent
/// `file`; [`FluidError::Io`] / [`FluidError::Csv`] on a write failure.
pub fn write_network_csv(
    file: &NetworkFile,
    pores: impl AsRef<Path>,
    throats: impl AsRef<Path>,
) -> Result<()> {
    file.validate()?;
    let n = file.n_pores();
    let mut degree = vec![0usize; n];
    for c in &file.conduits {
        degree[c.pores[0]] += 1;
        degree[c.pores[1]] += 1;
    }
    let flag = |b: bool| if b { "1" } else { "0" };
    write_atomically(pores.as_ref(), |w| {
        let mut header = vec![
            "pore",
            "x_m",
            "y_m",
            "is_top",
            "is_bottom",
            "is_xmin",
            "is_xmax",
        ];
        if file.areas.is_some() {
            header.push("area_m2");
        }
        header.push("degree");
        if file.pressures.is_some() {
            header.push("pressure_pa");
        }
        w.write_record(&header)?;
        for i in 0..n {
            let c = file.centroids[i];
            let mut row = vec![
                i.to_string(),
                c.x.to_string(),
                c.y.to_string(),
                flag(file.is_top[i]).into(),
                flag(file.is_bottom[i]).into(),
                flag(file.is_xmin[i]).into(),
                flag(file.is_xmax[i]).into(),
            ];
            if let Some(a) = &file.areas {
                row.push(a[i].to_string());
            }
            row.push(degree[i].to_string());
            if let Some(p) = &file.pressures {
                row.push(p[i].to_string());
            }
            w.write_record(&row)?;
        }
        Ok(())
    })?;
    write_atomically(throats.as_ref(), |w| {
        let mut header = vec!["throat", "pore1", "pore2", "length_m"];
        for (name, present) in [
            ("diameter_m", file.diameters.is_some()),
            ("conductance_m3_per_pa_s", file.conductances.is_some()),
            ("flow_m3_per_s", file.flows.is_some()),
        ] {
            if present {
                header.push(name);
            }
        }
        w.write_record(&header)?;
        for (t, c) in file.conduits.iter().enumerate() {
            let mut row = vec![
                t.to_string(),
                c.pores[0].to_string(),
                c.pores[1].to_string(),
                c.length.to_string(),
            ];
            for v in [&file.diameters, &file.conductances, &file.flows]
                .into_iter()
                .flatten()
            {
                row.push(v[t].to_string());
            }
            w.write_record(&row)?;
        }
        Ok(())
    })
}

fn write_atomically(
    path: &Path,
    body: impl FnOnce(&mut csv::Writer<fs::File>) -> std::result::Result<(), csv::Error>,
) -> Result<()> {
    let name = path.display().to_string();
    let io_error = |e: std::io::Error| FluidError::Io {
        path: name.clone(),
        message: e.to_string(),
    };
    let file_name = path.file_name().ok_or_else(|| FluidError::Io {
        path: name.clone(),
        message: "not a file path".into(),
    })?;
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(file_name);
    temp_name.push(format!(".tmp{}", std::process::id()));
    let temp: PathBuf = path.with_file_name(temp_name);
    let result = (|| {
        let mut writer = csv::Writer::from_path(&temp).map_err(|e| csv_error(&name, e))?;
        body(&mut writer).map_err(|e| csv_error(&name, e))?;
        let file = writer.into_inner().map_err(|e| FluidError::Io {
            path: name.clone(),
            message: e.error().to_string(),
        })?;
        file.sync_all().map_err(io_error)?;
        fs::rename(&temp, path).map_err(io_error)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&temp);
    }
    result
}
