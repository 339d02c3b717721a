//! The GHV-like rigid-body equations (4.1)-(4.6) over a spherical rotating Earth.
//!
//! GHV-like, not the AFRL model: the equations are the thesis's, the forces and moments come
//! from the dimensional-derivative [`Deck`](super::data::Deck) (see `data.rs`).
//!
//! State (the order of (4.8), so that the first nine are the truncated state (4.10)):
//! `[V, alpha, q, theta, h, beta, p, r, phi, psi, latitude, longitude]`, with p, q, r the
//! absolute (inertial) body rates and phi, theta, psi relative to the vehicle-carried frame
//! (north, east, down). Input: `U = [u_th, u_elv, u_ail, u_rud]` of (4.9), the throttle and the
//! surfaces as the aerodynamics sees them (after actuators and allocation).
//!
//! As in the thesis (Sec. 4.2.1), the centripetal term `w_E x (w_E x R)` of (4.1) is neglected;
//! the Coriolis term is kept. Gravity is inverse-square with altitude.

use hac_dsl::spec::PhysicalParameter;
use hac_dsl::units::Dim;
use nalgebra::{Matrix3, Vector3};

use super::atmosphere::{self, Air, MAX_ALTITUDE_M};
use super::data::{col, row, VehicleData};

/// Indices of the 12 rigid-body states.
pub mod state {
    /// True airspeed.
    pub const V: usize = 0;
    /// Angle of attack.
    pub const ALPHA: usize = 1;
    /// Body pitch rate (inertial).
    pub const Q: usize = 2;
    /// Pitch angle.
    pub const THETA: usize = 3;
    /// Altitude.
    pub const H: usize = 4;
    /// Sideslip.
    pub const BETA: usize = 5;
    /// Body roll rate (inertial).
    pub const P: usize = 6;
    /// Body yaw rate (inertial).
    pub const R: usize = 7;
    /// Bank angle.
    pub const PHI: usize = 8;
    /// Heading.
    pub const PSI: usize = 9;
    /// Latitude.
    pub const LAT: usize = 10;
    /// Longitude.
    pub const LON: usize = 11;
    /// Number of rigid-body states.
    pub const N: usize = 12;
    /// Names, as the spec's subsystems name their design states.
    pub const NAMES: [&str; N] = [
        "V",
        "alpha",
        "q",
        "theta",
        "h",
        "beta",
        "p",
        "r",
        "phi",
        "psi",
        "latitude",
        "longitude",
    ];
}

/// Names of the inputs U of (4.9), as the spec's subsystems name their inputs.
pub const INPUT_NAMES: [&str; 4] = ["throttle", "elevator", "aileron", "rudder"];

/// The physical uncertainty cases of Sec. 4.6, as currently switched on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uncertainty {
    /// Factor on every surface contribution (1 nominal).
    pub surface_effectiveness: f64,
    /// CG moved aft by this distance (base length; 0 nominal).
    pub cg_shift_aft: f64,
    /// Factor on the whole aerodynamic rolling moment (1 nominal).
    pub roll_moment_scale: f64,
    /// Factor on the sideslip term of the rolling moment only (1 nominal).
    pub cl_beta_scale: f64,
}

impl Uncertainty {
    /// The nominal vehicle (a `const`, for the generated simulation's initial state).
    pub const NOMINAL: Uncertainty = Uncertainty {
        surface_effectiveness: 1.0,
        cg_shift_aft: 0.0,
        roll_moment_scale: 1.0,
        cl_beta_scale: 1.0,
    };
}

impl Uncertainty {
    /// The parameters a scenario's `uncertainty` may set on this model, as the spec checks
    /// them (the names are those of the fields).
    pub const PARAMETERS: [PhysicalParameter; 4] = [
        PhysicalParameter {
            name: "surface_effectiveness",
            dim: Dim::NONE,
            positive: true,
            about: "factor on every surface's contribution, 1 nominal, 0.2 in Sec. 4.6",
        },
        PhysicalParameter {
            name: "cg_shift_aft",
            dim: Dim::LENGTH,
            positive: false,
            about: "the centre of gravity moved aft by this length, 0 nominal",
        },
        PhysicalParameter {
            name: "roll_moment_scale",
            dim: Dim::NONE,
            positive: true,
            about: "factor on the whole aerodynamic rolling moment, 1 nominal",
        },
        PhysicalParameter {
            name: "cl_beta_scale",
            dim: Dim::NONE,
            positive: true,
            about: "factor on the sideslip term of the rolling moment only, 1 nominal",
        },
    ];

