//! Fish designs: the segment table (head to tail), cross-sections and hydrodynamic coefficients.
//!
//! A design is plain data (serde, unknown keys rejected). [`crate::Model::new`] turns it into the
//! discretised model.

use serde::{Deserialize, Serialize};

use crate::Num;
use crate::error::{DesignError, check_nonneg, check_pos};

/// Role of a segment. Only [`SegmentKind::Actuator`] segments receive torque; all others are passive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SegmentKind {
    /// Passive head segment.
    Head,
    /// Actuated segment (numbered A1..An from the head).
    Actuator,
    /// Passive connection piece between actuators.
    Connection,
    /// Passive tail segment.
    Tail,
}

/// Cross-section of a segment (at its head-side end when the segment tapers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum CrossSection {
    /// Circle. Units: m.
    Circle {
        /// Diameter. Units: m.
        diameter: f64,
    },
    /// Ellipse with a vertical `height` and a lateral `width` (full axes, not semi-axes).
    /// Which axis lies in the bending plane is set by [`FishDesign::bend_plane`].
    Ellipse {
        /// Full vertical axis. Units: m.
        height: f64,
        /// Full lateral axis. Units: m.
        width: f64,
    },
}

/// Orientation of elliptic sections relative to the (horizontal) swimming plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BendPlane {
    /// `width` is lateral (in the swimming plane), `height` vertical:
    /// `I = pi*a*b^3/4` with a = height/2, b = width/2 (the lab fish, `docs/design/model.md` section 2.5).
    #[default]
    WidthLateral,
    /// The ellipse is turned by 90 degrees: `height` is lateral, `width` vertical.
    HeightLateral,
}

/// Section properties used by the model. All derived from a [`CrossSection`] and [`BendPlane`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionProps {
    /// Area. Units: m^2.
    pub area: f64,
    /// In-plane (lateral bending) second moment of area. Units: m^4.
    pub second_moment: f64,
    /// Projected height seen by lateral flow (vertical extent). Units: m.
    pub height: f64,
    /// Wetted perimeter (Ramanujan's formula for ellipses). Units: m.
    pub perimeter: f64,
}

impl CrossSection {
    /// Section properties with every dimension scaled by `scale` (taper).
    pub fn props(&self, plane: BendPlane, scale: f64) -> SectionProps {
        self.props_scaled(plane, scale, 1.0)
    }

    /// Section properties with every dimension scaled by `scale` and the lateral (in-plane)
    /// dimension additionally scaled by `lateral` (a laterally flattened fin). A circle with
    /// `lateral != 1` becomes an ellipse.
    pub fn props_scaled(&self, plane: BendPlane, scale: f64, lateral: f64) -> SectionProps {
        use std::f64::consts::PI;
        let this = match *self {
            CrossSection::Circle { diameter } if lateral != 1.0 => CrossSection::Ellipse {
                height: diameter,
                width: diameter,
            },
            other => other,
        };
        let plane = if matches!(self, CrossSection::Circle { .. }) {
            BendPlane::WidthLateral
        } else {
            plane
        };
        match this {
            CrossSection::Circle { diameter } => {
                let d = diameter * scale;
                SectionProps {
                    area: PI * d * d / 4.0,
                    second_moment: PI * d.powi(4) / 64.0,
                    height: d,
                    perimeter: PI * d,
                }
            }
            CrossSection::Ellipse { height, width } => {
                let (v, l) = match plane {
                    BendPlane::WidthLateral => (height, width),
                    BendPlane::HeightLateral => (width, height),
                };
                let a = 0.5 * v * scale; // vertical semi-axis
                let b = 0.5 * l * scale * lateral; // lateral semi-axis
                let perim = PI * (3.0 * (a + b) - ((3.0 * a + b) * (a + 3.0 * b)).sqrt());
                SectionProps {
                    area: PI * a * b,
                    second_moment: PI * a * b.powi(3) / 4.0,
                    height: 2.0 * a,
                    perimeter: perim,
                }
            }
        }
    }
}

