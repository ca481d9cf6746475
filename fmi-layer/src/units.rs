//! SI unit definitions for modelDescription.xml (FMI 2.0 §2.2.2): each unit name used in a
//! variable table maps to exponents of the base units kg, m, s, A, rad.

/// (name, [kg, m, s, A, rad]).
pub const UNITS: &[(&str, [i8; 5])] = &[
    ("kg", [1, 0, 0, 0, 0]),
    ("m", [0, 1, 0, 0, 0]),
    ("s", [0, 0, 1, 0, 0]),
    ("A", [0, 0, 0, 1, 0]),
    ("A/s", [0, 0, -1, 1, 0]),
    ("rad", [0, 0, 0, 0, 1]),
    ("rad/s", [0, 0, -1, 0, 1]),
    ("rad/s2", [0, 0, -2, 0, 1]),
    ("m/s2", [0, 1, -2, 0, 0]),
    ("kg.m2", [1, 2, 0, 0, 0]),
    ("N.m", [1, 2, -2, 0, 0]),
    ("J", [1, 2, -2, 0, 0]),
    ("N.m.s", [1, 2, -1, 0, 0]),
    ("N.m.s/rad", [1, 2, -1, 0, -1]),
    ("N.m/A", [1, 2, -2, -1, 0]),
    ("V", [1, 2, -3, -1, 0]),
    ("V.s/rad", [1, 2, -2, -1, -1]),
    ("Ohm", [1, 2, -3, -2, 0]),
    ("H", [1, 2, -2, -2, 0]),
];

pub const BASE_NAMES: [&str; 5] = ["kg", "m", "s", "A", "rad"];

pub fn lookup(name: &str) -> Option<[i8; 5]> {
    UNITS.iter().find(|(n, _)| *n == name).map(|(_, e)| *e)
}
