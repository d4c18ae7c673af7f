//! assrsim: a planar co-rotational FEM model of a free-floating soft eel with nonlinear
//! hydrodynamics (see `shared/design/model.md`).
