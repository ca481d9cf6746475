//! The variable table: the one place where an FMU's variables are defined.
//!
//! A model declares its variables once with [`variables!`](crate::variables). From that table
//! come the value references, the storage the FMI layer gets and sets, the checks of causality
//! and variability, modelDescription.xml and the documentation. A vector `q` of length 3 becomes
//! the scalar variables `q[1]`, `q[2]`, `q[3]` (FMI structured naming), with consecutive value
//! references. Value references are global: vr = position of the scalar in the table.
//!
//! FMI 3.0 has arrays, so there a vector is one variable `q` with a Dimension and one value
//! reference: vr 0 is the independent variable `time`, and entry i of the table is vr i + 1
//! ([`array_vr`]).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
}

impl Kind {
    /// The FMI 3.0 type: Real is Float64, Integer is Int32.
    pub fn fmi3_name(self) -> &'static str {
        match self {
            Kind::Real => "Float64",
            Kind::Integer => "Int32",
            Kind::Boolean => "Boolean",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Local,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Calculated,
}

/// A start value: one value for every element, or one per element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    None,
    Real(f64),
    Reals(&'static [f64]),
    Integer(i32),
    Boolean(bool),
    Booleans(&'static [bool]),
}

/// A handle on one (vector) variable: where its elements live. Made by `variables!`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Var {
    /// Position in the table.
    pub index: usize,
    pub kind: Kind,
    pub len: usize,
    /// First global value reference.
    pub vr: u32,
    /// First slot in the storage of its kind.
    pub slot: usize,
}

impl Var {
    /// Computes the handle of entry `index` from the kinds and lengths of the table's entries.
    pub const fn of(shapes: &[(Kind, usize)], index: usize) -> Var {
        let (kind, len) = shapes[index];
        let mut vr = 0;
        let mut slot = 0;
        let mut i = 0;
        while i < index {
            vr += shapes[i].1;
            if shapes[i].0 as u8 == kind as u8 {
                slot += shapes[i].1;
            }
            i += 1;
        }
        Var {
            index,
            kind,
            len,
            vr: vr as u32,
            slot,
        }
    }
}

/// A dependency of an output (or initial unknown) on a known variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dep {
    /// Element k depends on element k of the known (all elements if the known is scalar).
    Same(Var),
    /// Every element depends on every element of the known.
    All(Var),
    /// Depends on every known (the `dependencies` attribute is left out).
    AllKnowns,
}

