//! grains' command line with the fabric plugin available.
fn main() {
    std::process::exit(grains::cli::main_with(grains_fabric::registry()));
}
