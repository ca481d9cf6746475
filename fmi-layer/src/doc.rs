//! documentation/index.html, written from the model's description and variable table.

use crate::fmi2::xml::fmt_real;
use crate::instance::Edition;
use crate::model::Model;
use crate::variables::{array_vr, Causality};

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn section(title: &str, causality: Causality, table: &[crate::VarDef], edition: Edition) -> String {
    let mut rows = String::new();
    for d in table.iter().filter(|d| d.causality == causality) {
        let name = if d.var.len == 1 {
            d.name.to_string()
        } else {
            format!("{}[1..{}]", d.name, d.var.len)
        };
        let start = match (0..d.var.len)
            .map(|k| d.start_value(k))
            .collect::<Option<Vec<_>>>()
        {
            Some(v) if v.windows(2).all(|w| w[0] == w[1]) => fmt_real(v[0]),
            Some(v) => v
                .iter()
                .map(|x| fmt_real(*x))
                .collect::<Vec<_>>()
                .join(", "),
            None => String::new(),
        };
        let range = match (d.min, d.max) {
            (None, None) => String::new(),
            (a, b) => format!(
                "[{}, {}]",
                a.map(fmt_real).unwrap_or("−∞".into()),
                b.map(fmt_real).unwrap_or("∞".into())
            ),
        };
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{:?}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(&name),
            d.var.kind,
            escape(d.unit.unwrap_or("")),
            escape(&start),
            escape(&range),
            match edition {
                Edition::Fmi2 => d.var.vr,
                Edition::Fmi3 => array_vr(d.var),
            },
            escape(&d.description.replace("{k}", "k")),
            escape(d.source),
        ));
    }
    if rows.is_empty() {
        return String::new();
    }
    let vr_column = match edition {
        Edition::Fmi2 => "first vr",
        Edition::Fmi3 => "vr",
    };
    format!(
        "<h2>{title}</h2>\n<table>\n<tr><th>name</th><th>type</th><th>unit</th><th>start</th><th>range</th><th>{vr_column}</th><th>description</th><th>source</th></tr>\n{rows}</table>\n"
    )
}

/// The complete documentation page of `M`, for the FMI 2.0 or the FMI 3.0 edition (they differ
/// in the value references and the token).
pub fn index_html<M: Model>(edition: Edition) -> String {
    let info = &M::INFO;
    let t = info.variables;
    let edition_line = match edition {
        Edition::Fmi2 => format!(
            "FMI 2.0 Co-Simulation, model identifier <code>{}</code>, GUID <code>{}</code>",
            escape(info.model_identifier),
            escape(info.guid)
        ),
        Edition::Fmi3 => format!(
            "FMI 3.0 edition (arrays: one value reference per vector), model identifier <code>{}</code>, \
             instantiation token <code>{}</code>",
            escape(info.model_identifier),
            escape(info.instantiation_token)
        ),
    };
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{name}</title>\n\
         <style>body{{font-family:sans-serif;max-width:60em;margin:auto}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left}}</style></head>\n<body>\n\
         <h1>{name}</h1>\n<p>{desc}</p>\n<p>{edition_line}, version {version}.</p>\n{doc}\n{inputs}{outputs}{params}</body>\n</html>\n",
        name = escape(info.model_name),
        desc = escape(info.description),
        version = escape(info.version),
        doc = info.documentation,
        inputs = section("Inputs", Causality::Input, t, edition),
        outputs = section("Outputs", Causality::Output, t, edition),
        params = section("Parameters", Causality::Parameter, t, edition),
    )
}
