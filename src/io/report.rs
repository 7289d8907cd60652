//! `report.html`: one self-contained page for a run folder: the result
//! table, every picture (SVG inline, PNG as base64 data), the comparison
//! with measurements, the case, the derived setup, the protocol and the
//! timing. It references nothing outside itself (no URL, no script, no
//! font file), so it opens in a browser with no network.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::height_dir;
use super::outputs::{CROSS_SECTION, FIELD_MAPS, HISTORY, PRINCIPAL, SPREAD};

/// Escape text for HTML.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut o = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        o.push(A[(n >> 18) as usize & 63] as char);
        o.push(A[(n >> 12) as usize & 63] as char);
        o.push(if chunk.len() > 1 {
            A[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        o.push(if chunk.len() > 2 {
            A[n as usize & 63] as char
        } else {
            '='
        });
    }
    o
}

/// An SVG file's text made fit to sit inside HTML: no XML declaration, no
/// namespace URL (HTML knows inline SVG), scaled to the page width.
pub fn inline_svg(svg: &str) -> String {
    let mut s = svg.trim_start();
    if s.starts_with("<?xml")
        && let Some(end) = s.find("?>")
    {
        s = s[end + 2..].trim_start();
    }
    s.replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1)
        .replacen("<svg ", "<svg style=\"max-width:100%;height:auto\" ", 1)
}

/// One picture found in the run folder.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// An id unique in the page ("spread_vs_h", "h_5mm-cross_section").
    pub id: String,
    /// The picture file.
    pub path: PathBuf,
    /// Its caption.
    pub caption: String,
}

/// The picture `stem` in `dir`: its SVG, else its PNG, if either exists.
fn find(dir: &Path, stem: &str, id: String, caption: String) -> Option<Figure> {
    ["svg", "png"]
        .iter()
        .map(|ext| dir.join(format!("{stem}.{ext}")))
        .find(|p| p.exists())
        .map(|path| Figure { id, path, caption })
}

fn embed(f: &Figure) -> std::io::Result<String> {
    let body = if f.path.extension().is_some_and(|e| e == "svg") {
        inline_svg(&std::fs::read_to_string(&f.path)?)
    } else {
        format!(
            "<img alt=\"{}\" src=\"data:image/png;base64,{}\">",
            esc(&f.caption),
            base64(&std::fs::read(&f.path)?)
        )
    };
    Ok(format!(
        "<figure id=\"fig-{}\">\n{body}\n<figcaption>{} <span class=\"file\">({})</span></figcaption>\n</figure>\n",
        esc(&f.id),
        esc(&f.caption),
        esc(&f
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default())
    ))
}

/// Every picture of the run folder `dir` for the heights of `summary`.
pub fn figures(dir: &Path, summary: &Value) -> Vec<Figure> {
    let mut out = Vec::new();
    out.extend(find(
        dir,
        SPREAD,
        SPREAD.into(),
        "Spread w versus height h: the model, Wilson's curve and the measurements given.".into(),
    ));
    for r in summary["results"].as_array().into_iter().flatten() {
        let Some(h) = r["h_mm"].as_f64() else {
            continue;
        };
        let d = height_dir(h);
        let hd = dir.join(&d);
        out.extend(find(
            &hd,
            CROSS_SECTION,
            format!("{d}-{CROSS_SECTION}"),
            format!("Cross-section at h = {h} mm: the filaments to scale on the bar, with the spread width."),
        ));
        for (column, caption) in FIELD_MAPS {
            let stem = format!("field_{column}");
            out.extend(find(
                &hd,
                &stem,
                format!("{d}-{stem}"),
                format!(
                    "Field map at h = {h} mm: {caption}, per Voronoi cell (grey: cells left out)."
                ),
            ));
        }
        out.extend(find(
            &hd,
            PRINCIPAL,
            format!("{d}-{PRINCIPAL}"),
            format!("Principal stresses at h = {h} mm, normalised by the pressure, over the pressure map: white compression, red tension (thesis fig. 4.42–4.45)."),
        ));
        out.extend(find(
            &hd,
            HISTORY,
            format!("{d}-{HISTORY}"),
            format!("Relaxation at h = {h} mm: spread and stopping measure per iteration."),
        ));
    }
    out
}

