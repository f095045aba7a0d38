//! The profiled walls' outlines beside the snapshots: with the `Snapshots`
//! observable, at each of its frames, `snapshots/walls_STEP.vtk`, a legacy
//! VTK PolyData file with one open polyline per profiled wall (its vertices
//! over the periods covering the cell's width [0, width) and one more
//! on each side, the plane (x, z) written as (x, y) like the grain frames; cell
//! data `wall`: 0 bottom, 1 top), which ParaView opens beside the grain
//! frames.

use super::WallProfiles;
use crate::clock::Clock;
use crate::walls::WallBody;
use bevy_ecs::prelude::*;
use glam::DVec2;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Where and how often the outlines are written (a resource).
#[derive(Resource, Debug, Clone)]
pub struct ProfileOutlines {
    /// The snapshots' interval in steps.
    pub every: u64,
    /// The run folder.
    pub dir: PathBuf,
}

/// The legacy VTK PolyData of the walls' outlines: each wall's line in
/// the cell's frame.
pub fn outline_vtk(lines: &[(u32, Vec<DVec2>)], time: f64, step: u64) -> String {
    let npts: usize = lines.iter().map(|l| l.1.len()).sum();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# vtk DataFile Version 3.0\ngrains walls step {step} time {time:e}\nASCII\nDATASET POLYDATA\nPOINTS {npts} double"
    );
    for (_, l) in lines {
        for p in l {
            let _ = writeln!(out, "{:e} {:e} 0", p.x, p.y);
        }
    }
    let size: usize = lines.iter().map(|l| l.1.len() + 1).sum();
    let _ = writeln!(out, "LINES {} {size}", lines.len());
    let mut k = 0;
    for (_, l) in lines {
        let _ = write!(out, "{}", l.len());
        for q in 0..l.len() {
            let _ = write!(out, " {}", k + q);
        }
        let _ = writeln!(out);
        k += l.len();
    }
    let _ = writeln!(
        out,
        "CELL_DATA {}\nSCALARS wall int 1\nLOOKUP_TABLE default",
        lines.len()
    );
    for (i, _) in lines {
        let _ = writeln!(out, "{i}");
    }
    out
}

/// Write the profiled walls' outlines at the snapshots' frames (set `Observe`).
pub fn profile_outline_system(
    out: Res<ProfileOutlines>,
    clock: Res<Clock>,
    profiles: Res<WallProfiles>,
    walls: Query<&WallBody>,
) {
    let step = clock.step;
    if !step.is_multiple_of(out.every) {
        return;
    }
    let mut lines = Vec::new();
    for w in &walls {
        let side = usize::from(!w.bottom);
        let Some(g) = &profiles.0[side] else {
            continue;
        };
        let s = if w.bottom { 1.0 } else { -1.0 };
        let pts = g
            .outline(-w.x_shift, g.width)
            .into_iter()
            .map(|p| DVec2::new(p.x + w.x_shift, w.z + s * p.y))
            .collect();
        lines.push((side as u32, pts));
    }
    lines.sort_by_key(|l| l.0);
    let path = out
        .dir
        .join(crate::observe::snapshots::FRAMES_DIR)
        .join(format!("walls_{step:010}.vtk"));
    if let Some(d) = path.parent() {
        let _ = std::fs::create_dir_all(d);
    }
    if let Err(e) = crate::output::write_atomic(&path, &outline_vtk(&lines, clock.time, step)) {
        eprintln!("grains: cannot write {}: {e}", path.display());
    }
}
