//! The FMI 2.0 front end: the C API, its types and modelDescription.xml.

pub mod api;
pub mod export;
pub mod ffi;
pub mod xml;
