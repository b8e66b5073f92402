//! Named refractive indices of dielectrics, as accepted by Mitsuba's
//! `int_ior` / `ext_ior` (values at 589 nm, the same table Mitsuba documents).

const TABLE: &[(&str, f32)] = &[
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

/// Look up a named IOR (case-insensitive).
pub fn lookup(name: &str) -> Option<f32> {
    let lower = name.to_ascii_lowercase();
    TABLE.iter().find(|(n, _)| *n == lower).map(|&(_, v)| v)
}

/// The names accepted by [`lookup`], for error messages.
pub fn names() -> impl Iterator<Item = &'static str> {
    TABLE.iter().map(|&(n, _)| n)
}
