//! The equations of motion against an independent evaluation of the specification's formulas
//! (`tests/python/spec_forces.py`, numpy, sharing no code with assrsim): co-rotational element
//! forces, lumped mass with the 2x2 added-mass block, Morison drag and friction at two Gauss
//! points, the Lighthill slice and tail terms, the actuator moments and the gait law with an
//! offset, on one bent, moving state of `paper-sim-5` at one element per segment, elastic.
//! Each hydrodynamic term is switched on alone, so a wrong coefficient, sign or weight in any
//! one of them shows in its own difference from the vacuum case.

use std::f64::consts::PI;

use assrsim::{FishDesign, Gait, HydroParams, Model, Sensor, State, Stepper};

/// `spec_forces.py`'s generalized accelerations (x, y, theta per node, 6 nodes) at t = 0.8 s,
/// health [1, 0.5, 1, 0, 1.2]: vacuum, then each switch of `[fish.hydro]` alone, then all.
const REFERENCE: [[f64; 18]; 7] = [
    // off
    [
        7.02611790447831623e+01,
        8.38268302008045453e+02,
        -1.19434214717422248e+05,
        -3.27923009344274078e+02,
        -7.57476391767903010e+02,
        -4.62002170036273455e+04,
        8.94261704817950402e+01,
        7.40152986868470293e+02,
        -7.58877906928771699e+03,
        2.14246317571494899e+02,
        -7.28729448787885588e+01,
        -9.90915031989039999e+04,
        -3.26419971992870899e+02,
        -4.79188013183044006e+02,
        -6.27779994734756910e+04,
        6.31079807522927126e+02,
        3.00500423914485452e+02,
        1.69569743074162470e+04,
    ],
    // drag_normal
    [
        7.02143991467717115e+01,
        8.37376798429583459e+02,
        -1.19434214717422248e+05,
        -3.27917292223155698e+02,
        -7.58028505283787808e+02,
        -4.62002170036273455e+04,
        8.94327603279910903e+01,
        7.40090805870126928e+02,
        -7.58877906928771699e+03,
        2.14260974214315098e+02,
        -7.26287304658661128e+01,
        -9.90915031989039999e+04,
        -3.26639181916449729e+02,
        -4.78252507018632514e+02,
        -6.27779994734756910e+04,
        6.30632517420061504e+02,
        3.01625884620978468e+02,
        1.69569743074162470e+04,
    ],
    // drag_tangential
    [
        7.02215680061732428e+01,
        8.38270380519440209e+02,
        -1.19434214717422248e+05,
        -3.27955556940546614e+02,
        -7.57481825960595302e+02,
        -4.62002170036273455e+04,
        8.94147350256359204e+01,
        7.40149852295127857e+02,
        -7.58877906928771699e+03,
        2.14241406068810534e+02,
        -7.28720464328635842e+01,
        -9.90915031989039999e+04,
        -3.26426836890871186e+02,
        -4.79188776410032972e+02,
        -6.27779994734756910e+04,
        6.31069496235459837e+02,
        3.00496325915501302e+02,
        1.69569743074162470e+04,
    ],
    // added_mass
    [
        2.24200163615696283e+02,
        5.06991814851522406e+02,
        -1.19434214717422248e+05,
        -4.31487415492690673e+02,
        -4.77805061450904020e+02,
        -4.62002170036273455e+04,
        6.15793328377108651e+01,
        3.68811695606615729e+02,
        -7.58877906928771699e+03,
        2.08611965271996297e+02,
        -2.45926425099417827e+01,
        -9.90915031989039999e+04,
        -3.89736377753467309e+02,
        -3.62303922977733578e+02,
        -6.27779994734756910e+04,
        6.47976705978440350e+02,
        2.20214827807662033e+02,
        1.69569743074162470e+04,
    ],
    // lighthill_slice
    [
        7.01892088125872959e+01,
        8.38191406243410825e+02,
        -1.19434214717422248e+05,
        -3.27961302103853768e+02,
        -7.57358992415942225e+02,
        -4.62002170036273455e+04,
        8.95128757277466605e+01,
        7.40359925658630914e+02,
        -7.58877906928771699e+03,
        2.14133738570028214e+02,
        -7.26624173933739002e+01,
        -9.90915031989039999e+04,
        -3.26526545526169855e+02,
        -4.79086579518410247e+02,
        -6.27779994734756910e+04,
        6.31153224461948639e+02,
        3.00492649884287289e+02,
        1.69569743074162470e+04,
    ],
    // lighthill_tail
    [
        7.02611790447831623e+01,
        8.38268302008045453e+02,
        -1.19434214717422248e+05,
        -3.27923009344274078e+02,
        -7.57476391767903010e+02,
        -4.62002170036273455e+04,
        8.94261704817950402e+01,
        7.40152986868470293e+02,
        -7.58877906928771699e+03,
        2.14246317571494899e+02,
        -7.28729448787885588e+01,
        -9.90915031989039999e+04,
        -3.26419971992870899e+02,
        -4.79188013183044006e+02,
        -6.27779994734756910e+04,
        6.31456424225387991e+02,
        3.01983407367664540e+02,
        1.69569743074162470e+04,
    ],
    // full
    [
        2.23871217607900320e+02,
        5.06392592363209815e+02,
        -1.19434214717422248e+05,
        -4.31620279608650719e+02,
        -4.78062278402088339e+02,
        -4.62002170036273455e+04,
        6.16556831334489530e+01,
        3.68879851038594495e+02,
        -7.58877906928771699e+03,
        2.08536051838318230e+02,
        -2.43676811005215619e+01,
        -9.90915031989039999e+04,
        -3.89814313280505928e+02,
        -3.61737954322385519e+02,
        -6.27779994734756910e+04,
        6.48230946609226180e+02,
        2.21567417684237995e+02,
        1.69569743074162470e+04,
    ],
];

