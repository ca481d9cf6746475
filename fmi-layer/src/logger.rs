//! Messages to the importer's logger, with the log categories of FMI 2.0 §2.1.5 (the same
//! categories in FMI 3.0, §2.3.5).

use crate::fmi2::ffi::{fmi2CallbackLogger, fmi2ComponentEnvironment};
use crate::fmi3::ffi::{fmi3InstanceEnvironment, fmi3LogMessageCallback};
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

/// The master's logging function, in the form of the edition the instance was made by.
enum Sink {
    Fmi2(fmi2CallbackLogger, fmi2ComponentEnvironment),
    Fmi3(fmi3LogMessageCallback, fmi3InstanceEnvironment),
}

/// Errors and fatal errors always reach the logger, so a master can tell why a call failed;
/// other messages only when debug logging is on and their category is enabled.
pub struct Logger {
    sink: Sink,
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
    /// A logger that calls an FMI 2.0 master's `fmi2CallbackLogger` (None: no logging).
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        instance_name: &str,
        debug: bool,
    ) -> Self {
        Self::with_sink(Sink::Fmi2(callback, environment), instance_name, debug)
    }

    /// A logger that calls an FMI 3.0 master's `fmi3LogMessageCallback` (None: no logging).
    pub fn fmi3(
        callback: fmi3LogMessageCallback,
        environment: fmi3InstanceEnvironment,
        instance_name: &str,
        debug: bool,
    ) -> Self {
        Self::with_sink(Sink::Fmi3(callback, environment), instance_name, debug)
    }

    fn with_sink(sink: Sink, instance_name: &str, debug: bool) -> Self {
        Logger {
            sink,
            instance_name: CString::new(instance_name).unwrap_or_default(),
            debug,
            enabled: [true; CATEGORIES.len()],
        }
    }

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
        let cat = category_of(status);
        if status < Status::Error && !(self.debug && self.enabled[cat]) {
            return;
        }
        let category = CString::new(CATEGORIES[cat].0).unwrap_or_default();
        match self.sink {
            Sink::Fmi2(Some(callback), environment) => {
                // fmi2CallbackLogger formats its message like printf.
                let escaped = message.replace('%', "%%").replace('\0', "");
                let msg = CString::new(escaped).unwrap_or_default();
                unsafe {
                    callback(
                        environment,
                        self.instance_name.as_ptr(),
                        status.code(),
                        category.as_ptr(),
                        msg.as_ptr(),
                    )
                }
            }
            Sink::Fmi3(Some(callback), environment) => {
                let msg = CString::new(message.replace('\0', "")).unwrap_or_default();
                unsafe { callback(environment, status.code(), category.as_ptr(), msg.as_ptr()) }
            }
            Sink::Fmi2(None, _) | Sink::Fmi3(None, _) => {}
        }
    }
}
