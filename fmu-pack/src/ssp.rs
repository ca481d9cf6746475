//! The SSP 1.0 file (`ArmLoop.ssp`): SystemStructure.ssd wiring the two FMUs per docs/interface.md
//! (plant q_meas, qd_meas → controller; controller V → plant) with the default scenario's
//! parameters (thesis Table 5 set 4, motor mode, observer on with positions only, the thesis's
//! initial estimate), and both FMUs under resources/.

use quick_xml::escape::escape;
use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;

const NS: &str = r#"xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues""#;

/// (signal, from, to, unit): every connection of docs/interface.md's Coupling, motor mode.
const SIGNALS: &[(&str, &str, &str, &str)] = &[
    ("q_meas", "plant", "controller", "rad"),
    ("qd_meas", "plant", "controller", "rad/s"),
    ("V", "controller", "plant", "V"),
];

/// The default scenario's parameters: the FMUs' defaults are already set 4 in motor mode with
/// the observer on positions only; the initial estimate is the thesis's.
const CONTROLLER_PARAMETERS: &[(&str, f64)] = &[
    ("x_hat0[1]", 0.1),
    ("x_hat0[2]", 0.05),
    ("x_hat0[3]", 0.1),
    ("x_hat0[4]", 0.05),
    ("x_hat0[5]", 0.1),
    ("x_hat0[6]", 0.05),
];

fn component(
    out: &mut String,
    name: &str,
    fmu: &str,
    parameters: &[(&str, f64)],
    integer_parameters: &[(&str, i32)],
) {
    let _ = writeln!(
        out,
        r#"      <ssd:Component name="{name}" source="resources/{fmu}.fmu" type="application/x-fmu-sharedlibrary">"#
    );
    out.push_str("        <ssd:Connectors>\n");
    for (signal, from, to, unit) in SIGNALS {
        let kind = if *from == name {
            "output"
        } else if *to == name {
            "input"
        } else {
            continue;
        };
        for k in 1..=3 {
            let _ = writeln!(
                out,
                r#"          <ssd:Connector name="{}" kind="{kind}"><ssc:Real unit="{}"/></ssd:Connector>"#,
                escape(format!("{signal}[{k}]")),
                escape(*unit)
            );
        }
    }
    out.push_str("        </ssd:Connectors>\n");
    out.push_str("        <ssd:ParameterBindings>\n          <ssd:ParameterBinding>\n            <ssd:ParameterValues>\n");
    let _ = writeln!(
        out,
        r#"              <ssv:ParameterSet version="1.0" name="{name}">"#
    );
    out.push_str("                <ssv:Parameters>\n");
    for (p, v) in integer_parameters {
        let _ = writeln!(
            out,
            r#"                  <ssv:Parameter name="{}"><ssv:Integer value="{v}"/></ssv:Parameter>"#,
            escape(*p)
        );
    }
    for (p, v) in parameters {
        let _ = writeln!(
            out,
            r#"                  <ssv:Parameter name="{}"><ssv:Real value="{v}"/></ssv:Parameter>"#,
            escape(*p)
        );
    }
    out.push_str("                </ssv:Parameters>\n              </ssv:ParameterSet>\n");
    out.push_str("            </ssd:ParameterValues>\n          </ssd:ParameterBinding>\n        </ssd:ParameterBindings>\n");
    out.push_str("      </ssd:Component>\n");
}

/// SystemStructure.ssd.
pub fn system_structure() -> String {
    let mut out = String::new();
    let _ = writeln!(out, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        out,
        r#"<ssd:SystemStructureDescription {NS} version="1.0" name="ArmLoop">"#
    );
    out.push_str(
        "  <ssd:System name=\"ArmLoop\" description=\"SdreController driving ArmPlant through its DC motors (docs/interface.md Coupling)\">\n    <ssd:Elements>\n",
    );
    component(&mut out, "plant", "ArmPlant", &[], &[("actuator_mode", 0)]);
    component(
        &mut out,
        "controller",
        "SdreController",
        CONTROLLER_PARAMETERS,
        &[("output_mode", 0)],
    );
    out.push_str("    </ssd:Elements>\n    <ssd:Connections>\n");
    for (signal, from, to, _) in SIGNALS {
        for k in 1..=3 {
            let c = escape(format!("{signal}[{k}]"));
            let _ = writeln!(
                out,
                r#"      <ssd:Connection startElement="{from}" startConnector="{c}" endElement="{to}" endConnector="{c}"/>"#
            );
        }
    }
    out.push_str("    </ssd:Connections>\n  </ssd:System>\n");
    out.push_str("  <ssd:DefaultExperiment startTime=\"0\" stopTime=\"3\"/>\n</ssd:SystemStructureDescription>\n");
    out
}

/// Writes `<fmu_dir>/ArmLoop.ssp` from the packaged FMUs in `fmu_dir`.
pub fn write(fmu_dir: &Path) -> Result<PathBuf, String> {
    let path = fmu_dir.join("ArmLoop.ssp");
    let file =
        fs::File::create(&path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let err = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
    zip.start_file("SystemStructure.ssd", options)
        .map_err(|e| err(&e))?;
    zip.write_all(system_structure().as_bytes())
        .map_err(|e| err(&e))?;
    for fmu in ["ArmPlant", "SdreController"] {
        let bytes = fs::read(fmu_dir.join(format!("{fmu}.fmu"))).map_err(|e| err(&e))?;
        // An FMU is already compressed.
        let stored =
            SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
        zip.start_file(format!("resources/{fmu}.fmu"), stored)
            .map_err(|e| err(&e))?;
        zip.write_all(&bytes).map_err(|e| err(&e))?;
    }
    zip.finish().map_err(|e| err(&e))?;
    Ok(path)
}
