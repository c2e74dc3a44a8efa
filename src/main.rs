//! The `vlf` command-line program.
fn main() {}
