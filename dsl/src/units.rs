//! Unit suffixes and the base-unit convention.
//!
//! Every number in a lowered spec is in the spec's base system: `units si` (metre, kilogram,
//! second; the default) or `units us` (foot, slug, second). Angles are always radians and rates
//! radians per second, whatever the system, because the thesis's matrices are written that way.
//! A suffix only scales the number it follows into that base; dimensions are tracked so that a
//! time is not accepted where a frequency is meant and `1 ft + 1 s` is refused, but a number
//! written without a unit is taken to be in base units and fits anywhere.

use std::fmt;

/// Exponents of length, mass and time. Angles are dimensionless (SI), so `deg/s` and `Hz` share a
/// dimension; only their factors differ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Dim {
    pub length: i8,
    pub mass: i8,
    pub time: i8,
}

impl Dim {
    pub const NONE: Dim = Dim {
        length: 0,
        mass: 0,
        time: 0,
    };
    pub const TIME: Dim = Dim {
        length: 0,
        mass: 0,
        time: 1,
    };
    pub const FREQUENCY: Dim = Dim {
        length: 0,
        mass: 0,
        time: -1,
    };
    pub const LENGTH: Dim = Dim {
        length: 1,
        mass: 0,
        time: 0,
    };

    /// The dimension in words, for errors ("a length", "dimensionless").
    pub fn describe(self) -> String {
        match self {
            Dim::TIME => "a time".into(),
            Dim::FREQUENCY => "a frequency".into(),
            Dim::LENGTH => "a length".into(),
            Dim::NONE => "dimensionless".into(),
            other => format!("of dimension {other}"),
        }
    }

    pub fn times(self, o: Dim) -> Dim {
        Dim {
            length: self.length.saturating_add(o.length),
            mass: self.mass.saturating_add(o.mass),
            time: self.time.saturating_add(o.time),
        }
    }
    pub fn inv(self) -> Dim {
        Dim {
            length: -self.length,
            mass: -self.mass,
            time: -self.time,
        }
    }
    pub fn pow(self, k: i8) -> Dim {
        Dim {
            length: self.length.saturating_mul(k),
            mass: self.mass.saturating_mul(k),
            time: self.time.saturating_mul(k),
        }
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if *self == Dim::NONE {
            return write!(f, "dimensionless");
        }
        let mut parts = Vec::new();
        for (sym, e) in [("L", self.length), ("M", self.mass), ("T", self.time)] {
            match e {
                0 => {}
                1 => parts.push(sym.to_string()),
                _ => parts.push(format!("{sym}^{e}")),
            }
        }
        write!(f, "{}", parts.join(" "))
    }
}

/// A unit as written after a number: its factor to SI and its dimension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    pub to_si: f64,
    pub dim: Dim,
}

impl Unit {
    pub fn times(self, o: Unit) -> Unit {
        Unit {
            to_si: self.to_si * o.to_si,
            dim: self.dim.times(o.dim),
        }
    }
    pub fn powi(self, k: i8) -> Unit {
        Unit {
            to_si: self.to_si.powi(k as i32),
            dim: self.dim.pow(k),
        }
    }
    /// Factor from this unit to the spec's base system.
    pub fn to_base(self, system: UnitSystem) -> f64 {
        let (l, m) = system.base_length_mass_si();
        self.to_si / (l.powi(self.dim.length as i32) * m.powi(self.dim.mass as i32))
    }
}

const FT: f64 = 0.3048;
const SLUG: f64 = 14.593_902_937_206_364;
const LBM: f64 = 0.453_592_37;
const LBF: f64 = 4.448_221_615_260_5;

/// The unit names the grammar accepts (kept in the same order as `unit_name` in grammar.pest).
pub fn lookup(name: &str) -> Option<Unit> {
    let d = |length, mass, time| Dim { length, mass, time };
    let u = |to_si, dim| Some(Unit { to_si, dim });
    match name {
        "kHz" => u(1e3, d(0, 0, -1)),
        "Hz" => u(1.0, d(0, 0, -1)),
        "deg" => u(std::f64::consts::PI / 180.0, Dim::NONE),
        "rad" => u(1.0, Dim::NONE),
        "ms" => u(1e-3, Dim::TIME),
        "min" => u(60.0, Dim::TIME),
        "s" => u(1.0, Dim::TIME),
        "km" => u(1e3, Dim::LENGTH),
        // The knot, 1852 m per hour exactly (aircraft speeds; JSBSim's `-kts` properties).
        "kt" => u(1852.0 / 3600.0, d(1, 0, -1)),
        "ft" => u(FT, Dim::LENGTH),
        "in" => u(0.0254, Dim::LENGTH),
        "mm" => u(1e-3, Dim::LENGTH),
        "cm" => u(1e-2, Dim::LENGTH),
        "m" => u(1.0, Dim::LENGTH),
        "kg" => u(1.0, d(0, 1, 0)),
        "lbm" => u(LBM, d(0, 1, 0)),
        "slug" => u(SLUG, d(0, 1, 0)),
        "lbf" => u(LBF, d(1, 1, -2)),
        "N" => u(1.0, d(1, 1, -2)),
        "psf" => u(LBF / (FT * FT), d(-1, 1, -2)),
        "Pa" => u(1.0, d(-1, 1, -2)),
        _ => None,
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum UnitSystem {
    #[default]
    Si,
    Us,
}

impl UnitSystem {
    pub fn parse(word: &str) -> Option<UnitSystem> {
        match word {
            "si" => Some(UnitSystem::Si),
            "us" => Some(UnitSystem::Us),
            _ => None,
        }
    }
    fn base_length_mass_si(self) -> (f64, f64) {
        match self {
            UnitSystem::Si => (1.0, 1.0),
            UnitSystem::Us => (FT, SLUG),
        }
    }
    pub fn describe(self) -> &'static str {
        match self {
            UnitSystem::Si => "si (m, kg, s, rad)",
            UnitSystem::Us => "us (ft, slug, s, rad)",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn us_base_converts_lengths_and_forces() {
        let ft = lookup("ft").unwrap();
        assert_eq!(ft.to_base(UnitSystem::Us), 1.0);
        assert!((ft.to_base(UnitSystem::Si) - 0.3048).abs() < 1e-15);
        // 1 lbf is 1 slug ft / s^2 by definition of the slug.
        let lbf = lookup("lbf").unwrap();
        assert!((lbf.to_base(UnitSystem::Us) - 1.0).abs() < 1e-12);
        let deg_s = lookup("deg").unwrap().times(lookup("s").unwrap().powi(-1));
        assert!((deg_s.to_base(UnitSystem::Us) - std::f64::consts::PI / 180.0).abs() < 1e-15);
        assert_eq!(deg_s.dim, Dim::FREQUENCY);
    }
}