/// One segment of the fish, head to tail.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Role of the segment.
    pub kind: SegmentKind,
    /// Length along the body. Units: m.
    pub length: f64,
    /// Number of beam elements (>= 1).
    pub elements: usize,
    /// Young's modulus. Units: Pa.
    pub youngs_modulus: f64,
    /// Body density. Units: kg/m^3.
    pub density: f64,
    /// Cross-section at the head-side end.
    pub section: CrossSection,
    /// Optional linear taper: ratio of the tail-side to the head-side section dimensions
    /// (e.g. 0.3 = the section shrinks linearly to 30 % at the segment's tail end).
    /// Element properties are taken at the element midpoint. Units: dimensionless.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub taper: Option<f64>,
    /// Optional linear taper of the lateral (in-plane) dimension only: ratio of the tail-side
    /// to the head-side lateral width, the vertical height being kept (a laterally flattened
    /// fin). Combines with `taper`. Units: dimensionless.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lateral_taper: Option<f64>,
}

impl Segment {
    /// Dimension scale factor at the fraction `xi` (0 = head-side end, 1 = tail-side end).
    pub fn scale_at(&self, xi: f64) -> f64 {
        match self.taper {
            Some(r) => 1.0 + (r - 1.0) * xi,
            None => 1.0,
        }
    }

    /// Extra lateral scale factor at the fraction `xi` (see `lateral_taper`).
    pub fn lateral_scale_at(&self, xi: f64) -> f64 {
        match self.lateral_taper {
            Some(r) => 1.0 + (r - 1.0) * xi,
            None => 1.0,
        }
    }

    /// Section properties at the fraction `xi` along the segment, with both tapers applied.
    pub fn props_at(&self, plane: BendPlane, xi: f64) -> SectionProps {
        self.section
            .props_scaled(plane, self.scale_at(xi), self.lateral_scale_at(xi))
    }
}

/// Largest `hydro.water_density` a design may give. Units: kg/m^3.
pub const MAX_WATER_DENSITY: f64 = 20_000.0;

/// The range of a segment's `density`: from a tenth of air's (below the lightest aerogels, about
/// 1 kg/m^3 with their air) to above osmium's 22 590, the densest material. Units: kg/m^3. A
/// density of 1e-300 passed the positive check and failed in the model's stability analysis as
/// `segments = omega_max = 0`, naming neither the density nor the segment.
pub const DENSITY_RANGE: (f64, f64) = (0.1, 25_000.0);

/// Smallest `youngs_modulus` of a segment: below the softest gels (about 10 Pa), and a
/// fraction of the water pressure a swimming fish feels. Units: Pa. `1e-300` passed the
/// positive check and ran, without a word, as a limp actuator the same as 1 Pa (sweep 13).
pub const MIN_YOUNGS_MODULUS: f64 = 1.0;

/// Largest drag, friction or added-mass coefficient a design may give: a hundred times the
/// largest any body of this kind has. Units: dimensionless.
pub const MAX_HYDRO_COEFFICIENT: f64 = 100.0;

/// Largest `structural_damping` a design may give. Units: s. At 0.1 s the first free–free
/// bending mode of the paper fish (2.75 Hz) has the damping ratio 0.86; beyond it the body's
/// bending is overdamped and the beam is no longer an elastic swimmer, and the explicit
/// stepper's damped stability limit needs ever more sub-steps.
pub const MAX_STRUCTURAL_DAMPING: f64 = 0.1;

/// Hydrodynamic coefficients and the switch of every term (`docs/design/model.md` section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HydroParams {
    /// Water density. Units: kg/m^3.
    pub water_density: f64,
    /// Normal (pressure) drag coefficient on the projected height. Units: dimensionless.
    pub c_d: f64,
    /// Tangential skin-friction coefficient on the wetted perimeter. Units: dimensionless.
    pub c_f: f64,
    /// Lateral added-mass coefficient. Units: dimensionless.
    pub c_a: f64,
    /// Quadratic normal drag on/off.
    pub drag_normal: bool,
    /// Quadratic tangential friction on/off.
    pub drag_tangential: bool,
    /// Lateral added mass (in the nodal mass matrix) on/off.
    pub added_mass: bool,
    /// Lighthill slice ("gyroscopic") terms on/off.
    pub lighthill_slice: bool,
    /// Lighthill tail end force on/off.
    pub lighthill_tail: bool,
}

