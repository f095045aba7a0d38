//! `grains-plugins`: grains' command line with every plugin of `plugins/`.
fn main() {
    std::process::exit(grains::cli::main_with(grains_all::registry()));
}
