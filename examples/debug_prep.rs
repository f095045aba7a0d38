use grains::*;
fn main() {
    let src = std::fs::read_to_string(std::env::args().nth(1).unwrap()).unwrap();
    let l = LoadedScenario::from_str(&src, "x").unwrap();
    let mut sim = Simulation::new(&l, &SimOptions { threads: 1, ..Default::default() }).unwrap();
    for k in 0..400 {
        sim.steps(500);
        let (b, t) = sim.walls().unwrap();
        let st = sim.store();
        let zmax = (0..st.len()).filter(|&i| st.body[i]==0).map(|i| st.pos[i].y).fold(f64::MIN, f64::max);
        let ntop = st.wall_slots[1].len();
        if k % 10 == 0 { println!("{k} zb={:.4} zt={:.4} vz={:.4} ftop={:?} fbot={:?} zmax_free={:.3} ntop={ntop} ke={:?}", b.z, t.z, t.vz, t.force, b.force, zmax, st.kinetic_energy()); }
    }
}
