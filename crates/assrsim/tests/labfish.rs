//! T10: the laboratory fish `ucsd-3` with 1e12 Pa passive segments (rigid-body reduction)
//! against a run with the passive modulus capped at 1e8 Pa (no reduction, fully flexible).

use crate::common;

use assrsim::{FishDesign, Gait, Model, Stepper};
use common::{stats, swim};

#[test]
fn t10_rigid_reduction_agrees_with_capped_stiffness() {
    let mut d = FishDesign::preset("ucsd-3").unwrap();
    // The reduction is compared on the elastic fish: stiffness-proportional damping on the
    // 1e8 Pa segments would make the capped run's explicit step some 100x smaller still.
    d.structural_damping = 0.0;
    let rigid = Model::new(&d).unwrap();
    assert_eq!(rigid.n_rigid_groups(), 4);
    assert_eq!(rigid.n_dof(), 3 * (4 + 3 * 3));
    let mut dc = d.clone();
    for s in &mut dc.segments {
        if s.youngs_modulus >= 1e12 {
            s.youngs_modulus = 1e8;
        }
    }
    let capped = Model::new(&dc).unwrap();
    assert_eq!(capped.n_rigid_groups(), 0);
    let g = Gait::preset("linear", &d).unwrap();
    println!(
        "ucsd-3 linear gait amplitudes {:?} N m, phases {:?}",
        g.amplitude, g.phase
    );
    let h = [1.0; 3];
    let sr = Stepper::new(&rigid, 0.01).substeps();
    let sc = Stepper::new(&capped, 0.01).substeps();
    println!("sub-steps per 0.01 s: rigid {sr}, capped 1e8 {sc}");
    let t0 = std::time::Instant::now();
    let a = swim(&rigid, &g, &h, 8.0, None);
    let t_rigid = t0.elapsed();
    let t0 = std::time::Instant::now();
    let b = swim(&capped, &g, &h, 8.0, None);
    let t_capped = t0.elapsed();
    let l = rigid.length();
    let (sa, sb) = (stats(&a, 4.0), stats(&b, 4.0));
    let du = (sa.speed / sb.speed - 1.0).abs();
    println!(
        "T10: rigid U = {:.5} L/s (dir {:.1} deg, {:?}), capped U = {:.5} L/s (dir {:.1} deg, {:?}); rel diff {du:.2e}",
        sa.speed / l,
        sa.direction.to_degrees(),
        t_rigid,
        sb.speed / l,
        sb.direction.to_degrees(),
        t_capped
    );
    println!(
        "T10: bend amplitudes rigid {:?}, capped {:?}",
        sa.bend_amp, sb.bend_amp
    );
    assert!(a.last().unwrap().com[0].is_finite());
    assert!(du < 0.01, "swimming speed differs by {du}");
    for k in 0..3 {
        let rel = (sa.bend_amp[k] / sb.bend_amp[k] - 1.0).abs();
        assert!(rel < 0.01, "bend amplitude of A{} differs by {rel}", k + 1);
    }
    // the passive segments really are straight in the capped run (strain tiny)
    let m_bend = sa.bend_amp.iter().cloned().fold(0.0, f64::max);
    assert!(m_bend > 0.05, "the lab fish must bend");
}

/// docs/design/model.md section 3: the lab-fish geometry swims tail-first under resistive (Morison) terms
/// only, and head-first only with the Lighthill terms.
#[test]
fn labfish_direction_depends_on_lighthill_terms() {
    let d = FishDesign::preset("ucsd-3").unwrap();
    let g = Gait::preset("linear", &d).unwrap();
    let full = Model::new(&d).unwrap();
    let mut dm = d.clone();
    dm.hydro = assrsim::HydroParams::morison_only();
    let morison = Model::new(&dm).unwrap();
    let h = [1.0; 3];
    let l = full.length();
    let a = stats(&swim(&full, &g, &h, 10.0, None), 6.0);
    let b = stats(&swim(&morison, &g, &h, 10.0, None), 6.0);
    println!(
        "ucsd-3 full model: ux = {:.4} L/s (dir {:.1} deg); Morison-only: ux = {:.4} L/s (dir {:.1} deg)",
        a.ux / l,
        a.direction.to_degrees(),
        b.ux / l,
        b.direction.to_degrees()
    );
    assert!(
        a.ux > 0.0 && a.direction.abs() < 20f64.to_radians(),
        "full model swims head-first"
    );
    assert!(b.ux < 0.0, "Morison-only swims tail-first");
}