/// The script's state: x, y, theta, vx, vy, omega of node i.
fn state(m: &Model) -> State {
    let mut st = m.initial_state();
    for i in 0..m.n_nodes() {
        let f = i as f64;
        st.q[3 * i] = -0.2 * f + 0.001 * (1.3 * f + 0.2).sin();
        st.q[3 * i + 1] = 0.05 * (2.1 * f + 0.4).sin();
        st.q[3 * i + 2] = PI + 0.3 * (1.7 * f + 0.9).sin() + 0.2;
        st.v[3 * i] = 0.3 + 0.2 * (1.1 * f).cos();
        st.v[3 * i + 1] = 0.4 * (0.9 * f + 1.0).sin();
        st.v[3 * i + 2] = 1.5 * (1.9 * f + 0.3).cos();
    }
    st
}

fn accelerations(hydro: HydroParams) -> (Model, State, Vec<f64>) {
    let mut d = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(1);
    d.structural_damping = 0.0;
    d.hydro = hydro;
    let m = Model::new(&d).unwrap();
    let mut gait = Gait::paper_default(5);
    gait.c_o = 0.3;
    gait.tau_offset = vec![-7.36; 5];
    let st = state(&m);
    let health = [1.0, 0.5, 1.0, 0.0, 1.2];
    let acc = Stepper::new(&m, 0.01)
        .accelerations(&m, &gait, &health, &st, 0.8)
        .to_vec();
    (m, st, acc)
}

#[test]
fn accelerations_match_an_independent_evaluation_of_the_specification() {
    let off = HydroParams::off();
    let cases = [
        off.clone(),
        HydroParams {
            drag_normal: true,
            ..off.clone()
        },
        HydroParams {
            drag_tangential: true,
            ..off.clone()
        },
        HydroParams {
            added_mass: true,
            ..off.clone()
        },
        HydroParams {
            lighthill_slice: true,
            ..off.clone()
        },
        HydroParams {
            lighthill_tail: true,
            ..off.clone()
        },
        HydroParams::default(),
    ];
    let vacuum = accelerations(off).2;
    for (k, (hydro, reference)) in cases.into_iter().zip(&REFERENCE).enumerate() {
        let acc = accelerations(hydro).2;
        // The vacuum case is mostly elastic (up to 1.2e5 rad/s^2), so it is compared relative
        // to its own scale, and each term by its own contribution (0.04..370 m/s^2), so that a
        // term off by a millionth of itself fails. The elastic part's round-off (2e-13 m/s^2
        // measured) is 6e-12 of the smallest term, the friction.
        let (got, want): (Vec<f64>, Vec<f64>) = if k == 0 {
            (acc.clone(), reference.to_vec())
        } else {
            (
                acc.iter().zip(&vacuum).map(|(a, v)| a - v).collect(),
                reference
                    .iter()
                    .zip(&REFERENCE[0])
                    .map(|(a, v)| a - v)
                    .collect(),
            )
        };
        let scale = want.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
        let err = got
            .iter()
            .zip(&want)
            .fold(0.0_f64, |s, (a, b)| s.max((a - b).abs()));
        eprintln!("case {k}: scale {scale:.3e}, largest difference {err:.3e}");
        assert!(scale > 0.0, "case {k}: the term contributes nothing");
        assert!(err <= 1e-8 * scale, "case {k}: {got:?}\nagainst {want:?}");
    }
}

/// The IMU and bend outputs of actuator 3 on the full model's accelerations, against the same
/// script (`docs/design/model.md` §6: the midpoint of the actuator, here its element's middle;
/// a_x towards the head, a_y to the left, w_z the mean nodal rate).
#[test]
fn imu_and_bend_outputs_match_the_independent_evaluation() {
    let (m, st, acc) = accelerations(HydroParams::default());
    let mut imu = [0.0; 3];
    Sensor::imu(3).output(&m, &st, &acc, &mut imu);
    let want = [
        1.38626066014886078e+02,
        1.69428055651535431e+02,
        2.89009755087822395e-01,
    ];
    for (c, (a, b)) in imu.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs(),
            "imu component {c}: {a} against {b}"
        );
    }
    let mut bend = [0.0];
    Sensor::bend(3).output(&m, &st, &acc, &mut bend);
    assert!(
        (bend[0] - 1.91025131565158546e-01).abs() < 1e-14,
        "{}",
        bend[0]
    );
}
