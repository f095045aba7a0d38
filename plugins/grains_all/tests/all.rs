//! The aggregate binary knows every plugin and runs grains' command line.

use std::path::Path;
use std::process::Command;

#[test]
fn every_plugin_is_registered_once() {
    let mut names = grains_all::registry().names();
    names.sort();
    let n = names.len();
    names.dedup();
    assert_eq!(n, names.len(), "a name registered twice");
    for want in ["cohesion", "fabric", "pressure_oscillation"] {
        assert!(
            names.iter().any(|x| x == want),
            "{want} missing from {names:?}"
        );
    }
}

#[test]
fn the_binary_checks_a_plugin_scenario_and_lists_its_system() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scenario = root.join("plugins/cohesion/scenarios/wet_shear_cell.ron");
    let out = Command::new(env!("CARGO_BIN_EXE_grains-plugins"))
        .arg("check")
        .arg(&scenario)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("cohesion"), "{stdout}");
    // an unknown plugin: exit status 2 and the known names listed
    let bad = std::env::temp_dir().join(format!("grains_all_bad_{}.ron", std::process::id()));
    std::fs::write(&bad, "(plugins: [(name: \"cohesive\")])").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_grains-plugins"))
        .arg("check")
        .arg(&bad)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&bad);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("unknown plugin `cohesive`") && stderr.contains("cohesion"),
        "{stderr}"
    );
}
