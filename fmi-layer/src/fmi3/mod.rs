//! The FMI 3.0 front end: the C API, its types and modelDescription.xml, over the same core as
//! the FMI 2.0 one.

pub mod api;
pub mod export;
pub mod ffi;
pub mod xml;
