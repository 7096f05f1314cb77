//! Command-line arguments shared by the poroelastic examples: `--out DIR` anywhere, the
//! rest positional.

use std::path::PathBuf;

/// The output directory (`default_out` unless `--out DIR` is given) and the positional
/// arguments in order.
pub fn out_and_positional(default_out: &str) -> Result<(PathBuf, Vec<String>), String> {
    let mut out = PathBuf::from(default_out);
    let mut positional = Vec::new();
    let mut raw = std::env::args().skip(1);
    while let Some(a) = raw.next() {
        if a == "--out" {
            out = raw.next().ok_or("--out needs a directory")?.into();
        } else {
            positional.push(a);
        }
    }
    Ok((out, positional))
}
