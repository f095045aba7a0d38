//! The `grains` command line.
fn main() {
    std::process::exit(grains::cli::main_with(grains::PluginRegistry::new()));
}
