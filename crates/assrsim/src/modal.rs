//! Normal modes of the model linearised about a state, with a preallocated workspace, so that
//! an estimator can recompute them every sample without allocating (the replay's modal
//! covariance reset does).
//!
//! `K x = w^2 M x` with the tangent stiffness `K` at the state and the lumped mass `M` (wet:
//! with the lateral added mass). With `M = L L^T` the problem becomes the symmetric
//! `A y = w^2 y`, `A = L^-1 K L^-T`, `x = L^-T y`, so the shapes come out M-orthonormal.

use std::f64::consts::PI;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Mat, MatRef, Par};

use crate::model::{Model, State, StiffnessScratch};

/// Rigid-body modes of a free body in the plane (x, y, heading), the first three of every
/// [`ModalAnalysis::frequencies`] (at frequency 0).
pub const RIGID_BODY_MODES: usize = 3;

/// The modal analysis of one [`Model`]: buffers for `K`, `M`, the eigen-solve and the sorted
/// result. Build once per model, call [`ModalAnalysis::compute`] as often as needed.
pub struct ModalAnalysis {
    n: usize,
    scratch: StiffnessScratch,
    k: Mat<f64>,
    m: Mat<f64>,
    a: Mat<f64>,
    u: Mat<f64>,
    eig: Mat<f64>,
    order: Vec<usize>,
    freqs: Vec<f64>,
    shapes: Mat<f64>,
    mem: MemBuffer,
}

/// Why [`ModalAnalysis::compute`] failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ModalError {
    /// The state does not belong to the model (wrong `q` or `v` length).
    #[error("state has {got} coordinates, the model {expected}")]
    Dimension {
        /// `Model::n_dof`.
        expected: usize,
        /// Length of the state's `q`.
        got: usize,
    },
    /// The mass matrix is not positive definite (a massless node or a non-finite state).
    #[error("the mass matrix is not positive definite")]
    Mass,
    /// The eigen-solver did not converge (non-finite stiffness).
    #[error("the eigen-solver did not converge")]
    Eigen,
}

impl ModalAnalysis {
    /// Buffers for `model` (allocates; nothing later does).
    pub fn new(model: &Model) -> ModalAnalysis {
        let n = model.n_dof();
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default()),
            evd::self_adjoint_evd_scratch::<f64>(
                n,
                ComputeEigenvectors::Yes,
                Par::Seq,
                Default::default(),
            ),
        ]);
        ModalAnalysis {
            n,
            scratch: StiffnessScratch::new(model),
            k: Mat::zeros(n, n),
            m: Mat::zeros(n, n),
            a: Mat::zeros(n, n),
            u: Mat::zeros(n, n),
            eig: Mat::zeros(n, 1),
            order: (0..n).collect(),
            freqs: vec![0.0; n],
            shapes: Mat::zeros(n, n),
            mem: MemBuffer::new(req),
        }
    }

    /// Modes of `model` about `state` (wet when `added`): afterwards
    /// [`ModalAnalysis::frequencies`] holds them ascending and [`ModalAnalysis::shapes`] the
    /// matching M-orthonormal columns. A negative eigenvalue (a compressive geometric
    /// stiffness) gives frequency 0. Does not allocate.
    pub fn compute(&mut self, model: &Model, state: &State, added: bool) -> Result<(), ModalError> {
        let n = self.n;
        if state.q.len() != n || state.v.len() != n {
            return Err(ModalError::Dimension {
                expected: n,
                got: state.q.len(),
            });
        }
        model.stiffness_into(state, &mut self.scratch, &mut self.k);
        model.mass_into(state, added, &mut self.m);
        let stack = MemStack::new(&mut self.mem);
        llt::factor::cholesky_in_place(
            self.m.as_mut(),
            Default::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|_| ModalError::Mass)?;
        let l = self.m.as_ref();
        // X = L^-1 K, then A = X L^-T = (L^-1 X^T)^T, symmetrised.
        solve_lower_triangular_in_place(l, self.k.as_mut(), Par::Seq);
        self.a.copy_from(self.k.transpose());
        solve_lower_triangular_in_place(l, self.a.as_mut(), Par::Seq);
        for j in 0..n {
            for i in 0..j {
                let s = 0.5 * (self.a[(i, j)] + self.a[(j, i)]);
                self.a[(i, j)] = s;
                self.a[(j, i)] = s;
            }
        }
        evd::self_adjoint_evd(
            self.a.as_ref(),
            self.eig.as_mut().col_mut(0).as_diagonal_mut(),
            Some(self.u.as_mut()),
            Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|_| ModalError::Eigen)?;
        // x = L^-T y
        solve_upper_triangular_in_place(l.transpose(), self.u.as_mut(), Par::Seq);
        let eig = &self.eig;
        for (i, o) in self.order.iter_mut().enumerate() {
            *o = i;
        }
        // insertion sort of the indices: allocation-free, and n is small
        for i in 1..n {
            let mut j = i;
            while j > 0 && eig[(self.order[j - 1], 0)] > eig[(self.order[j], 0)] {
                self.order.swap(j - 1, j);
                j -= 1;
            }
        }
        for (c, &src) in self.order.iter().enumerate() {
            self.freqs[c] = eig[(src, 0)].max(0.0).sqrt() / (2.0 * PI);
            self.shapes.col_mut(c).copy_from(self.u.col(src));
        }
        if self.freqs.iter().any(|f| !f.is_finite()) {
            return Err(ModalError::Eigen);
        }
        Ok(())
    }

    /// Frequencies of the last [`ModalAnalysis::compute`], ascending. Units: Hz.
    pub fn frequencies(&self) -> &[f64] {
        &self.freqs
    }

    /// The stiffness-proportional damping coefficient beta that gives the `k`-th flexible mode
    /// (1 = the first above the three rigid-body modes of a free planar body) of the last
    /// [`ModalAnalysis::compute`] the damping ratio `zeta`: `beta * omega_k / 2 = zeta`
    /// ([`crate::FishDesign::structural_damping`]). None when there is no such mode, or its
    /// frequency is 0. Units: s.
    pub fn stiffness_damping_for(&self, k: usize, zeta: f64) -> Option<f64> {
        let f = *self.freqs.get(RIGID_BODY_MODES + k.checked_sub(1)?)?;
        (f > 0.0).then(|| 2.0 * zeta / (2.0 * PI * f))
    }

    /// Mode shapes of the last [`ModalAnalysis::compute`] as columns (`n_dof` rows, the
    /// generalized-coordinate layout), M-orthonormal. Units: DOF units (m, m, rad per body) per
    /// sqrt(kg).
    pub fn shapes(&self) -> MatRef<'_, f64> {
        self.shapes.as_ref()
    }
}
