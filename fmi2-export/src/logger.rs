//! Messages to the importer's logger, with the log categories of FMI 2.0 §2.1.5.

use crate::ffi::{fmi2CallbackLogger, fmi2ComponentEnvironment};
use crate::status::Status;
use std::ffi::CString;

/// The categories declared in every modelDescription.xml this layer writes.
pub const CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Initialization, parameter values and other events",
    ),
    ("logStatusWarning", "Messages that come with fmi2Warning"),
    ("logStatusDiscard", "Messages that come with fmi2Discard"),
    ("logStatusError", "Messages that come with fmi2Error"),
    ("logStatusFatal", "Messages that come with fmi2Fatal"),
];

/// Errors and fatal errors always reach the logger, so a master can tell why a call failed;
/// other messages only when debug logging is on and their category is enabled.
pub struct Logger {
    callback: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    debug: bool,
    enabled: [bool; CATEGORIES.len()],
}

fn category_of(status: Status) -> usize {
    match status {
        Status::Ok => 0,
        Status::Warning => 1,
        Status::Discard => 2,
        Status::Error => 3,
        Status::Fatal => 4,
    }
}

impl Logger {
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        instance_name: &str,
        debug: bool,
    ) -> Self {
        Logger {
            callback,
            environment,
            instance_name: CString::new(instance_name).unwrap_or_default(),
            debug,
            enabled: [true; CATEGORIES.len()],
        }
    }

    /// fmi2SetDebugLogging: no categories means all of them. Unknown names are refused and
    /// nothing changes.
    pub fn configure(&mut self, on: bool, categories: &[String]) -> Result<(), String> {
        let mut enabled = if categories.is_empty() {
            [true; CATEGORIES.len()]
        } else {
            self.enabled
        };
        for name in categories {
            let i = CATEGORIES
                .iter()
                .position(|(c, _)| c == name)
                .ok_or_else(|| {
                    let known: Vec<_> = CATEGORIES.iter().map(|c| c.0).collect();
                    format!(
                        "unknown log category '{name}' (known: {})",
                        known.join(", ")
                    )
                })?;
            enabled[i] = on;
        }
        if categories.is_empty() {
            self.debug = on;
        } else {
            self.debug = self.debug || on;
        }
        self.enabled = enabled;
        Ok(())
    }

    pub fn log(&self, status: Status, message: &str) {
        let Some(callback) = self.callback else {
            return;
        };
        let cat = category_of(status);
        if status < Status::Error && !(self.debug && self.enabled[cat]) {
            return;
        }
        // The logger treats the message as a printf format: escape '%' and drop NULs.
        let escaped = message.replace('%', "%%").replace('\0', "");
        let msg = CString::new(escaped).unwrap_or_default();
        let category = CString::new(CATEGORIES[cat].0).unwrap_or_default();
        // SAFETY: the callback and environment came from fmi2Instantiate; all strings are valid
        // NUL-terminated C strings that outlive the call, and no varargs are passed.
        unsafe {
            callback(
                self.environment,
                self.instance_name.as_ptr(),
                status.code(),
                category.as_ptr(),
                msg.as_ptr(),
            )
        }
    }
}
