use glam::DVec2;
use grains::*;
fn main() {
    for dto in [0.02, 0.005, 0.001] {
        let src = format!("(cell: (width: 40.0), contact: (stiffness: 1e6, friction: 1e9, restitution: 0.5), time: (dt_over_tc: {dto}), observables: [])");
        let l = LoadedScenario::from_str(&src, "t").unwrap();
        let m = std::f64::consts::PI / 4.0;
        let mk = |x: f64, vx: f64, vy: f64| GrainInit { pos: DVec2::new(x, 5.0), vel: DVec2::new(vx, vy), omega: 0.0, radius: 0.5, mass: m, body: 0 };
        let g = vec![mk(10.0, 0.5, 0.1), mk(11.0005, -0.5, -0.1)];
        let mut sim = Simulation::with_grains(&l, &g, &SimOptions { threads: 1, ..Default::default() }).unwrap();
        let n = (3000.0 * 0.02 / dto) as u64;
        sim.steps(n);
        let st = sim.store();
        let (a, b) = (st.slot_of[0] as usize, st.slot_of[1] as usize);
        let gt = st.vel[a].y - st.vel[b].y + (st.omega[a] + st.omega[b]) * 0.5;
        let vn = st.vel[a].x - st.vel[b].x;
        println!("dt/tc={dto} gt={gt} vn_after={vn} pos_a={:?} pos_b={:?}", st.pos[a], st.pos[b]);
    }
}