    /// Set the parameter `name` (one of [`Self::PARAMETERS`]) to `v`, refused outside its
    /// range (a scale factor not positive), as the spec's check refuses it.
    pub fn set(&mut self, name: &str, v: f64) -> Result<(), String> {
        if !v.is_finite() {
            return Err(format!("{name} = {v} is not finite"));
        }
        if let Some(p) = Self::PARAMETERS.iter().find(|p| p.name == name) {
            if p.positive && v <= 0.0 {
                return Err(format!(
                    "`{name}` must be positive ({}), found {v}",
                    p.about
                ));
            }
        }
        let slot = match name {
            "surface_effectiveness" => &mut self.surface_effectiveness,
            "cg_shift_aft" => &mut self.cg_shift_aft,
            "roll_moment_scale" => &mut self.roll_moment_scale,
            "cl_beta_scale" => &mut self.cl_beta_scale,
            _ => {
                return Err(format!(
                    "the GHV model has no physical parameter `{name}` (it has {})",
                    Self::PARAMETERS.map(|p| format!("`{}`", p.name)).join(", ")
                ))
            }
        };
        *slot = v;
        Ok(())
    }
}

impl Default for Uncertainty {
    fn default() -> Self {
        Self::NOMINAL
    }
}

/// Why a model could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The data failed its checks.
    #[error(transparent)]
    Data(#[from] super::data::DataCheckError),
    /// The trim altitude is outside the atmosphere model.
    #[error("trim: {0}")]
    Atmosphere(#[from] atmosphere::AtmosphereError),
    /// Anchoring or trimming failed.
    #[error(transparent)]
    Trim(#[from] super::trim::TrimError),
}

/// Forces and moments about the (possibly shifted) CG, body axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Loads {
    /// Force (aerodynamic + propulsive).
    pub force: Vector3<f64>,
    /// Moment.
    pub moment: Vector3<f64>,
}

/// The GHV-like evaluation model: data, anchor and the uncertainty currently switched on.
#[derive(Clone, Debug, PartialEq)]
pub struct GhvModel {
    /// Vehicle data, with the deck's zero-order Z and M anchored.
    pub data: VehicleData,
    /// Dynamic pressure at the anchor (from the atmosphere at trim altitude and speed).
    pub q_bar_trim: f64,
    /// Density at the anchor.
    pub rho_trim: f64,
    /// Speed of sound at the anchor.
    pub sound_speed_trim: f64,
    /// Uncertainty in effect.
    pub uncertainty: Uncertainty,
    /// Trim state (12), found by [`super::trim::solve`] after anchoring.
    pub trim_state: [f64; state::N],
    /// Trim input U (4).
    pub trim_input: [f64; 4],
    /// Nominal force at trim (body axes), the reference of the CG-shift case (see [`Self::loads`]).
    pub trim_force: Vector3<f64>,
}

/// Body-from-vehicle-carried rotation R_BV of Sec. 4.2.1.
pub fn r_bv(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    Matrix3::new(
        ct * cp,
        ct * sp,
        -st,
        sf * st * cp - cf * sp,
        sf * st * sp + cf * cp,
        sf * ct,
        cf * st * cp + sf * sp,
        cf * st * sp - sf * cp,
        cf * ct,
    )
}

impl GhvModel {
    /// Build the model: check the data, evaluate the atmosphere at the trim, anchor the deck's
    /// zero-order lift and pitching moment so that the spec's trim state is an equilibrium, and
    /// trim (which then also gives the small lateral terms the Earth's rotation asks for).
    pub fn new(data: VehicleData) -> Result<GhvModel, ModelError> {
        data.check()?;
        let air = atmosphere::air(data.trim.h, data.units)?;
        let mut model = GhvModel {
            q_bar_trim: 0.5 * air.density * data.trim.v * data.trim.v,
            rho_trim: air.density,
            sound_speed_trim: air.speed_of_sound,
            data,
            uncertainty: Uncertainty::default(),
            trim_state: [0.0; state::N],
            trim_input: [0.0; 4],
            trim_force: Vector3::zeros(),
        };
        super::trim::check_level(&model.data.trim)?;
        let throttle = super::trim::anchor(&mut model)?;
        let guess = super::trim::TrimGuess::from_data(&model.data, throttle);
        let sol = super::trim::solve(&model, &guess)?;
        super::trim::check_near_request(&model.data.trim, &sol.state)?;
        model.trim_state = sol.state;
        model.trim_input = sol.input;
        model.trim_force = model.loads(&sol.state, &sol.input).force;
        Ok(model)
    }

    /// The air at altitude `h`, clamped to the atmosphere model's range: beyond it the flight is
    /// outside the model's validity anyway, which the scenario's bounds are there to catch; the
    /// clamp keeps the derivative finite instead of failing inside an integrator step.
    pub fn air(&self, h: f64) -> Air {
        let max = MAX_ALTITUDE_M / self.data.units.length_m;
        let hc = if h.is_finite() {
            h.clamp(0.0, max)
        } else {
            0.0
        };
        atmosphere::air(hc, self.data.units).unwrap_or(Air {
            density: self.rho_trim,
            pressure: 0.0,
            temperature: 0.0,
            speed_of_sound: self.sound_speed_trim,
        })
    }

    /// Body velocity relative to the air from (V, alpha, beta).
    fn body_velocity(x: &[f64]) -> Vector3<f64> {
        let (v, a, b) = (x[state::V], x[state::ALPHA], x[state::BETA]);
        Vector3::new(v * a.cos() * b.cos(), v * b.sin(), v * a.sin() * b.cos())
    }

    /// Earth rotation in body axes.
    fn earth_rate_body(&self, x: &[f64], rbv: &Matrix3<f64>) -> Vector3<f64> {
        let we = self.data.earth.rotation_rate;
        let lat = x[state::LAT];
        rbv * Vector3::new(we * lat.cos(), 0.0, -we * lat.sin())
    }

    /// Forces and moments at state `x` (12) and input `u` (4), about the current CG.
    pub fn loads(&self, x: &[f64], u: &[f64; 4]) -> Loads {
        let d = &self.data;
        let t = &d.trim;
        let un = &self.uncertainty;
        let air = self.air(x[state::H]);
        let v = x[state::V];
        let rbv = r_bv(x[state::PHI], x[state::THETA], x[state::PSI]);
        let w_rel =
            Vector3::new(x[state::P], x[state::Q], x[state::R]) - self.earth_rate_body(x, &rbv);
        let s = 0.5 * air.density * v * v / self.q_bar_trim;
        let sr = s * t.v / v;
        let se = s * un.surface_effectiveness;
        let vars = [
            s,
            (x[state::ALPHA] - t.alpha) * s,
            x[state::BETA] * s,
            w_rel.x * sr,
            w_rel.y * sr,
            w_rel.z * sr,
            u[1] * se,
            u[2] * se,
            u[3] * se,
        ];
        let mut acc = [0.0; 6];
        for (k, a) in acc.iter_mut().enumerate() {
            for (j, vj) in vars.iter().enumerate() {
                let mut c = d.deck.coef[k][j];
                if k == row::L && j == col::BETA {
                    c *= un.cl_beta_scale;
                }
                *a += c * vj;
            }
        }
        let thrust = d.mass * d.deck.x_throttle * u[0] * air.density / self.rho_trim;
        let force = Vector3::new(
            d.mass * acc[row::X] + thrust,
            d.mass * acc[row::Y],
            d.mass * acc[row::Z],
        );
        let i = &d.inertia;
        let mut moment = Vector3::new(
            i.ixx * acc[row::L] * un.roll_moment_scale,
            i.iyy * acc[row::M],
            i.izz * acc[row::N],
        );
        // CG aft by dx: the moment about the new CG, r = (-dx, 0, 0) from it to the old one
        // (the spec's M' = M - dx Z, N' = N + dx Y), of the force's change from trim. Sec. 4.6
        // says the uncertainties "manifest themselves in the uncertain linear system (1.8)",
        // i.e. as Lambda and Psi; the trim lift's own moment (d m g / Iyy = 1.5 rad/s^2 for
        // 0.7 ft) is a constant disturbance outside that class, and at 20 % surface
        // effectiveness it alone would need more than the 30 deg elevator limit to balance.
        let dx = un.cg_shift_aft;
        moment.y -= dx * (force.z - self.trim_force.z);
        moment.z += dx * (force.y - self.trim_force.y);
        Loads { force, moment }
    }

    /// `dx = f(x, u)` of (4.7) for the 12 rigid-body states.
    pub fn derivative(&self, x: &[f64], u: &[f64; 4]) -> [f64; state::N] {
        let d = &self.data;
        let e = &d.earth;
        let (v, beta) = (x[state::V], x[state::BETA]);
        let (phi, theta, psi) = (x[state::PHI], x[state::THETA], x[state::PSI]);
        let lat = x[state::LAT];
        let rbv = r_bv(phi, theta, psi);
        let vb = Self::body_velocity(x);
        let radius = e.radius + x[state::H];
        // Navigation (4.6).
        let vned = rbv.transpose() * vb;
        let lat_dot = vned.x / radius;
        let lon_dot = vned.y / (radius * lat.cos());
        let h_dot = -vned.z;
        // Forces (4.1): gravity, loads, rotation of the body and of the Earth (Coriolis).
        let g = e.gravity * (e.radius / radius).powi(2);
        let g_b = rbv * Vector3::new(0.0, 0.0, g);
        let w_b = Vector3::new(x[state::P], x[state::Q], x[state::R]);
        let we_b = self.earth_rate_body(x, &rbv);
        let loads = self.loads(x, u);
        let vb_dot = loads.force / d.mass + g_b - (w_b + we_b).cross(&vb);
        // Moments (4.3).
        let i = &d.inertia;
        let j = Matrix3::new(i.ixx, 0.0, -i.ixz, 0.0, i.iyy, 0.0, -i.ixz, 0.0, i.izz);
        let jw = j * w_b;
        let rhs = loads.moment - w_b.cross(&jw);
        let det = i.ixx * i.izz - i.ixz * i.ixz;
        let w_dot = Vector3::new(
            (i.izz * rhs.x + i.ixz * rhs.z) / det,
            rhs.y / i.iyy,
            (i.ixz * rhs.x + i.ixx * rhs.z) / det,
        );
        // Orientation (4.5): rates relative to the vehicle-carried frame.
        let w_vi = Vector3::new(
            (e.rotation_rate + lon_dot) * lat.cos(),
            -lat_dot,
            -(e.rotation_rate + lon_dot) * lat.sin(),
        );
        let wv = w_b - rbv * w_vi;
        let (sf, cf) = phi.sin_cos();
        let phi_dot = wv.x + theta.tan() * (wv.y * sf + wv.z * cf);
        let theta_dot = wv.y * cf - wv.z * sf;
        let psi_dot = (wv.y * sf + wv.z * cf) / theta.cos();
        // Wind-axis variables from the body velocity.
        let v_dot = vb.dot(&vb_dot) / v;
        let uw2 = vb.x * vb.x + vb.z * vb.z;
        let alpha_dot = (vb.x * vb_dot.z - vb.z * vb_dot.x) / uw2;
        let beta_dot = (v * vb_dot.y - vb.y * v_dot) / (v * v * beta.cos());
        let mut dx = [0.0; state::N];
        dx[state::V] = v_dot;
        dx[state::ALPHA] = alpha_dot;
        dx[state::Q] = w_dot.y;
        dx[state::THETA] = theta_dot;
        dx[state::H] = h_dot;
        dx[state::BETA] = beta_dot;
        dx[state::P] = w_dot.x;
        dx[state::R] = w_dot.z;
        dx[state::PHI] = phi_dot;
        dx[state::PSI] = psi_dot;
        dx[state::LAT] = lat_dot;
        dx[state::LON] = lon_dot;
        dx
    }

    /// Absolute body rates of steady flight at this attitude and position: those for which the
    /// rates relative to the vehicle-carried frame vanish (4.5), i.e. the body turns with the
    /// local horizon (transport rate) and the Earth.
    pub fn steady_rates(&self, x: &[f64]) -> Vector3<f64> {
        let e = &self.data.earth;
        let lat = x[state::LAT];
        let rbv = r_bv(x[state::PHI], x[state::THETA], x[state::PSI]);
        let vned = rbv.transpose() * Self::body_velocity(x);
        let radius = e.radius + x[state::H];
        let lat_dot = vned.x / radius;
        let lon_dot = vned.y / (radius * lat.cos());
        rbv * Vector3::new(
            (e.rotation_rate + lon_dot) * lat.cos(),
            -lat_dot,
            -(e.rotation_rate + lon_dot) * lat.sin(),
        )
    }

    /// Mach number at state `x`.
    pub fn mach(&self, x: &[f64]) -> f64 {
        x[state::V] / self.air(x[state::H]).speed_of_sound
    }

    /// Dynamic pressure at state `x`.
    pub fn dynamic_pressure(&self, x: &[f64]) -> f64 {
        0.5 * self.air(x[state::H]).density * x[state::V].powi(2)
    }
}
