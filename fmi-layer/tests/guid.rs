//! The derived GUIDs: the shape of a version-4 GUID, and a change of the variable table, the
//! model identifier or the state version gives another one.

use fmi_layer::variables::guid_bytes;
use fmi_layer::{Causality, Start, Variability};

mod one {
    use super::*;
    fmi_layer::variables! {
        U: Real[1] { name: "u", description: "an input", causality: Causality::Input, variability: Variability::Continuous, start: Start::Real(0.0) }
    }
}

mod two {
    use super::*;
    fmi_layer::variables! {
        U: Real[1] { name: "u", description: "an input", causality: Causality::Input, variability: Variability::Continuous, start: Start::Real(0.0) }
        V: Real[3] { name: "v", description: "another", causality: Causality::Input, variability: Variability::Continuous, start: Start::Real(0.0) }
    }
}

const GUID: &str = fmi_layer::guid!("Model", one::TABLE, 1);

#[test]
fn a_derived_guid_has_the_shape_of_a_version_4_guid() {
    let g = GUID.as_bytes();
    assert_eq!(g.len(), 38);
    assert_eq!((g[0], g[37]), (b'{', b'}'));
    for (k, &c) in g[1..37].iter().enumerate() {
        if [8, 13, 18, 23].contains(&k) {
            assert_eq!(c, b'-', "{GUID}");
        } else {
            assert!(c.is_ascii_hexdigit() && !c.is_ascii_uppercase(), "{GUID}");
        }
    }
    assert_eq!(g[15], b'4', "version 4: {GUID}");
    assert!(b"89ab".contains(&g[20]), "variant 10xx: {GUID}");
}

#[test]
fn the_guid_changes_with_the_table_the_identifier_and_the_state_version() {
    let base = guid_bytes("Model", one::TABLE, 1);
    assert_eq!(
        GUID.as_bytes(),
        &base[..],
        "the macro and the function agree"
    );
    assert_eq!(base, guid_bytes("Model", one::TABLE, 1), "deterministic");
    for other in [
        guid_bytes("Model", two::TABLE, 1),
        guid_bytes("Other", one::TABLE, 1),
        guid_bytes("Model", one::TABLE, 2),
    ] {
        assert_ne!(base, other);
    }
}
