//! Every number the GHV-like evaluation model uses, in the spec's base units.
//!
//! This is a GHV-LIKE model, not the AFRL model: the AFRL aerodynamic and propulsion tables and
//! the vehicle's inertias are not public (DESIGN.md section 4). The forces and moments come from a
//! dimensional-derivative [`Deck`] anchored at the Table 4.5 trim and scaled with dynamic
//! pressure; the numbers are chosen (in `specs/ghv.spec`, where each cites its source) so that a
//! numerical linearisation at trim reproduces Appendix A. Nothing here has a default: the bridge
//! [`crate::spec`] fills it from the spec's `vehicle` block.

/// The spec's base unit system, as the factors the SI-only formulas (atmosphere) need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Units {
    /// Metres per base length unit (1 for `units si`, 0.3048 for `units us`).
    pub length_m: f64,
    /// Kilograms per base mass unit (1 for `units si`, 14.5939 for `units us`).
    pub mass_kg: f64,
}

impl Units {
    /// `units si`: metre, kilogram, second.
    pub const SI: Units = Units {
        length_m: 1.0,
        mass_kg: 1.0,
    };
    /// `units us`: foot, slug, second.
    pub const US: Units = Units {
        length_m: 0.3048,
        mass_kg: 14.593_902_937_206_364,
    };
}

/// The spherical rotating Earth of Sec. 4.2.1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Earth {
    /// Radius of the sphere (base length).
    pub radius: f64,
    /// Inertial rotation rate (rad/s).
    pub rotation_rate: f64,
    /// Gravitational acceleration at the surface (base length/s^2); inverse-square above it.
    pub gravity: f64,
}

/// Rigid-body inertia (4.3) with `J_xy = J_yz = 0` (symmetry, Sec. 4.2.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Roll inertia.
    pub ixx: f64,
    /// Pitch inertia.
    pub iyy: f64,
    /// Yaw inertia.
    pub izz: f64,
    /// Product of inertia (J enters (4.3) as `-J_xz` off the diagonal).
    pub ixz: f64,
}

/// The trim (anchor) condition: Table 4.5 plus the controls, in base units.
///
/// Body rates are not part of it: in steady level flight over a rotating sphere the absolute
/// rates follow from the attitude and the transport rate (4.5); Table 4.5's zero rates are the
/// rates relative to the vehicle-carried frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrimData {
    /// True airspeed.
    pub v: f64,
    /// Angle of attack (rad).
    pub alpha: f64,
    /// Sideslip (rad).
    pub beta: f64,
    /// Pitch angle (rad).
    pub theta: f64,
    /// Bank angle (rad).
    pub phi: f64,
    /// Heading (rad).
    pub psi: f64,
    /// Altitude above the sphere.
    pub h: f64,
    /// Latitude (rad).
    pub latitude: f64,
    /// Longitude (rad).
    pub longitude: f64,
    /// Elevator, aileron and rudder at trim (U of (4.9), rad): the deck's zero-order lift and
    /// pitching moment are anchored so that these, with the state above, are an equilibrium.
    pub surfaces: [f64; 3],
}

/// Second-order surface actuator of Table 4.4 / Fig. 4-10.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorData {
    /// Deflection limit (rad, symmetric).
    pub deflection_limit: f64,
    /// Rate limit (rad/s, symmetric).
    pub rate_limit: f64,
    /// Damping ratio.
    pub zeta: f64,
    /// Natural frequency (rad/s).
    pub omega_n: f64,
}

/// Columns of a [`Deck`] row: the variables a force or moment depends on.
pub const DECK_VARIABLES: [&str; 9] = [
    "0", "alpha", "beta", "p", "q", "r", "elevator", "aileron", "rudder",
];
/// Rows of a [`Deck`]: body-axis forces per unit mass and moments per unit inertia.
pub const DECK_OUTPUTS: [&str; 6] = ["X", "Y", "Z", "L", "M", "N"];

/// Column indices of [`Deck::coef`].
pub mod col {
    /// Zero-order term (value at the anchor).
    pub const ZERO: usize = 0;
    /// Angle of attack, as `alpha - alpha_trim` (rad).
    pub const ALPHA: usize = 1;
    /// Sideslip (rad).
    pub const BETA: usize = 2;
    /// Roll rate relative to the air (rad/s).
    pub const P: usize = 3;
    /// Pitch rate relative to the air (rad/s).
    pub const Q: usize = 4;
    /// Yaw rate relative to the air (rad/s).
    pub const R: usize = 5;
    /// First surface column (elevator, then aileron, rudder: U of (4.9), rad).
    pub const SURFACE0: usize = 6;
}

/// Row indices of [`Deck::coef`].
pub mod row {
    /// Body x force per unit mass.
    pub const X: usize = 0;
    /// Body y force per unit mass.
    pub const Y: usize = 1;
    /// Body z force per unit mass.
    pub const Z: usize = 2;
    /// Rolling moment per unit Ixx.
    pub const L: usize = 3;
    /// Pitching moment per unit Iyy.
    pub const M: usize = 4;
    /// Yawing moment per unit Izz.
    pub const N: usize = 5;
}

