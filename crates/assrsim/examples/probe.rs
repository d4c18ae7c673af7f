use assrsim::*;
fn main() {
    for name in ["paper-sim-5", "ucsd-3"] {
        for k in [4, 1] {
            let d = FishDesign::preset(name)
                .unwrap()
                .with_elements_per_segment(k);
            let m = Model::new(&d).unwrap();
            let f = m.natural_frequencies(false);
            println!(
                "{name} k={k}: ndof {} omega_max {:.1} dtcrit {:.3e} sub {:.3e} nsub {} f {:?}",
                m.n_dof(),
                m.omega_max(),
                m.critical_substep(),
                m.stable_substep(),
                Stepper::new(&m, 0.01).substeps(),
                &f[..f.len().min(8)]
            );
        }
    }
    let d = FishDesign::preset("paper-sim-5").unwrap();
    let m = Model::new(&d).unwrap();
    let g = Gait::paper_default(5);
    let h = vec![1.0; 5];
    let mut st = m.initial_state();
    let mut sp = Stepper::new(&m, 0.01);
    let t0 = std::time::Instant::now();
    let mut c6 = [0.0; 2];
    for k in 0..1000 {
        sp.step(&m, &g, &h, &mut st, k as f64 * 0.01);
        if k == 599 {
            c6 = m.center_of_mass(&st);
        }
    }
    let el = t0.elapsed();
    let c = m.center_of_mass(&st);
    println!(
        "elapsed {:?} per step {:?}, com {:?}, U over last 4s {:.4} m/s heading {:.3}",
        el,
        el / 1000,
        c,
        ((c[0] - c6[0]).hypot(c[1] - c6[1])) / 4.0,
        m.heading(&st)
    );
    println!("{:?}", sp.counters());
}
