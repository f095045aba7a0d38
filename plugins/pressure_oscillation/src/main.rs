//! grains' command line with the pressure-oscillation plugin available.
fn main() {
    std::process::exit(grains::cli::main_with(
        grains_pressure_oscillation::registry(),
    ));
}
