//! Command-line arguments shared by the poroelastic examples: `--out DIR` and named
//! options `--NAME VALUE` anywhere, the rest positional.

use std::path::PathBuf;

/// The arguments after the program name.
pub struct Arguments {
    /// The output directory (`default_out` unless `--out DIR` is given).
    pub out: PathBuf,
    /// `(NAME, VALUE)` of every other `--NAME VALUE`, in order.
    pub options: Vec<(String, String)>,
    /// The positional arguments in order.
    pub positional: Vec<String>,
}

impl Arguments {
    /// The value of `--name`, parsed, if given.
    pub fn option<T: std::str::FromStr>(&self, name: &str) -> Result<Option<T>, String>
    where
        T::Err: std::fmt::Display,
    {
        match self.options.iter().rev().find(|(n, _)| n == name) {
            None => Ok(None),
            Some((_, v)) => v
                .parse()
                .map(Some)
                .map_err(|e| format!("--{name} {v}: {e}")),
        }
    }

    /// An error naming any option not in `known`.
    pub fn only(&self, known: &[&str]) -> Result<(), String> {
        match self
            .options
            .iter()
            .find(|(n, _)| !known.contains(&n.as_str()))
        {
            None => Ok(()),
            Some((n, _)) => Err(format!(
                "unknown option --{n}; allowed: --out, --{}",
                known.join(", --")
            )),
        }
    }
}

/// Parse `std::env::args()`: `--out DIR` (default `default_out`), `--NAME VALUE`, and the
/// rest positional.
pub fn arguments(default_out: &str) -> Result<Arguments, String> {
    let mut args = Arguments {
        out: PathBuf::from(default_out),
        options: Vec::new(),
        positional: Vec::new(),
    };
    let mut raw = std::env::args().skip(1);
    while let Some(a) = raw.next() {
        if a == "--out" {
            args.out = raw.next().ok_or("--out needs a directory")?.into();
        } else if let Some(name) = a.strip_prefix("--") {
            let value = raw.next().ok_or(format!("--{name} needs a value"))?;
            args.options.push((name.to_string(), value));
        } else {
            args.positional.push(a);
        }
    }
    Ok(args)
}