impl Default for HydroParams {
    fn default() -> Self {
        HydroParams {
            water_density: 1000.0,
            c_d: 1.0,
            c_f: 0.01,
            c_a: 1.0,
            drag_normal: true,
            drag_tangential: true,
            added_mass: true,
            lighthill_slice: true,
            lighthill_tail: true,
        }
    }
}

impl HydroParams {
    /// Every hydrodynamic term switched off (a fish in vacuum).
    pub fn off() -> Self {
        HydroParams {
            drag_normal: false,
            drag_tangential: false,
            added_mass: false,
            lighthill_slice: false,
            lighthill_tail: false,
            ..HydroParams::default()
        }
    }
    /// Morison terms only (drag, friction, added mass); Lighthill slice and tail off.
    pub fn morison_only() -> Self {
        HydroParams {
            lighthill_slice: false,
            lighthill_tail: false,
            ..HydroParams::default()
        }
    }
}

/// A complete fish design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FishDesign {
    /// Free-form name.
    pub name: String,
    /// Segments from head to tail.
    pub segments: Vec<Segment>,
    /// Hydrodynamics (defaults: `docs/design/model.md` section 3, all terms on).
    #[serde(default)]
    pub hydro: HydroParams,
    /// Orientation of elliptic sections.
    #[serde(default)]
    pub bend_plane: BendPlane,
    /// Stiffness-proportional (Kelvin–Voigt) material damping coefficient beta: each flexible
    /// element's axial force and end moments gain `beta` times their rates (`N += beta*EA/l0*
    /// d(l)/dt`, `M_a += beta*(2EI/l0)(2 d(theta_a)/dt + d(theta_b)/dt)`, ...), i.e. a damping
    /// matrix `beta*K` in the co-rotated frame. It gives mode k the damping ratio
    /// `beta*omega_k/2`: a light touch on the swimming modes (1e-3 at 1 Hz for the preset
    /// value) and strong on the stiff nodal-rotation modes that an abrupt torque change (a
    /// failing actuator) would otherwise leave ringing forever, since water barely damps them.
    /// Silicone elastomers are viscoelastic, so 0 (purely elastic) is the idealisation, not the
    /// material. Internal, so momentum is still conserved. Units: s.
    #[serde(default)]
    pub structural_damping: f64,
}

/// Structural damping of the presets (see [`FishDesign::structural_damping`]). Units: s.
pub const PRESET_STRUCTURAL_DAMPING: f64 = 1.0e-4;

const PRESETS: &[&str] = &["paper-sim-5", "ucsd-3"];

