//! Example designs shared by the unit tests.

use crate::Design;

/// The paper's §V-C experiment: one munter hitch at the end of a 6.06 m link.
pub(crate) fn munter() -> Design {
    Design::from_json(include_str!("../../designs/munter-hitch-experiment.json"))
        .expect("the example design is valid")
}

/// The canopy example: several vehicles and ropes.
pub(crate) fn canopy() -> Design {
    Design::from_json(include_str!("../../designs/canopy.json"))
        .expect("the example design is valid")
}