/// One entry of the variable table.
#[derive(Clone, Copy, Debug)]
pub struct VarDef {
    pub var: Var,
    /// Base name; a vector's elements are `name[k]`.
    pub name: &'static str,
    /// Description; `{k}` is replaced by the element number for vectors.
    pub description: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` leaves the attribute out (required for inputs).
    pub initial: Option<Initial>,
    pub start: Start,
    pub unit: Option<&'static str>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Model Exchange: this variable is the derivative of `derivative_of` (a continuous state).
    pub derivative_of: Option<Var>,
    /// Outputs and derivatives: the inputs and continuous states they depend on directly
    /// (ModelStructure/Outputs and /Derivatives).
    pub depends: &'static [Dep],
    /// Initial unknowns: the parameters and inputs they are computed from.
    pub initial_depends: &'static [Dep],
    /// Where the default comes from (documentation).
    pub source: &'static str,
}

impl VarDef {
    /// Field defaults for `variables!`: everything optional left out.
    pub const DEFAULT: VarDef = VarDef {
        var: Var {
            index: 0,
            kind: Kind::Real,
            len: 1,
            vr: 0,
            slot: 0,
        },
        name: "",
        description: "",
        causality: Causality::Local,
        variability: Variability::Continuous,
        initial: None,
        start: Start::None,
        unit: None,
        min: None,
        max: None,
        derivative_of: None,
        depends: &[],
        initial_depends: &[],
        source: "",
    };

    /// Name of element `k` (0-based).
    pub fn element_name(&self, k: usize) -> String {
        if self.var.len == 1 {
            self.name.to_string()
        } else {
            format!("{}[{}]", self.name, k + 1)
        }
    }

    pub fn element_description(&self, k: usize) -> String {
        self.description.replace("{k}", &(k + 1).to_string())
    }

    /// The start value of element `k` as a number (booleans as 0/1).
    pub fn start_value(&self, k: usize) -> Option<f64> {
        match self.start {
            Start::None => None,
            Start::Real(v) => Some(v),
            Start::Reals(v) => Some(v[k]),
            Start::Integer(v) => Some(v as f64),
            Start::Boolean(v) => Some(v as u8 as f64),
            Start::Booleans(v) => Some(v[k] as u8 as f64),
        }
    }

    /// Whether fmi2SetXXX may change this variable in a given phase (FMI 2.0 §2.2.7 and the
    /// state tables of §4.2.4).
    pub fn settable(&self, phase: Phase) -> bool {
        let exact = self.initial == Some(Initial::Exact);
        match self.causality {
            Causality::Input => true,
            Causality::Parameter => match phase {
                Phase::Instantiated | Phase::Initialization => exact,
                Phase::Stepping => self.variability == Variability::Tunable,
            },
            Causality::Output | Causality::Local => false,
        }
    }
}

/// The phases that decide what may be set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    Initialization,
    Stepping,
}

/// Declares a variable table `TABLE` and one [`Var`] constant per entry, in the current module.
///
/// ```ignore
/// fmi_layer::variables! {
///     V: Real[3] { name: "V", causality: Causality::Input, start: Start::Real(0.0) }
///     Q: Real[3] as OUTPUT { name: "q", unit: Some("rad") }
/// }
/// ```
/// Every field of [`VarDef`] except `var` can be given; the rest come from the base named
/// after `as` (the path of a `const VarDef`), or from [`VarDef::DEFAULT`].
#[macro_export]
macro_rules! variables {
    ($( $(#[$meta:meta])* $id:ident : $kind:ident [$len:expr] $(as $base:path)? { $($field:ident : $value:expr),* $(,)? } )*) => {
        #[allow(non_camel_case_types, clippy::upper_case_acronyms, dead_code)]
        #[repr(usize)]
        enum VarIndex { $($id,)* }
        const SHAPES: &[($crate::Kind, usize)] = &[$(($crate::Kind::$kind, $len)),*];
        $(
            $(#[$meta])*
            pub const $id: $crate::Var = $crate::Var::of(SHAPES, VarIndex::$id as usize);
        )*
        /// The variable table: the single definition of this FMU's interface.
        pub const TABLE: &[$crate::VarDef] = &[
            $( $crate::VarDef { var: $id, $($field: $value,)* ..$crate::variable_base!($($base)?) } ),*
        ];
    };
}

/// The base of a `variables!` entry (internal).
#[doc(hidden)]
#[macro_export]
macro_rules! variable_base {
    () => {
        $crate::VarDef::DEFAULT
    };
    ($base:path) => {
        $base
    };
}

/// FNV-1a of `bytes`, continuing from `h`.
const fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    let mut i = 0;
    while i < bytes.len() {
        h = (h ^ bytes[i] as u64).wrapping_mul(0x0000_0100_0000_01b3);
        i += 1;
    }
    h
}

/// A fingerprint of a table's names, kinds, lengths, causalities and variabilities (FNV-1a):
/// what a master's value references and connections depend on.
pub const fn fingerprint(table: &[VarDef]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut i = 0;
    while i < table.len() {
        let d = &table[i];
        h = fnv1a(h, d.name.as_bytes());
        h = fnv1a(
            h,
            &[
                d.var.kind as u8,
                d.var.len as u8,
                d.causality as u8,
                d.variability as u8,
                0xff,
            ],
        );
        i += 1;
    }
    h
}

/// The GUID (instantiation token) of a model, derived from what it must change with: the
/// fingerprint of its variable table, its model identifier and the version of its FMU-state
/// layout (which a serialized state is checked against). Written as
/// `{xxxxxxxx-xxxx-4xxx-8xxx-xxxxxxxxxxxx}`, the shape of an RFC 4122 version-4 GUID. Use it
/// through [`crate::guid!`], which makes the `&'static str`.
pub const fn guid_bytes(identifier: &str, table: &[VarDef], state_version: u32) -> [u8; 38] {
    derived_token(identifier, table, state_version, b"")
}

/// The FMI 3.0 instantiation token of a model: derived as its GUID is, with the edition mixed
/// in, so that the two editions' FMU states and descriptions are never taken for each other.
/// Use it through [`crate::instantiation_token!`].
pub const fn instantiation_token_bytes(
    identifier: &str,
    table: &[VarDef],
    state_version: u32,
) -> [u8; 38] {
    derived_token(identifier, table, state_version, b"fmi3")
}

const fn derived_token(
    identifier: &str,
    table: &[VarDef],
    state_version: u32,
    edition: &[u8],
) -> [u8; 38] {
    let table_print = fingerprint(table);
    let first = fnv1a(fnv1a(table_print, identifier.as_bytes()), edition);
    let second = fnv1a(
        fnv1a(first, &state_version.to_le_bytes()),
        &table_print.to_le_bytes(),
    );
    let mut hex = [0u8; 32];
    let mut k = 0;
    while k < 16 {
        let word = if k < 8 { first } else { second };
        let byte = (word >> ((k % 8) * 8)) as u8;
        hex[2 * k] = byte >> 4;
        hex[2 * k + 1] = byte & 0xf;
        k += 1;
    }
    hex[12] = 4; // version 4
    hex[16] = 8 | (hex[16] & 3); // variant 10xx
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut out = [0u8; 38];
    out[0] = b'{';
    out[37] = b'}';
    let (mut from, mut to) = (0, 1);
    while from < 32 {
        if matches!(to, 9 | 14 | 19 | 24) {
            out[to] = b'-';
            to += 1;
        }
        out[to] = DIGITS[hex[from] as usize];
        from += 1;
        to += 1;
    }
    out
}

/// The GUID of a model as a `&'static str`, from [`guid_bytes`]: for `ModelInfo::guid`,
/// `fmi_layer::guid!("ArmPlant", TABLE, STATE_VERSION)`.
#[macro_export]
macro_rules! guid {
    ($identifier:expr, $table:expr, $state_version:expr) => {{
        const BYTES: [u8; 38] = $crate::variables::guid_bytes($identifier, $table, $state_version);
        match ::core::str::from_utf8(&BYTES) {
            Ok(guid) => guid,
            Err(_) => panic!("a derived GUID is ASCII"),
        }
    }};
}

/// How value references address the table (see the module's documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Addressing {
    /// FMI 2.0: one reference per scalar element.
    Scalars,
    /// FMI 3.0: one reference per variable, arrays included; 0 is `time`.
    Arrays,
}

/// The FMI 3.0 value reference of `time`.
pub const TIME_VR: u32 = 0;

/// The FMI 3.0 value reference of a table entry.
pub const fn array_vr(var: Var) -> u32 {
    var.index as u32 + 1
}

/// The FMI 3.0 instantiation token of a model as a `&'static str`, from
/// [`instantiation_token_bytes`]: for `ModelInfo::instantiation_token`.
#[macro_export]
macro_rules! instantiation_token {
    ($identifier:expr, $table:expr, $state_version:expr) => {{
        const BYTES: [u8; 38] =
            $crate::variables::instantiation_token_bytes($identifier, $table, $state_version);
        match ::core::str::from_utf8(&BYTES) {
            Ok(token) => token,
            Err(_) => panic!("a derived token is ASCII"),
        }
    }};
}

/// What a value reference resolves to.
#[derive(Clone, Debug)]
pub enum Target {
    /// The independent variable (FMI 3.0's `time`).
    Time,
    /// Elements of a table entry.
    Elements(&'static VarDef, std::ops::Range<usize>),
}

/// What a value reference points to.
#[derive(Clone, Copy, Debug)]
pub struct Slot {
    pub def: usize,
    pub element: usize,
}

/// Maps value references to table entries; built once per instance.
#[derive(Clone, Debug)]
pub struct Layout {
    table: &'static [VarDef],
    by_vr: Vec<Slot>,
    counts: [usize; 3],
}

impl Layout {
    pub fn new(table: &'static [VarDef]) -> Self {
        let mut by_vr = Vec::new();
        let mut counts = [0; 3];
        for (def, d) in table.iter().enumerate() {
            counts[d.var.kind as usize] += d.var.len;
            for element in 0..d.var.len {
                by_vr.push(Slot { def, element });
            }
        }
        Layout {
            table,
            by_vr,
            counts,
        }
    }

    pub fn table(&self) -> &'static [VarDef] {
        self.table
    }

    /// The table entry and element of a value reference, if it is one of `kind`.
    #[inline(always)]
    pub fn lookup(&self, vr: u32, kind: Kind) -> Result<(&'static VarDef, usize), String> {
        match self.by_vr.get(vr as usize) {
            Some(slot) if self.table[slot.def].var.kind == kind => {
                Ok((&self.table[slot.def], slot.element))
            }
            _ => Err(self.refusal(vr, kind, Addressing::Scalars)),
        }
    }

    /// What `vr` addresses, if it is a variable of `kind`. (On every get and set: the refusal's
    /// message is made out of line, so that this inlines.)
    #[inline(always)]
    pub fn resolve(&self, vr: u32, kind: Kind, addressing: Addressing) -> Result<Target, String> {
        match addressing {
            Addressing::Scalars => {
                let (def, k) = self.lookup(vr, kind)?;
                Ok(Target::Elements(def, k..k + 1))
            }
            Addressing::Arrays if vr == TIME_VR && kind == Kind::Real => Ok(Target::Time),
            Addressing::Arrays => match self.table.get((vr as usize).wrapping_sub(1)) {
                Some(def) if vr != TIME_VR && def.var.kind == kind => {
                    Ok(Target::Elements(def, 0..def.var.len))
                }
                _ => Err(self.refusal(vr, kind, addressing)),
            },
        }
    }

    /// Why `vr` does not address a variable of `kind`.
    #[cold]
    #[inline(never)]
    fn refusal(&self, vr: u32, kind: Kind, addressing: Addressing) -> String {
        let found = match addressing {
            Addressing::Scalars => self.by_vr.get(vr as usize).map(|slot| {
                let def = &self.table[slot.def];
                (
                    def.element_name(slot.element),
                    format!("{:?}", def.var.kind),
                    format!("a {kind:?}"),
                )
            }),
            Addressing::Arrays if vr == TIME_VR => {
                Some(("time".into(), "Float64".into(), kind.fmi3_name().into()))
            }
            Addressing::Arrays => self.table.get(vr as usize - 1).map(|def| {
                let name = def.var.kind.fmi3_name();
                (def.name.to_string(), name.into(), kind.fmi3_name().into())
            }),
        };
        match found {
            Some((name, is, wanted)) => {
                format!("value reference {vr} ({name}) is a {is} variable, not {wanted}")
            }
            None => format!("unknown value reference {vr}"),
        }
    }

    /// The name and FMI 3.0 type of what `vr` addresses, if anything (for messages).
    pub fn describe(
        &self,
        vr: u32,
        addressing: Addressing,
    ) -> Option<(&'static str, &'static str)> {
        [Kind::Real, Kind::Integer, Kind::Boolean]
            .into_iter()
            .find_map(|kind| match self.resolve(vr, kind, addressing) {
                Ok(Target::Time) => Some(("time", "Float64")),
                Ok(Target::Elements(def, _)) => Some((def.name, kind.fmi3_name())),
                Err(_) => None,
            })
    }

    pub fn start_values(&self) -> Values {
        let mut v = Values {
            real: vec![0.0; self.counts[Kind::Real as usize]],
            integer: vec![0; self.counts[Kind::Integer as usize]],
            boolean: vec![false; self.counts[Kind::Boolean as usize]],
        };
        for d in self.table {
            for k in 0..d.var.len {
                let s = d.start_value(k).unwrap_or(0.0);
                let i = d.var.slot + k;
                match d.var.kind {
                    Kind::Real => v.real[i] = s,
                    Kind::Integer => v.integer[i] = s as i32,
                    Kind::Boolean => v.boolean[i] = s != 0.0,
                }
            }
        }
        v
    }

    /// True if the stored vectors have the lengths this table needs (checked on restore).
    pub fn fits(&self, v: &Values) -> bool {
        v.real.len() == self.counts[0]
            && v.integer.len() == self.counts[1]
            && v.boolean.len() == self.counts[2]
    }
}

/// The values of all variables, by kind. Models read parameters and inputs and write outputs
/// through the [`Var`] handles of their table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Values {
    pub real: Vec<f64>,
    pub integer: Vec<i32>,
    pub boolean: Vec<bool>,
}

impl Values {
    pub fn reals(&self, v: Var) -> &[f64] {
        debug_assert_eq!(v.kind, Kind::Real);
        &self.real[v.slot..v.slot + v.len]
    }

