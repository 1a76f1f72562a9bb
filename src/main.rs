//! `cursus`: the command-line entry point (subcommands are added as the crates grow).

fn main() {
    println!("cursus {}", env!("CARGO_PKG_VERSION"));
}
