//! The dry `paper-sim-5` rod on the linear gait, for comparisons with other simulators
//! (`benches/pyelastica/compare.sh`): prints one JSON line with the rod, the gait and the cost.
//!
//! ```text
//! cargo run --release -p assrsim --example dry_rod -- <elements per segment> [lumped|corrected] [explicit|implicit]
//! ```
//!
//! `implicit` steps with [`ImplicitTrajectory`] (a few Bathe steps per output step, cost
//! linear in the mesh) instead of the explicit reference.
//!
//! The cost is wall time per simulated second of a 30 s trajectory at the 0.01 s output step,
//! repeated for at least 1 s of wall time (one run of a 10-element rod is too short to time).

use assrsim::{
    CrossSection, EndMass, FishDesign, Gait, HydroParams, ImplicitTrajectory, Model, ModelOptions,
    Stepper, TrajectorySettings,
};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let k: usize = match args.first().map(|a| a.parse()) {
        Some(Ok(k)) if k > 0 => k,
        _ => {
            eprintln!(
                "usage: dry_rod <elements per segment, >= 1> [lumped|corrected] [explicit|implicit]"
            );
            std::process::exit(2);
        }
    };
    let end_mass = match args.get(1).map(String::as_str) {
        None | Some("lumped") => EndMass::Lumped,
        Some("corrected") => EndMass::Corrected,
        Some(other) => {
            eprintln!("dry_rod: end mass must be lumped or corrected, not {other:?}");
            std::process::exit(2);
        }
    };
    let implicit = match args.get(2).map(String::as_str) {
        None | Some("explicit") => false,
        Some("implicit") => true,
        Some(other) => {
            eprintln!("dry_rod: the integrator must be explicit or implicit, not {other:?}");
            std::process::exit(2);
        }
    };
    let mut design = FishDesign::preset("paper-sim-5")
        .expect("preset")
        .with_elements_per_segment(k);
    design.hydro = HydroParams::off();
    let opts = ModelOptions {
        end_mass,
        ..ModelOptions::default()
    };
    let model = Model::with_options(&design, opts).expect("model");
    let gait = Gait::preset("linear", model.design()).expect("gait");
    let health = vec![1.0; model.n_actuators()];
    let dt = 0.01;
    let steps = 3_000u32;
    let mut stepper = Stepper::new(&model, dt);
    let mut trajectory = ImplicitTrajectory::new(&model, dt, TrajectorySettings::default());
    let (start, mut reps) = (Instant::now(), 0u32);
    let mut state = model.initial_state();
    while reps == 0 || start.elapsed().as_secs_f64() < 1.0 {
        state.clone_from(&model.initial_state());
        stepper.invalidate();
        trajectory.invalidate();
        for s in 0..steps {
            let t = f64::from(s) * dt;
            if implicit {
                trajectory.step(&model, &gait, &health, &mut state, t);
            } else {
                stepper.step(&model, &gait, &health, &mut state, t);
            }
        }
        reps += 1;
    }
    let substeps = if implicit {
        trajectory.substeps()
    } else {
        stepper.substeps()
    };
    let wall = start.elapsed().as_secs_f64();
    let sim = f64::from(reps * steps) * dt;
    let f = model.natural_frequencies(false);
    // The segments' bend angles at the end, to check that another simulator's rod moves alike.
    let mut bends = vec![0.0; model.n_actuators()];
    model.bends(&state, &mut bends);
    let seg = &design.segments[0];
    let radius = match seg.section {
        CrossSection::Circle { diameter } => 0.5 * diameter,
        _ => f64::NAN,
    };
    println!(
        "{{\"elements\": {}, \"end_mass\": \"{end_mass:?}\", \"integrator\": \"{}\", \"length_m\": {}, \"radius_m\": {}, \
         \"youngs_modulus_pa\": {}, \"density_kg_m3\": {}, \"structural_damping_s\": {}, \
         \"bending_hz\": [{}, {}, {}], \"substeps\": {}, \"ms_per_simulated_s\": {:.4}, \
         \"gait\": {{\"omega\": {}, \"c_a\": {}, \"c_o\": {}, \"ramp_s\": {}, \"amplitude\": {:?}, \
         \"phase\": {:?}, \"tau_offset\": {:?}}}, \"bends_at_30s_rad\": {:?}}}",
        model.n_elements(),
        if implicit { "implicit" } else { "explicit" },
        design.length(),
        radius,
        seg.youngs_modulus,
        seg.density,
        design.structural_damping,
        f[3],
        f[4],
        f[5],
        substeps,
        1e3 * wall / sim,
        gait.omega,
        gait.c_a,
        gait.c_o,
        gait.ramp_s,
        gait.amplitude,
        gait.phase,
        gait.tau_offset,
        bends,
    );
}
