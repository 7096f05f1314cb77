//! `poredem`: the command-line driver (under construction).

fn main() {
    println!("poredem {}", env!("CARGO_PKG_VERSION"));
}
