//! The U.S. Standard Atmosphere, 1976, from sea level to 100 km geometric altitude (328,084 ft).
//!
//! Below 86 km (geometric) this is the standard's own definition: seven layers of linear
//! molecular-scale temperature in geopotential altitude, hydrostatic pressure with the mean
//! molecular weight of sea-level air. Between 86 and 100 km the standard switches to a
//! species-by-species diffusion model; here the standard's kinetic-temperature profile
//! (isothermal 186.87 K to 91 km, then its elliptical segment) is integrated hydrostatically with
//! the sea-level molecular weight. That keeps the density continuous and within a few per cent of
//! the standard's tables up to 100 km (the GHV flies at 80,000 ft, inside the exact part); the
//! test against the tables states the tolerance used there.
//!
//! The computation is in SI; [`Units`] converts altitude in and density, pressure and speed of
//! sound out, so a spec written `units us` (ft, slug) gets ft, slug/ft^3, lbf/ft^2 and ft/s.

use super::data::Units;

/// Sea-level gravity used by the standard's geopotential (m/s^2).
const G0: f64 = 9.806_65;
/// Gas constant of air, R* / M0 (J/(kg K)).
const R_AIR: f64 = 8_314.32 / 28.964_4;
/// Effective Earth radius of the standard's geopotential conversion (m).
const R0: f64 = 6_356_766.0;
/// Ratio of specific heats.
const GAMMA: f64 = 1.4;
/// Upper end of the model (m, geometric).
pub const MAX_ALTITUDE_M: f64 = 100_000.0;

/// Layer bases in geopotential metres and their temperature gradients (K/m), Table 4 of the
/// standard.
const LAYERS: [(f64, f64); 7] = [
    (0.0, -0.0065),
    (11_000.0, 0.0),
    (20_000.0, 0.001),
    (32_000.0, 0.0028),
    (47_000.0, 0.0),
    (51_000.0, -0.0028),
    (71_000.0, -0.002),
];
/// Top of the layered part: 84,852 geopotential m = 86 km geometric.
const H_TOP: f64 = 84_852.0;

/// State of the air at one altitude, in the spec's base units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Air {
    /// Density (kg/m^3 or slug/ft^3).
    pub density: f64,
    /// Static pressure (Pa or lbf/ft^2).
    pub pressure: f64,
    /// Kinetic temperature (K, whatever the unit system).
    pub temperature: f64,
    /// Speed of sound (m/s or ft/s).
    pub speed_of_sound: f64,
}

/// Why the atmosphere has no answer.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AtmosphereError {
    /// Outside [0, 100 km] geometric (or not finite).
    #[error("altitude {altitude_m} m is outside the 1976 standard atmosphere model (0 to 100 km)")]
    OutOfRange {
        /// The altitude asked for, in metres.
        altitude_m: f64,
    },
}

/// Base temperature and pressure of each layer, by integrating from sea level.
fn layer_bases() -> [(f64, f64); 7] {
    let mut out = [(0.0, 0.0); 7];
    let (mut t, mut p) = (288.15, 101_325.0);
    for i in 0..7 {
        out[i] = (t, p);
        if i + 1 < 7 {
            let dh = LAYERS[i + 1].0 - LAYERS[i].0;
            (t, p) = layer_step(t, p, LAYERS[i].1, dh);
        }
    }
    out
}

/// The constants of the layered part (below 86 km geometric), for code generators that fold
/// them into specialised code (hac-codegen's simulation emitter): reading them changes nothing,
/// and a generator that repeats [`air`]'s operations on them gets [`air`]'s numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayerConstants {
    /// Sea-level gravity of the geopotential (m/s^2).
    pub g0: f64,
    /// Gas constant of air (J/(kg K)).
    pub r_air: f64,
    /// Effective Earth radius of the geopotential conversion (m).
    pub r0: f64,
    /// Ratio of specific heats.
    pub gamma: f64,
    /// Per layer: base (geopotential m), gradient (K/m), base temperature (K), base pressure (Pa).
    pub layers: [(f64, f64, f64, f64); 7],
    /// Upper end of the layered part (geometric m); above it [`air`] integrates.
    pub z_top: f64,
}

/// The constants [`air`] uses below 86 km, with the layer bases as [`air`] computes them.
pub fn layer_constants() -> LayerConstants {
    let bases = layer_bases();
    let mut layers = [(0.0, 0.0, 0.0, 0.0); 7];
    for (o, ((hb, lapse), (t, p))) in layers.iter_mut().zip(LAYERS.iter().zip(bases)) {
        *o = (*hb, *lapse, t, p);
    }
    LayerConstants {
        g0: G0,
        r_air: R_AIR,
        r0: R0,
        gamma: GAMMA,
        layers,
        z_top: 86_000.0,
    }
}

/// Temperature and pressure `dh` geopotential metres above a base at (t, p) with gradient `lapse`.
fn layer_step(t: f64, p: f64, lapse: f64, dh: f64) -> (f64, f64) {
    if lapse == 0.0 {
        (t, p * (-G0 * dh / (R_AIR * t)).exp())
    } else {
        let t1 = t + lapse * dh;
        (t1, p * (t1 / t).powf(-G0 / (R_AIR * lapse)))
    }
}

/// Temperature and pressure in the layered part (geopotential altitude in metres).
fn layered(h_geo: f64) -> (f64, f64) {
    let bases = layer_bases();
    let i = LAYERS.iter().rposition(|(hb, _)| h_geo >= *hb).unwrap_or(0);
    let (t, p) = bases[i];
    layer_step(t, p, LAYERS[i].1, h_geo - LAYERS[i].0)
}