/// GHV-like aerodynamic deck: dimensional derivatives at the anchor dynamic pressure.
///
/// Row k, column j is the derivative of output k (X, Y, Z per unit mass; L, M, N per unit of the
/// principal inertia Ixx, Iyy, Izz) with respect to variable j, in the thesis's notation (e.g.
/// `coef[row::M][col::ALPHA]` is M_alpha in 1/s^2), at the anchor. Away from the anchor every term
/// is multiplied by `q_bar / q_bar_trim` (a coefficient deck `q_bar S C` with constant C), and the
/// rate terms further by `V_trim / V` (rates enter coefficients as `p b / 2V`). Rates are relative
/// to the air, which turns with the Earth. The surface columns are the vehicle's response to the
/// U of (4.9) (elevator, aileron, rudder as mixed by the allocation), scaled as a whole by the
/// surface-effectiveness uncertainty.
#[derive(Clone, Debug, PartialEq)]
pub struct Deck {
    /// 6 x 9 derivatives (rows [`DECK_OUTPUTS`], columns [`DECK_VARIABLES`]). The zero-order Z and
    /// M (lift and trim pitching moment) are not data: [`super::trim::anchor`] sets them.
    pub coef: [[f64; 9]; 6],
    /// Thrust per unit mass per unit throttle at the anchor density, along body x. Thrust scales
    /// with `rho / rho_trim` (an air-breathing engine's mass flow) and not with speed.
    pub x_throttle: f64,
}

/// All the data of the GHV-like model.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleData {
    /// Base unit system of all the numbers below.
    pub units: Units,
    /// Earth model.
    pub earth: Earth,
    /// Mass.
    pub mass: f64,
    /// Inertia.
    pub inertia: Inertia,
    /// Anchor / trim condition.
    pub trim: TrimData,
    /// Surface actuators (all four alike, Table 4.4).
    pub actuators: ActuatorData,
    /// Throttle bandwidth (rad/s, Sec. 4.5.1).
    pub throttle_omega: f64,
    /// Allocation U = M U_5 (4 x 5, row-major): U = [th, elv, ail, rud], U_5 = [th, r_elv, l_elv,
    /// r_rud, l_rud] (Sec. 4.2.2).
    pub allocation: [[f64; 5]; 4],
    /// Aerodynamic and propulsive deck.
    pub deck: Deck,
}

/// Why a [`VehicleData`] is not usable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("vehicle data: {0}")]
pub struct DataCheckError(pub String);

impl VehicleData {
    /// Check what the model divides by or takes roots of, so that a bad spec is an error here
    /// and not a NaN in flight.
    pub fn check(&self) -> Result<(), DataCheckError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(DataCheckError(format!(
                    "{name} = {v} must be finite and positive"
                )))
            }
        };
        pos("mass", self.mass)?;
        pos("inertia.Ixx", self.inertia.ixx)?;
        pos("inertia.Iyy", self.inertia.iyy)?;
        pos("inertia.Izz", self.inertia.izz)?;
        let i = &self.inertia;
        let det = i.ixx * i.izz - i.ixz * i.ixz;
        if det.is_nan() || det <= 0.0 {
            return Err(DataCheckError(
                "inertia: Ixx Izz - Ixz^2 must be positive".into(),
            ));
        }
        pos("earth.radius", self.earth.radius)?;
        pos("earth.gravity", self.earth.gravity)?;
        pos("trim.V", self.trim.v)?;
        pos(
            "actuators.deflection_limit",
            self.actuators.deflection_limit,
        )?;
        pos("actuators.rate_limit", self.actuators.rate_limit)?;
        pos("actuators.zeta", self.actuators.zeta)?;
        pos("actuators.omega_n", self.actuators.omega_n)?;
        pos("throttle.omega", self.throttle_omega)?;
        if !self.earth.rotation_rate.is_finite() {
            return Err(DataCheckError("earth.rotation_rate must be finite".into()));
        }
        if self.trim.h < 0.0 || !self.trim.h.is_finite() {
            return Err(DataCheckError("trim.h must be finite and >= 0".into()));
        }
        let all = self
            .deck
            .coef
            .iter()
            .flatten()
            .chain([&self.deck.x_throttle])
            .chain(self.allocation.iter().flatten());
        for v in all {
            if !v.is_finite() {
                return Err(DataCheckError(
                    "a deck or allocation entry is not finite".into(),
                ));
            }
        }
        for s in self.trim.surfaces {
            if s.abs() > self.actuators.deflection_limit {
                return Err(DataCheckError(format!(
                    "a trim surface deflection ({s} rad) exceeds the deflection limit"
                )));
            }
        }
        Ok(())
    }
}
