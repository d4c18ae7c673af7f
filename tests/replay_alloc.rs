//! The per-sample modal covariance reset of `reach replay` (embedded ucsd-3 scenario, modal
//! sigma points) allocates nothing once its workspace exists. This binary installs a counting
//! global allocator, so it holds only this test.
#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{assert_counting, counted};

use reach::replay::CovarianceReset;
use reach::run::Reach;
use reach::scenario::Scenario;

#[test]
fn modal_reset_allocates_nothing() {
    let sc = Scenario::from_toml(reach::lab::UCSD3_SCENARIO, "ucsd-3").unwrap();
    assert!(sc.filter.modal_sigma_points && sc.filter.reset_modes_below_hz.is_some());
    let mut reach = Reach::new(&sc).unwrap();
    let mut resets = CovarianceReset::new(&reach);
    // One filter step so the reset starts from a posterior, and one reset outside the count.
    let n = sc.n_actuators();
    reach
        .step(0.0, sc.dt, &vec![0.0; n], &vec![true; n])
        .unwrap();
    resets.reset(&mut reach, &sc).unwrap();
    let before = reach.ukf.covariance().to_owned();
    // The reset gave the soft mode its variance (not only the health block).
    let off = reach.model.health_offset();
    let body_var: f64 = (0..off).map(|i| before[(i, i)]).sum();
    assert!(
        body_var > 1e-8,
        "no modal variance in the body block ({body_var:e})"
    );

    assert_counting();
    let c = counted(|| {
        for _ in 0..5 {
            resets.reset(&mut reach, &sc).unwrap();
        }
    });
    assert_eq!(c, 0, "5 modal resets allocated {c} times");
    // Same estimate, same reset: the same covariance (deterministic).
    let after = reach.ukf.covariance();
    for j in 0..after.ncols() {
        for i in 0..after.nrows() {
            assert_eq!(
                after[(i, j)].to_bits(),
                before[(i, j)].to_bits(),
                "P[{i},{j}]"
            );
        }
    }
}