/// Kinetic temperature of the standard above 86 km geometric (m): isothermal to 91 km, then the
/// elliptical segment of the standard (Tc = 263.1905 K, A = -76.3232 K, a = -19.9429 km).
fn upper_temperature(z: f64) -> f64 {
    if z <= 91_000.0 {
        186.867_3
    } else {
        let x = (z - 91_000.0) / -19_942.9;
        263.190_5 - 76.323_2 * (1.0 - x * x).max(0.0).sqrt()
    }
}

/// Gravity at geometric altitude z (m), inverse square with the standard's radius.
fn gravity(z: f64) -> f64 {
    G0 * (R0 / (R0 + z)).powi(2)
}

/// Temperature and pressure above 86 km by hydrostatic integration (Simpson, 100 m steps): see
/// the module documentation for what this approximates.
fn upper(z: f64) -> (f64, f64) {
    let z86 = 86_000.0;
    let (_, p86) = layered(H_TOP);
    let integrand = |zz: f64| gravity(zz) / (R_AIR * upper_temperature(zz));
    // An even number of Simpson intervals of at most 100 m.
    let n = 2 * (((z - z86) / 200.0).ceil() as usize).max(1);
    let h = (z - z86) / n as f64;
    let mut s = integrand(z86) + integrand(z);
    for k in 1..n {
        let w = if k % 2 == 1 { 4.0 } else { 2.0 };
        s += w * integrand(z86 + k as f64 * h);
    }
    let integral = s * h / 3.0;
    (upper_temperature(z), p86 * (-integral).exp())
}

/// The air at geometric altitude `altitude` (in the base length unit of `units`).
pub fn air(altitude: f64, units: Units) -> Result<Air, AtmosphereError> {
    let z = altitude * units.length_m;
    if !z.is_finite() || !(0.0..=MAX_ALTITUDE_M).contains(&z) {
        return Err(AtmosphereError::OutOfRange { altitude_m: z });
    }
    let (t, p) = if z <= 86_000.0 {
        layered(R0 * z / (R0 + z))
    } else {
        upper(z)
    };
    let rho = p / (R_AIR * t);
    let a = (GAMMA * R_AIR * t).sqrt();
    let l = units.length_m;
    let m = units.mass_kg;
    Ok(Air {
        density: rho * l.powi(3) / m,
        pressure: p * l / m,
        temperature: t,
        speed_of_sound: a / l,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Values of the 1976 standard's tables (geometric altitude). Below 86 km the model is the
    /// standard's definition, so the tolerance (1e-3) only covers the tables' 5 printed digits and
    /// our constants; above 86 km it is the approximation described in the module docs.
    #[test]
    fn matches_1976_tables() {
        let si = Units::SI;
        // (z m, T K, p Pa, rho kg/m^3)
        let table = [
            (0.0, 288.15, 101_325.0, 1.2250),
            (10_000.0, 223.252, 26_499.9, 0.413_51),
            (20_000.0, 216.65, 5_529.3, 0.088_910),
            (30_000.0, 226.509, 1_197.0, 0.018_410),
            (50_000.0, 270.65, 79.779, 1.026_9e-3),
            (80_000.0, 198.639, 1.052_4, 1.845_8e-5),
        ];
        for (z, t, p, rho) in table {
            let a = air(z, si).unwrap();
            assert!(rel(a.temperature, t) < 1e-3, "T at {z}: {}", a.temperature);
            assert!(rel(a.pressure, p) < 1e-3, "p at {z}: {}", a.pressure);
            assert!(rel(a.density, rho) < 1e-3, "rho at {z}: {}", a.density);
        }
        // Above 86 km: 1976 tables give rho(100 km) = 5.604e-7 kg/m^3, T = 195.08 K. The
        // constant molecular weight (28.96 instead of the standard's ~28.4 at 100 km) leaves a
        // few per cent: 5 % is the tolerance we claim for this part.
        let a = air(100_000.0, si).unwrap();
        assert!(
            rel(a.temperature, 195.08) < 2e-3,
            "T(100 km) = {}",
            a.temperature
        );
        assert!(
            rel(a.density, 5.604e-7) < 0.05,
            "rho(100 km) = {}",
            a.density
        );
        assert!(air(100_001.0, si).is_err());
        assert!(air(-1.0, si).is_err());
        assert!(air(f64::NAN, si).is_err());
    }

    /// The GHV condition (Sec. 4.3): 80,000 ft in US units. 1976 tables: rho = 8.5735e-5
    /// slug/ft^3 (0.044 kg/m^3 at 24,384 m), a = 977.6 ft/s; V = 5866 ft/s is then Mach 6.0
    /// with q_bar = 1474 psf (THESIS-NOTES D).
    #[test]
    fn ghv_condition_in_us_units() {
        let a = air(80_000.0, Units::US).unwrap();
        assert!(rel(a.density, 8.5735e-5) < 2e-3, "rho = {}", a.density);
        assert!(
            rel(a.speed_of_sound, 977.6) < 1e-3,
            "a = {}",
            a.speed_of_sound
        );
        let q = 0.5 * a.density * 5866.0_f64.powi(2);
        assert!(rel(q, 1474.0) < 2e-3, "q_bar = {q}");
        assert!(rel(5866.0 / a.speed_of_sound, 6.0) < 2e-3);
        // SI and US agree.
        let b = air(80_000.0 * 0.3048, Units::SI).unwrap();
        assert!(
            rel(
                a.density,
                b.density * 0.3048_f64.powi(3) / 14.593_902_937_206_364
            ) < 1e-12
        );
    }
}
