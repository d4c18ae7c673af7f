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
        70.26117904478316,
        838.2683020080455,
        -119434.21471742225,
        -327.9230093442741,
        -757.476391767903,
        -46200.217003627346,
        89.42617048179504,
        740.1529868684703,
        -7588.779069287717,
        214.2463175714949,
        -72.87294487878856,
        -99091.503198904,
        -326.4199719928709,
        -479.188013183044,
        -62777.99947347569,
        631.0798075229271,
        300.50042391448545,
        16956.974307416247,
    ],
    // drag_normal
    [
        70.21439914677171,
        837.3767984295835,
        -119434.21471742225,
        -327.9172922231557,
        -758.0285052837878,
        -46200.217003627346,
        89.43276032799109,
        740.0908058701269,
        -7588.779069287717,
        214.2609742143151,
        -72.62873046586611,
        -99091.503198904,
        -326.63918191644973,
        -478.2525070186325,
        -62777.99947347569,
        630.6325174200615,
        301.62588462097847,
        16956.974307416247,
    ],
    // drag_tangential
    [
        70.22156800617324,
        838.2703805194402,
        -119434.21471742225,
        -327.9555569405466,
        -757.4818259605953,
        -46200.217003627346,
        89.41473502563592,
        740.1498522951279,
        -7588.779069287717,
        214.24140606881053,
        -72.87204643286358,
        -99091.503198904,
        -326.4268368908712,
        -479.188776410033,
        -62777.99947347569,
        631.0694962354598,
        300.4963259155013,
        16956.974307416247,
    ],
    // added_mass
    [
        224.20016361569628,
        506.9918148515224,
        -119434.21471742225,
        -431.4874154926907,
        -477.805061450904,
        -46200.217003627346,
        61.579332837710865,
        368.81169560661573,
        -7588.779069287717,
        208.6119652719963,
        -24.592642509941783,
        -99091.503198904,
        -389.7363777534673,
        -362.3039229777336,
        -62777.99947347569,
        647.9767059784404,
        220.21482780766203,
        16956.974307416247,
    ],
    // lighthill_slice
    [
        70.1892088125873,
        838.1914062434108,
        -119434.21471742225,
        -327.96130210385377,
        -757.3589924159422,
        -46200.217003627346,
        89.51287572774666,
        740.3599256586309,
        -7588.779069287717,
        214.1337385700282,
        -72.6624173933739,
        -99091.503198904,
        -326.52654552616985,
        -479.08657951841025,
        -62777.99947347569,
        631.1532244619486,
        300.4926498842873,
        16956.974307416247,
    ],
    // lighthill_tail
    [
        70.26117904478316,
        838.2683020080455,
        -119434.21471742225,
        -327.9230093442741,
        -757.476391767903,
        -46200.217003627346,
        89.42617048179504,
        740.1529868684703,
        -7588.779069287717,
        214.2463175714949,
        -72.87294487878856,
        -99091.503198904,
        -326.4199719928709,
        -479.188013183044,
        -62777.99947347569,
        631.456424225388,
        301.98340736766454,
        16956.974307416247,
    ],
    // full
    [
        223.87121760790032,
        506.3925923632098,
        -119434.21471742225,
        -431.6202796086507,
        -478.06227840208834,
        -46200.217003627346,
        61.65568313344895,
        368.8798510385945,
        -7588.779069287717,
        208.53605183831823,
        -24.367681100521562,
        -99091.503198904,
        -389.8143132805059,
        -361.7379543223855,
        -62777.99947347569,
        648.2309466092262,
        221.567417684238,
        16956.974307416247,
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
    let want = [138.62606601488608, 169.42805565153543, 0.2890097550878224];
    for (c, (a, b)) in imu.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs(),
            "imu component {c}: {a} against {b}"
        );
    }
    let mut bend = [0.0];
    Sensor::bend(3).output(&m, &st, &acc, &mut bend);
    assert!((bend[0] - 0.19102513156515855).abs() < 1e-14, "{}", bend[0]);
}