fn num(v: &Value, digits: usize) -> String {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if n.is_f64() => {
                if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
                    format!("{x:.*e}", digits.min(4))
                } else {
                    format!("{x:.digits$}")
                }
            }
            _ => n.to_string(),
        },
        Value::Bool(b) => if *b { "yes" } else { "NO" }.into(),
        Value::Null => "–".into(),
        Value::String(s) => esc(s),
        other => esc(&other.to_string()),
    }
}

fn table(out: &mut String, head: &[&str], rows: &[Vec<String>]) {
    out.push_str("<table>\n<tr>");
    for h in head {
        let _ = write!(out, "<th>{}</th>", esc(h));
    }
    out.push_str("</tr>\n");
    for r in rows {
        out.push_str("<tr>");
        for c in r {
            let _ = write!(out, "<td>{c}</td>");
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
}

/// The bars of a line at one height (`chains.bars` of its result), a row
/// each; nothing for the thesis's one bar.
fn bars_table(out: &mut String, bars: &Value) {
    let Some(bars) = bars.as_array().filter(|b| b.len() > 1) else {
        return;
    };
    let rows: Vec<Vec<String>> = bars
        .iter()
        .enumerate()
        .map(|(k, b)| {
            let mut row = vec![k.to_string()];
            row.extend(
                [
                    ("z_mm", 2),
                    ("side", 0),
                    ("radius_mm", 2),
                    ("apex_mm", 2),
                    ("wrap_deg", 3),
                    ("spread_mm", 4),
                    ("depth_mm", 4),
                    ("force_n", 4),
                ]
                .map(|(key, digits)| num(&b[key], digits)),
            );
            row
        })
        .collect();
    table(
        out,
        &[
            "bar",
            "z (mm)",
            "side",
            "R (mm)",
            "apex (mm)",
            "wrap (°)",
            "spread (mm)",
            "depth (mm)",
            "push (N)",
        ],
        &rows,
    );
}

/// A JSON object as `key = value` lines in TOML style, tables as sections.
fn toml_like(v: &Value) -> String {
    fn value(v: &Value) -> String {
        match v {
            Value::String(s) => format!("{s:?}"),
            Value::Array(a) => format!("[{}]", a.iter().map(value).collect::<Vec<_>>().join(", ")),
            other => other.to_string(),
        }
    }
    fn section(out: &mut String, prefix: &str, obj: &serde_json::Map<String, Value>) {
        for (k, v) in obj {
            if !v.is_object() && !v.is_null() {
                let _ = writeln!(out, "{k} = {}", value(v));
            }
        }
        // Tables in the case file's own order, then any others.
        let order = ["setup", "tow", "model", "solver", "output"];
        let mut tables: Vec<(&String, &serde_json::Map<String, Value>)> = obj
            .iter()
            .filter_map(|(k, v)| v.as_object().map(|o| (k, o)))
            .collect();
        tables.sort_by_key(|(k, _)| order.iter().position(|o| o == k).unwrap_or(order.len()));
        for (k, inner) in tables {
            let name = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            let _ = writeln!(out, "\n[{name}]");
            section(out, &name, inner);
        }
    }
    let mut out = String::new();
    if let Value::Object(o) = v {
        section(&mut out, "", o);
    }
    out
}

const STYLE: &str = "
body { font-family: 'DejaVu Sans', Arial, Helvetica, sans-serif; max-width: 1200px; margin: 1.5em auto; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.8em; }
h3 { font-size: 1.05em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.55em; text-align: right; }
th { background: #f0f0f0; }
td:last-child, th:last-child { text-align: right; }
figure { margin: 1em 0; }
figcaption { font-size: 0.9em; color: #444; }
.file { color: #888; }
pre { background: #f7f7f7; border: 1px solid #ddd; padding: 0.7em; overflow-x: auto; font-size: 0.85em; }
.note { color: #555; font-size: 0.9em; }
.bad { color: #b00; font-weight: bold; }
nav a { margin-right: 1em; }
";

/// The report page for the run folder `dir` with its parsed `summary.json`.
pub fn render(dir: &Path, summary: &Value) -> std::io::Result<String> {
    let case = &summary["case"];
    let protocol = &summary["protocol"];
    let results: Vec<&Value> = summary["results"]
        .as_array()
        .into_iter()
        .flatten()
        .collect();
    let name = case["name"].as_str().unwrap_or("run");
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>towspread report: {}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        esc(name)
    );
    let _ = writeln!(h, "<h1>towspread report: {}</h1>", esc(name));
    let _ = writeln!(
        h,
        "<p class=\"note\">{} {} · run folder <code>{}</code> · solver <b>{}</b> · {} particles{}</p>",
        esc(summary["program"].as_str().unwrap_or("towspread")),
        esc(summary["version"].as_str().unwrap_or("")),
        esc(&dir.display().to_string()),
        esc(protocol["solver"].as_str().unwrap_or("?")),
        num(&case["model"]["particles"], 0),
        if summary["complete"] == Value::Bool(true) {
            String::new()
        } else {
            " · <span class=\"bad\">incomplete run</span>".into()
        }
    );
    h.push_str("<nav><a href=\"#results\">Results</a><a href=\"#measurements\">Measurements</a><a href=\"#heights\">Heights</a><a href=\"#case\">Case</a><a href=\"#setup\">Derived setup</a><a href=\"#protocol\">Protocol</a><a href=\"#timing\">Timing</a></nav>\n");

    // Results.
    h.push_str("<h2 id=\"results\">Results</h2>\n");
    let cols: [(&str, &str, usize); 14] = [
        ("h mm", "h_mm", 2),
        ("β deg", "beta_deg", 3),
        ("spread w mm", "spread_mm", 4),
        ("w95 mm", "spread95_mm", 4),
        ("w99 mm", "spread99_mm", 4),
        ("Wilson mm", "wilson_mm", 4),
        ("thickness mm", "thickness_mm", 4),
        ("layers", "layers", 2),
        ("contacts", "contacts", 0),
        ("bar contacts", "bar_contacts", 0),
        ("iterations", "iterations", 0),
        ("converged", "converged", 0),
        ("max residual", "max_residual", 2),
        ("time s", "seconds", 2),
    ];
    let rows: Vec<Vec<String>> = results
        .iter()
        .map(|r| cols.iter().map(|(_, k, d)| num(&r[*k], *d)).collect())
        .collect();
    table(&mut h, &cols.iter().map(|c| c.0).collect::<Vec<_>>(), &rows);
    h.push_str("<p class=\"note\">w = max(x + a) − min(x − a); w95/w99: the narrowest window holding 95 %/99 % of the filaments; Wilson: w = (12 A h)^(1/3); max residual: largest |F_i| over the mean external load per particle.</p>\n");
    let figs = figures(dir, summary);
    for f in figs.iter().filter(|f| f.id == SPREAD) {
        h.push_str(&embed(f)?);
    }

    measurements_section(&mut h, &summary["measurements"]);

    // Per height.
    h.push_str("<h2 id=\"heights\">Heights</h2>\n");
    for r in &results {
        let hv = r["h_mm"].as_f64().unwrap_or(f64::NAN);
        let d = height_dir(hv);
        let _ = writeln!(
            h,
            "<h3 id=\"{}\">h = {} mm: spread {} mm, {} iterations{}</h3>",
            esc(&d),
            num(&r["h_mm"], 2),
            num(&r["spread_mm"], 4),
            num(&r["iterations"], 0),
            if r["converged"] == Value::Bool(false) {
                " · <span class=\"bad\">not converged</span>"
            } else {
                ""
            }
        );
        bars_table(&mut h, &r["chains"]["bars"]);
        for f in figs.iter().filter(|f| f.id.starts_with(&format!("{d}-"))) {
            h.push_str(&embed(f)?);
        }
    }

    // Case.
    h.push_str("<h2 id=\"case\">Case</h2>\n<p class=\"note\">Every key as run (defaults filled in); the reference is docs/case-file.md.</p>\n");
    let _ = writeln!(h, "<pre>{}</pre>", esc(&toml_like(case)));

    // Derived setup.
    h.push_str("<h2 id=\"setup\">Derived setup</h2>\n");
    let n = &protocol["numerics"];
    let rows = vec![
        vec![
            "particle radius a".into(),
            num(&protocol["particle_radius_um"], 4),
            "µm".into(),
        ],
        vec![
            "filaments per particle n/N".into(),
            num(&protocol["filaments_per_particle"], 3),
            "".into(),
        ],
        vec![
            "contact stiffness k".into(),
            num(&n["stiffness"], 4),
            "N/m".into(),
        ],
        vec![
            "contact time t_c".into(),
            num(&n["contact_time"], 4),
            "s".into(),
        ],
        vec!["time step Δt".into(), num(&n["time_step"], 4), "s".into()],
        vec![
            "restitution ε (particle, bar)".into(),
            format!(
                "{}, {}",
                num(&n["restitution"], 3),
                num(&n["wall_restitution"], 3)
            ),
            "".into(),
        ],
        vec![
            "settling height".into(),
            num(&protocol["settle_height_mm"], 2),
            "mm".into(),
        ],
        vec!["threads".into(), num(&protocol["threads"], 0), "".into()],
    ];
    table(&mut h, &["quantity", "value", "unit"], &rows);
    let rows: Vec<Vec<String>> = results
        .iter()
        .map(|r| {
            vec![
                num(&r["h_mm"], 2),
                num(&r["beta_deg"], 3),
                num(&r["free_length_mm"], 3),
                num(&r["contact_length_mm"], 4),
                num(&r["wilson_mm"], 4),
                num(&r["virtual_damping"], 3),
            ]
        })
        .collect();
    table(
        &mut h,
        &[
            "h mm",
            "half wrap angle β deg",
            "free length d mm",
            "contact length h_p mm",
            "Wilson w mm",
            "virtual damping kg/s",
        ],
        &rows,
    );

    // Protocol.
    h.push_str("<h2 id=\"protocol\">Protocol</h2>\n");
    let _ = writeln!(
        h,
        "<p>Solver <b>{}</b>. The bundle is settled at h = {} mm, then the heights are run in order, each from the previous equilibrium.</p>",
        esc(protocol["solver"].as_str().unwrap_or("?")),
        num(&protocol["settle_height_mm"], 2)
    );
    let choice = &protocol["choice"];
    if let Some(reason) = choice["reason"].as_str() {
        let _ = writeln!(h, "<p>Relaxer: {}.</p>", esc(reason));
    }
    if let Some(warning) = choice["warning"].as_str() {
        let _ = writeln!(h, "<p class=\"warn\">Warning: {}.</p>", esc(warning));
    }
    let settled = &summary["settled"];
    if settled.is_object() {
        let _ = writeln!(
            h,
            "<p>Settling: spread {} mm after {} iterations ({} s), converged: {}.</p>",
            num(&settled["spread_mm"], 4),
            num(&settled["iterations"], 0),
            num(&settled["seconds"], 2),
            num(&settled["converged"], 0)
        );
    }
    let _ = writeln!(h, "<pre>{}</pre>", esc(&toml_like(&protocol["parameters"])));

    // Timing.
    h.push_str("<h2 id=\"timing\">Timing</h2>\n");
    let mut rows = Vec::new();
    if settled.is_object() {
        rows.push(vec!["settling".into(), num(&settled["seconds"], 3)]);
    }
    for r in &results {
        rows.push(vec![
            format!("h = {} mm", num(&r["h_mm"], 2)),
            num(&r["seconds"], 3),
        ]);
    }
    let t = &summary["timing"];
    if t.is_object() {
        rows.push(vec![
            "pictures and ParaView files".into(),
            num(&t["output_seconds"], 3),
        ]);
        rows.push(vec![
            "<b>whole run</b>".into(),
            format!("<b>{}</b>", num(&t["total_seconds"], 3)),
        ]);
    }
    table(&mut h, &["stage", "wall time s"], &rows);
    h.push_str("</body>\n</html>\n");
    Ok(h)
}

/// The comparison with measurements (`summary.json`'s `measurements`, a
/// run's or an ensemble's: the latter with the seeds' sd per height).
fn measurements_section(h: &mut String, m: &Value) {
    h.push_str("<h2 id=\"measurements\">Comparison with measurements</h2>\n");
    if !m.is_object() {
        h.push_str("<p class=\"note\">No measurements were given (<code>towspread run … --measurements FILE.csv</code> or <code>towspread report DIR --measurements FILE.csv</code>).</p>\n");
        return;
    }
    let ensemble = m["rows"]
        .as_array()
        .into_iter()
        .flatten()
        .any(|r| r.get("model_sd_mm").is_some());
    let _ = writeln!(
        h,
        "<p>Measurements: <code>{}</code>. Model: {}. Deviation = model − measured; % of the measured value. Matching: {}.</p>",
        esc(m["source"].as_str().unwrap_or("")),
        esc(m["model_quantity"].as_str().unwrap_or("spread_mm")),
        esc(m["matching"].as_str().unwrap_or(""))
    );
    let rows: Vec<Vec<String>> = m["rows"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|r| {
            let mut row = vec![
                num(&r["h_mm"], 2),
                num(&r["measured_mm"], 3),
                num(&r["sd_mm"], 3),
                num(&r["label"], 0),
                num(&r["matched"], 0).replace('_', " "),
                num(&r["model_mm"], 4),
            ];
            if ensemble {
                row.push(num(&r["model_sd_mm"], 4));
            }
            row.push(num(&r["deviation_mm"], 4));
            row.push(match r["deviation_percent"].as_f64() {
                Some(p) => format!("{p:+.2} %"),
                None => "–".into(),
            });
            if ensemble {
                row.push(match r["deviation_in_model_sd"].as_f64() {
                    Some(z) => format!("{z:+.1}"),
                    None => "–".into(),
                });
            }
            row.push(num(&r["within_sd"], 0));
            row
        })
        .collect();
    let mut head = vec![
        "h mm",
        "measured mm",
        "sd mm",
        "label",
        "matched",
        if ensemble {
            "model mean mm"
        } else {
            "model mm"
        },
    ];
    if ensemble {
        head.push("model sd mm (seeds)");
    }
    head.extend(["model − measured mm", "deviation"]);
    if ensemble {
        head.push("deviation / model sd");
    }
    head.push("within 1 sd");
    table(h, &head, &rows);
    match m["mean_absolute_percent_error"].as_f64() {
        Some(e) => {
            let _ = writeln!(
                h,
                "<p>Mean absolute percentage error over {} compared point(s): <b>{e:.2} %</b>.</p>",
                num(&m["compared"], 0)
            );
        }
        None => h.push_str(
            "<p>No measured height lies within the model's heights: nothing compared.</p>\n",
        ),
    }
}

/// The report of an ensemble's folder (its `summary.json` has an
/// `ensemble`): the statistics per height, the spread-versus-h picture
/// with its error bars and members, and a link to each member's folder
/// (its report when it has one).
pub fn render_ensemble(dir: &Path, summary: &Value) -> std::io::Result<String> {
    let name = summary["name"].as_str().unwrap_or("ensemble");
    let e = &summary["ensemble"];
    let seeds: Vec<&Value> = e["seeds"].as_array().into_iter().flatten().collect();
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>towspread ensemble: {}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        esc(name)
    );
    let _ = writeln!(h, "<h1>towspread ensemble: {}</h1>", esc(name));
    let _ = writeln!(
        h,
        "<p class=\"note\">{} seeds · initial bundle jitter {} · folder <code>{}</code>{}</p>",
        seeds.len(),
        num(&e["bundle_jitter"], 3),
        esc(&dir.display().to_string()),
        if summary["complete"] == Value::Bool(true) {
            String::new()
        } else {
            " · <span class=\"bad\">incomplete ensemble</span>".into()
        }
    );
    h.push_str("<h2 id=\"results\">Statistics per height</h2>\n");
    let stat = |v: &Value| format!("{} ± {}", num(&v["mean"], 4), num(&v["sd"], 4));
    let rows: Vec<Vec<String>> = summary["heights"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|r| {
            vec![
                num(&r["h_mm"], 2),
                format!("{} / {}", num(&r["converged"], 0), num(&r["members"], 0)),
                stat(&r["spread_mm"]),
                num(&r["spread_mm"]["min"], 4),
                num(&r["spread_mm"]["max"], 4),
                stat(&r["spread95_mm"]),
                stat(&r["thickness_mm"]),
                num(&r["wilson_mm"], 4),
            ]
        })
        .collect();
    table(
        &mut h,
        &[
            "h mm",
            "converged / members",
            "spread w mm (mean ± sd)",
            "min mm",
            "max mm",
            "w95 mm (mean ± sd)",
            "thickness mm (mean ± sd)",
            "Wilson mm",
        ],
        &rows,
    );
    if let Some(f) = find(
        dir,
        SPREAD,
        SPREAD.into(),
        "Spread w versus height h: the members' mean with ± 1 sd, every member as a faint point, Wilson's curve and the measurements given.".into(),
    ) {
        h.push_str(&embed(&f)?);
    }
    measurements_section(&mut h, &summary["measurements"]);
    h.push_str("<h2 id=\"members\">Members</h2>\n<ul>\n");
    for seed in &seeds {
        let folder = format!("seed={}", num(seed, 0));
        let target = if dir.join(&folder).join("report.html").exists() {
            format!("{folder}/report.html")
        } else {
            format!("{folder}/")
        };
        let _ = writeln!(
            h,
            "<li><a href=\"{}\">{}</a></li>",
            esc(&target),
            esc(&folder)
        );
    }
    h.push_str("</ul>\n</body>\n</html>\n");
    Ok(h)
}

/// Write `dir/report.html` from `dir/summary.json` and the pictures there
/// (a run's report, or an ensemble's).
pub fn write_report(dir: &Path) -> Result<PathBuf, String> {
    let sp = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&sp).map_err(|e| format!("cannot read {}: {e}", sp.display()))?;
    let summary: Value = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not a towspread summary: {e}", sp.display()))?;
    let html = if summary.get("ensemble").is_some() {
        render_ensemble(dir, &summary)
    } else {
        render(dir, &summary)
    }
    .map_err(|e| format!("reading the pictures in {}: {e}", dir.display()))?;
    let path = dir.join("report.html");
    super::write_atomic(&path, html.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }

    #[test]
    fn inline_svg_drops_the_namespace_url() {
        let s = inline_svg(
            "<?xml version=\"1.0\"?>\n<svg width=\"10\" height=\"5\" viewBox=\"0 0 10 5\" xmlns=\"http://www.w3.org/2000/svg\">\n</svg>",
        );
        assert!(s.starts_with("<svg style="), "{s}");
        assert!(!s.contains("http"), "{s}");
        assert!(s.contains("viewBox=\"0 0 10 5\""));
    }

    #[test]
    fn a_line_of_bars_gets_a_row_per_bar_and_one_bar_none() {
        let bar = |z: f64, side: &str| {
            serde_json::json!({"z_mm": z, "side": side, "radius_mm": 2.0, "apex_mm": 3.0,
                "wrap_deg": 17.32, "spread_mm": 2.0978, "depth_mm": 0.0701, "force_n": 0.6048})
        };
        let mut out = String::new();
        bars_table(
            &mut out,
            &serde_json::json!([bar(-20.0, "below"), bar(0.0, "above")]),
        );
        assert_eq!(out.matches("<tr>").count(), 3, "{out}");
        assert!(out.contains("<td>above</td>") && out.contains("<td>2.0978</td>"));
        let mut none = String::new();
        bars_table(&mut none, &serde_json::json!([bar(0.0, "below")]));
        bars_table(&mut none, &Value::Null);
        assert!(none.is_empty());
    }

    #[test]
    fn case_renders_as_toml_sections() {
        let v: Value = serde_json::from_str(
            r#"{"name":"x","setup":{"heights_mm":[5.0,10.0],"weight_g":200.0},"model":{"particles":5},"solver":{"stiffness_n_per_m":null}}"#,
        )
        .unwrap();
        let t = toml_like(&v);
        assert!(t.contains("name = \"x\""), "{t}");
        assert!(
            t.contains("[setup]\nheights_mm = [5.0, 10.0]\nweight_g = 200.0"),
            "{t}"
        );
        assert!(!t.contains("null"), "{t}");
        assert_eq!(esc("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
