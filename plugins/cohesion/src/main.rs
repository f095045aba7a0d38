//! grains' command line with the cohesion plugin available.
fn main() {
    std::process::exit(grains::cli::main_with(grains_cohesion::registry()));
}