    pub fn reals_mut(&mut self, v: Var) -> &mut [f64] {
        debug_assert_eq!(v.kind, Kind::Real);
        &mut self.real[v.slot..v.slot + v.len]
    }

    /// A vector variable as a fixed-size array (panics if the length differs: a table bug).
    pub fn array<const N: usize>(&self, v: Var) -> [f64; N] {
        self.reals(v).try_into().expect("variable length")
    }

    pub fn set_array<const N: usize>(&mut self, v: Var, x: [f64; N]) {
        self.reals_mut(v).copy_from_slice(&x);
    }

    pub fn real(&self, v: Var) -> f64 {
        self.reals(v)[0]
    }

    pub fn set_real(&mut self, v: Var, x: f64) {
        self.reals_mut(v)[0] = x;
    }

    pub fn integer(&self, v: Var) -> i32 {
        debug_assert_eq!(v.kind, Kind::Integer);
        self.integer[v.slot]
    }

    pub fn boolean(&self, v: Var) -> bool {
        debug_assert_eq!(v.kind, Kind::Boolean);
        self.boolean[v.slot]
    }

    pub fn booleans(&self, v: Var) -> &[bool] {
        debug_assert_eq!(v.kind, Kind::Boolean);
        &self.boolean[v.slot..v.slot + v.len]
    }

    pub fn set_boolean(&mut self, v: Var, x: bool) {
        debug_assert_eq!(v.kind, Kind::Boolean);
        self.boolean[v.slot] = x;
    }

    /// Element `k` of a variable as a number, whatever its kind (for checks and messages).
    #[inline]
    pub fn number(&self, def: &VarDef, k: usize) -> f64 {
        let i = def.var.slot + k;
        match def.var.kind {
            Kind::Real => self.real[i],
            Kind::Integer => self.integer[i] as f64,
            Kind::Boolean => self.boolean[i] as u8 as f64,
        }
    }
}