impl FishDesign {
    /// Names accepted by [`FishDesign::preset`].
    pub fn preset_names() -> &'static [&'static str] {
        PRESETS
    }

    /// A built-in design.
    ///
    /// * `paper-sim-5`: L = 1 m, circle d = 0.1 m, five 0.2 m actuators with 4 elements each,
    ///   E = 1e6 Pa, rho = 1000 kg/m^3.
    /// * `ucsd-3`: the laboratory fish of `docs/design/experiment.md` (L = 0.506 m, 28 elements). Passive
    ///   segments are 1e12 Pa (treated as rigid bodies by [`crate::Model`]). The 0.15 m tail
    ///   keeps the 66 mm height and its 40 mm width tapers linearly to 30 % (12 mm) at the tip,
    ///   a laterally flattened fin (our choice; the real tail shape is not specified). Lighthill's
    ///   tail thrust scales with the trailing-edge added mass, i.e. with the height squared,
    ///   so a uniform taper of both axes would remove most of the thrust.
    pub fn preset(name: &str) -> Result<FishDesign, DesignError> {
        match name {
            "paper-sim-5" => {
                let seg = Segment {
                    kind: SegmentKind::Actuator,
                    length: 0.2,
                    elements: 4,
                    youngs_modulus: 1e6,
                    density: 1000.0,
                    section: CrossSection::Circle { diameter: 0.1 },
                    taper: None,
                    lateral_taper: None,
                };
                Ok(FishDesign {
                    name: name.into(),
                    segments: vec![seg; 5],
                    hydro: HydroParams::default(),
                    bend_plane: BendPlane::WidthLateral,
                    structural_damping: PRESET_STRUCTURAL_DAMPING,
                })
            }
            "ucsd-3" => {
                let section = CrossSection::Ellipse {
                    height: 0.066,
                    width: 0.040,
                };
                let mk = |kind, length, e: f64, lateral_taper| Segment {
                    kind,
                    length,
                    elements: 4,
                    youngs_modulus: e,
                    density: 1000.0,
                    section,
                    taper: None,
                    lateral_taper,
                };
                use SegmentKind::*;
                Ok(FishDesign {
                    name: name.into(),
                    segments: vec![
                        mk(Head, 0.04, 1e12, None),
                        mk(Actuator, 0.092, 1e6 * 1.14096, None),
                        mk(Connection, 0.02, 1e12, None),
                        mk(Actuator, 0.092, 1e6 * 0.0121, None),
                        mk(Connection, 0.02, 1e12, None),
                        mk(Actuator, 0.092, 1e6 * 0.9934, None),
                        mk(Tail, 0.15, 1e12, Some(0.3)),
                    ],
                    hydro: HydroParams::default(),
                    bend_plane: BendPlane::WidthLateral,
                    structural_damping: PRESET_STRUCTURAL_DAMPING,
                })
            }
            _ => Err(DesignError::UnknownPreset {
                name: name.into(),
                known: PRESETS.join(", "),
            }),
        }
    }

    /// The same design with every segment's element count set to `k`.
    pub fn with_elements_per_segment(mut self, k: usize) -> FishDesign {
        for s in &mut self.segments {
            s.elements = k;
        }
        self
    }

    /// Checks every field; the error names the field path (e.g. `segments[2].length`) and value.
    pub fn validate(&self) -> Result<(), DesignError> {
        if self.segments.is_empty() {
            return Err(DesignError::NoSegments);
        }
        for (i, s) in self.segments.iter().enumerate() {
            check_pos(|| format!("segments[{i}].length"), s.length)?;
            if s.elements == 0 || s.elements > 100_000 {
                return Err(DesignError::InvalidValue {
                    field: format!("segments[{i}].elements"),
                    value: s.elements.to_string(),
                    reason: "must be between 1 and 100000".into(),
                });
            }
            check_pos(|| format!("segments[{i}].youngs_modulus"), s.youngs_modulus)?;
            if s.youngs_modulus < MIN_YOUNGS_MODULUS {
                return Err(DesignError::InvalidValue {
                    field: format!("segments[{i}].youngs_modulus"),
                    value: Num(s.youngs_modulus).to_string(),
                    reason: format!(
                        "must be at least {MIN_YOUNGS_MODULUS} Pa: softer than any gel (silicone \
                         rubber is about 1e6)"
                    ),
                });
            }
            check_pos(|| format!("segments[{i}].density"), s.density)?;
            let (lo, hi) = DENSITY_RANGE;
            if !(lo..=hi).contains(&s.density) {
                return Err(DesignError::InvalidValue {
                    field: format!("segments[{i}].density"),
                    value: Num(s.density).to_string(),
                    reason: format!(
                        "must lie in [{lo}, {hi}] kg/m^3: a tenth of air's to above osmium's, \
                         the densest material (silicone is about 1100)"
                    ),
                });
            }
            match s.section {
                CrossSection::Circle { diameter } => {
                    check_pos(|| format!("segments[{i}].section.diameter"), diameter)?
                }
                CrossSection::Ellipse { height, width } => {
                    check_pos(|| format!("segments[{i}].section.height"), height)?;
                    check_pos(|| format!("segments[{i}].section.width"), width)?;
                }
            }
            if let Some(t) = s.taper {
                check_pos(|| format!("segments[{i}].taper"), t)?;
            }
            if let Some(t) = s.lateral_taper {
                check_pos(|| format!("segments[{i}].lateral_taper"), t)?;
            }
            // Finite positive inputs can still overflow or underflow an element (a 1e300 m
            // diameter has an infinite second moment, a 1e300 m segment no stiffness): such a
            // design failed later under `gait.preset` or `filter_model`, naming neither the fish
            // nor the segment.
            let le = s.length / s.elements as f64;
            for xi in [0.0, 1.0] {
                let p = s.props_at(self.bend_plane, xi);
                let e = s.youngs_modulus;
                for (what, inputs, v) in [
                    (
                        "element bending stiffness E I / l^3",
                        format!(
                            "E = {} Pa, I = {} m^4, l = {} m",
                            Num(e),
                            Num(p.second_moment),
                            Num(le)
                        ),
                        e * p.second_moment / (le * le * le),
                    ),
                    (
                        "element mass rho A l",
                        format!(
                            "rho = {} kg/m^3, A = {} m^2, l = {} m",
                            Num(s.density),
                            Num(p.area),
                            Num(le)
                        ),
                        s.density * p.area * le,
                    ),
                ] {
                    if !(v.is_finite() && v > 0.0) {
                        // The quantity in the field: `segments[0] = 0e0` named no value of the
                        // file and read as if the segment itself were zero.
                        return Err(DesignError::InvalidValue {
                            field: format!(
                                "segments[{i}]: its {what} at the {} end",
                                if xi == 0.0 { "head-side" } else { "tail-side" }
                            ),
                            value: Num(v).to_string(),
                            reason: format!(
                                "not a finite positive number ({inputs}): a dimension or \
                                 material property is out of range"
                            ),
                        });
                    }
                }
            }
        }
        if self.n_actuators() == 0 {
            return Err(DesignError::NoActuator);
        }
        let h = &self.hydro;
        check_pos(|| "hydro.water_density".into(), h.water_density)?;
        check_nonneg(|| "hydro.c_d".into(), h.c_d)?;
        check_nonneg(|| "hydro.c_f".into(), h.c_f)?;
        check_nonneg(|| "hydro.c_a".into(), h.c_a)?;
        // Physical ceilings (the sweep of 2026-12-24: 1e300 passed here and blew the truth up
        // at run time, exit 1 rather than a refused input).
        for (field, v, max, why) in [
            (
                "hydro.water_density",
                h.water_density,
                MAX_WATER_DENSITY,
                "the densest liquid, mercury, is 13 534 kg/m^3",
            ),
            (
                "hydro.c_d",
                h.c_d,
                MAX_HYDRO_COEFFICIENT,
                "a bluff body's drag coefficient is of order 1 (a flat plate's is 2)",
            ),
            (
                "hydro.c_f",
                h.c_f,
                MAX_HYDRO_COEFFICIENT,
                "a skin-friction coefficient is of order 0.01",
            ),
            (
                "hydro.c_a",
                h.c_a,
                MAX_HYDRO_COEFFICIENT,
                "a cylinder's added-mass coefficient is 1",
            ),
        ] {
            if v > max {
                return Err(DesignError::InvalidValue {
                    field: field.into(),
                    value: Num(v).to_string(),
                    reason: format!("must be at most {max}: {why}"),
                });
            }
        }
        check_nonneg(|| "structural_damping".into(), self.structural_damping)?;
        if self.structural_damping > MAX_STRUCTURAL_DAMPING {
            return Err(DesignError::InvalidValue {
                field: "structural_damping".into(),
                value: Num(self.structural_damping).to_string(),
                reason: format!(
                    "must be at most {MAX_STRUCTURAL_DAMPING} s: the bending modes would be \
                     overdamped"
                ),
            });
        }
        Ok(())
    }

    /// Number of actuator segments.
    pub fn n_actuators(&self) -> usize {
        self.segments
            .iter()
            .filter(|s| s.kind == SegmentKind::Actuator)
            .count()
    }

    /// Total body length. Units: m.
    pub fn length(&self) -> f64 {
        self.segments.iter().map(|s| s.length).sum()
    }

    /// Indices (into `segments`) of the actuator segments, head to tail.
    pub fn actuator_segments(&self) -> Vec<usize> {
        self.segments
            .iter()
            .enumerate()
            .filter(|(_, s)| s.kind == SegmentKind::Actuator)
            .map(|(i, _)| i)
            .collect()
    }

    /// Bending stiffness compliance integral `int ds/EI` over actuator `k` (0-based), so that a
    /// constant moment u bends it by `u * compliance`. Units: 1/(N*m).
    pub fn actuator_compliance(&self, k: usize) -> Option<f64> {
        let idx = *self.actuator_segments().get(k)?;
        let s = &self.segments[idx];
        let n = s.elements.max(1);
        let le = s.length / n as f64;
        let mut c = 0.0;
        for e in 0..n {
            let xi = (e as f64 + 0.5) / n as f64;
            let p = s.props_at(self.bend_plane, xi);
            c += le / (s.youngs_modulus * p.second_moment);
        }
        Some(c)
    }
}
