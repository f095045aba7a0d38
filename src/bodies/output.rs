//! What the bodies write into the run folder:
//!
//! - `bodies.csv`: one row per body every `every` steps (the time
//!   series' interval when the scenario has one, else 200): its centre of
//!   mass, angle, velocities, the grains' contact force and torque on it,
//!   its contacts, and its height above the cell centre `z_rel` (midway
//!   between the walls' centre lines, as the profiles' z);
//! - with the `Snapshots` observable, at each of its frames,
//!   `snapshots/bodies_STEP.vtk`: the bodies' outlines as a legacy VTK
//!   PolyData file (one closed polyline per part, curves as 16 chords per
//!   half turn, the plane (x, z) written as (x, y) like the grain frames;
//!   cell data `body`, the body's index), which ParaView opens beside the
//!   grain frames.

use super::{Body, BodyContacts, BodyState};
use crate::clock::Clock;
use crate::output::CsvFile;
use crate::scenario::{Observable, Scenario};
use bevy_ecs::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const HEADER: &str =
    "step,time,body,name,x,z,angle,vx,vz,omega,fx_contact,fz_contact,torque_contact,contacts,z_rel";
const UNITS: &str = "# rigid bodies, one row per body per sample: centre of mass, angle, velocities, the grains' contact force and torque on the body, its grain contacts, z less the cell centre's (midway between the walls' centre lines)\n# units: -, d*sqrt(rho/P), -, -, d, d, rad, sqrt(P/rho), sqrt(P/rho), sqrt(P/rho)/d, P*d, P*d, P*d^2, -, d";

/// The bodies' log (a resource; its file's length is checkpointed).
#[derive(Resource, serde::Serialize, serde::Deserialize)]
pub struct BodyLog {
    /// Row interval in steps.
    pub every: u64,
    /// Outline interval in steps (the snapshots'), if any.
    pub outline_every: Option<u64>,
    file: Option<CsvFile>,
    #[serde(skip)]
    dir: Option<PathBuf>,
}

impl BodyLog {
    /// Open `bodies.csv` in `dir` (as it is when `resume`).
    pub fn open(s: &Scenario, dir: Option<&Path>, resume: bool) -> std::io::Result<Self> {
        let every = s
            .observables
            .iter()
            .find_map(|o| match o {
                Observable::TimeSeries(t) => Some(t.every),
                _ => None,
            })
            .unwrap_or(200);
        let outline_every = s.observables.iter().find_map(|o| match o {
            Observable::Snapshots(sn) => Some(sn.every),
            _ => None,
        });
        let file = match dir {
            Some(d) => Some(CsvFile::create_or_resume(
                &d.join("bodies.csv"),
                UNITS,
                HEADER,
                resume,
            )?),
            None => None,
        };
        if let (Some(d), Some(_)) = (dir, outline_every) {
            std::fs::create_dir_all(d.join(crate::observe::snapshots::FRAMES_DIR))?;
        }
        Ok(Self {
            every,
            outline_every,
            file,
            dir: dir.map(Path::to_path_buf),
        })
    }

    /// Checkpoint restore: the open file cut back to its saved length.
    pub fn restore(cur: &mut Self, saved: Self) -> Result<(), String> {
        let live = cur.file.take();
        cur.file = crate::output::resume_file(live, saved.file, "bodies.csv")?;
        Ok(())
    }

    /// The first failed write of `bodies.csv`, if one failed.
    pub fn write_error(&self) -> Option<String> {
        self.file
            .as_ref()
            .and_then(|f| f.error())
            .map(str::to_string)
    }
}

/// The legacy VTK PolyData of the bodies' outlines.
pub fn outline_vtk(bodies: &[(&Body, &BodyState)], time: f64, step: u64) -> String {
    let mut lines: Vec<(u32, Vec<glam::DVec2>)> = Vec::new();
    for (b, s) in bodies {
        let rot = glam::DVec2::new(s.angle.cos(), s.angle.sin());
        for l in b.shape.outline(rot, 16) {
            lines.push((b.index, l.into_iter().map(|p| p + s.pos).collect()));
        }
    }
    let npts: usize = lines.iter().map(|l| l.1.len()).sum();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# vtk DataFile Version 3.0\ngrains bodies step {step} time {time:e}\nASCII\nDATASET POLYDATA\nPOINTS {npts} double"
    );
    for (_, l) in &lines {
        for p in l {
            let _ = writeln!(out, "{:e} {:e} 0", p.x, p.y);
        }
    }
    let size: usize = lines.iter().map(|l| l.1.len() + 2).sum();
    let _ = writeln!(out, "LINES {} {size}", lines.len());
    let mut k = 0;
    for (_, l) in &lines {
        let _ = write!(out, "{}", l.len() + 1);
        for q in 0..l.len() {
            let _ = write!(out, " {}", k + q);
        }
        let _ = writeln!(out, " {k}");
        k += l.len();
    }
    let _ = writeln!(
        out,
        "CELL_DATA {}\nSCALARS body int 1\nLOOKUP_TABLE default",
        lines.len()
    );
    for (i, _) in &lines {
        let _ = writeln!(out, "{i}");
    }
    out
}

/// Write the bodies' rows and outlines (set `Observe`).
pub fn body_log_system(
    mut log: ResMut<BodyLog>,
    clock: Res<Clock>,
    contacts: Res<BodyContacts>,
    bodies: Query<(&Body, &BodyState)>,
    walls: Query<&crate::walls::WallBody>,
) {
    let step = clock.step;
    let row = step.is_multiple_of(log.every);
    let outline = log.outline_every.is_some_and(|e| step.is_multiple_of(e));
    if !row && !outline {
        return;
    }
    let mut v: Vec<(&Body, &BodyState)> = bodies.iter().collect();
    v.sort_by_key(|(b, _)| b.index);
    if row && let Some(f) = log.file.as_mut() {
        let zs: Vec<f64> = walls.iter().map(|w| w.z).collect();
        let centre = if zs.len() == 2 {
            0.5 * (zs[0] + zs[1])
        } else {
            0.0
        };
        for (b, s) in &v {
            let touching: usize = contacts.colliders[b.colliders.clone()]
                .iter()
                .map(|c| {
                    c.state
                        .iter()
                        .filter(|&&x| x != crate::broad_phase::OPEN)
                        .count()
                })
                .sum();
            f.record([
                format!("{step}"),
                format!("{:.10e}", clock.time),
                format!("{}", b.index),
                b.name.clone(),
                format!("{:.10e}", s.pos.x),
                format!("{:.10e}", s.pos.y),
                format!("{:.10e}", s.angle),
                format!("{:.10e}", s.vel.x),
                format!("{:.10e}", s.vel.y),
                format!("{:.10e}", s.omega),
                format!("{:.10e}", s.contact_force.x),
                format!("{:.10e}", s.contact_force.y),
                format!("{:.10e}", s.contact_torque),
                format!("{touching}"),
                format!("{:.10e}", s.pos.y - centre),
            ]);
        }
    }
    if outline && let Some(d) = log.dir.as_ref() {
        let name = format!("bodies_{step:010}.vtk");
        let path = d.join(crate::observe::snapshots::FRAMES_DIR).join(name);
        if let Err(e) = crate::output::write_atomic(&path, &outline_vtk(&v, clock.time, step)) {
            eprintln!("grains: cannot write {}: {e}", path.display());
        }
    }
}
