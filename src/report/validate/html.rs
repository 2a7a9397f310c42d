//! The report as one self-contained HTML page (report.html, SVG inline).

use super::markdown::verdict_cell;
use super::{Labeled, PairResult, SceneResult, Validation};
use crate::compare::{self, Comparison, Verdict};
use crate::observe::profile;
use crate::report::network::{self, escape, NetworkStyle};
use crate::report::plot::{Chart, Series};
use crate::scene::IntegratorKind;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// An HTML table: header cells, then rows of cells (already escaped HTML).
fn html_table(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut h = String::from("<table><tr>");
    for c in head {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr>");
    for r in rows {
        h.push_str("<tr>");
        for c in r {
            let _ = write!(h, "<td>{c}</td>");
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
    h
}

/// Class of a matrix cell by the pair's verdict and largest per-particle deviation.
fn deviation_class(p: &PairResult) -> &'static str {
    if p.verdict == Verdict::Disagree.label() {
        "dev-bad"
    } else if p.verdict == Verdict::AgreeOnInvariantsOnly.label() {
        "dev-inv"
    } else if p.verdict == Verdict::ModelDifference.label() {
        "dev-model"
    } else if p.max_stress_rel <= 1e-8 {
        "dev-1"
    } else if p.max_stress_rel <= 1e-5 {
        "dev-2"
    } else {
        "dev-3"
    }
}

pub(super) fn html(v: &Validation, sections: &[String], claims: Option<&str>) -> String {
    let mut h = String::new();
    head(&mut h, v);
    nav(&mut h, v);
    engines_section(&mut h, v);
    matrix(&mut h, v);
    summary(&mut h, v);
    model_section(&mut h, v);
    analytic_section(&mut h, v);
    runs(&mut h, v);
    stability(&mut h, v);
    accuracy(&mut h, v);
    claims_section(&mut h, claims);
    environment(&mut h, v, sections);
    h
}

/// The page head, style and title.
fn head(h: &mut String, v: &Validation) {
    h.push_str("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>pilestress validation</title><style>\
body{font-family:sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}\
h1{margin-bottom:.2em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:1.8em}\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 7px;font-size:13px;vertical-align:top;text-align:left}\
th{background:#eee}td.num{text-align:right;font-variant-numeric:tabular-nums}\
.pass{color:#070}.fail{color:#b00;font-weight:bold}.banner{font-size:1.15em;padding:.5em .8em;border-radius:4px;display:inline-block}\
.banner.pass{background:#e3f4e3}.banner.fail{background:#fbe3e3}\
nav ul{columns:2;margin:.3em 0}nav li{margin:.1em 0}\
.dev-1{background:#b9e4c0}.dev-2{background:#f3ecb0}.dev-3{background:#f6c89a}.dev-bad{background:#ef9a9a;font-weight:bold}.dev-inv{background:#e0e0e0;color:#444}.dev-model{background:#c9d8f5}\
.legend span{display:inline-block;padding:1px 8px;margin-right:6px;border:1px solid #bbb;font-size:12px}\
svg{margin:4px;vertical-align:top}section.scene{border-top:1px solid #ccc;margin-top:2em}\
</style></head><body>");
    let _ = write!(
        h,
        "<h1>pilestress validation report</h1><p class=\"banner {}\">{}</p>",
        if v.passed { "pass" } else { "fail" },
        if v.passed {
            "PASSED — every well-posed comparison agrees"
        } else {
            "FAILED — see the disagreements below"
        }
    );
    let _ = write!(
        h,
        "<p>{} (UTC), pilestress {} (commit {}), {}.</p>",
        escape(&v.date),
        escape(&v.version),
        escape(&v.commit),
        escape(&v.machine)
    );
}

/// The contents.
fn nav(h: &mut String, v: &Validation) {
    // Navigation.
    h.push_str("<nav><h2>Contents</h2><ul><li><a href=\"#engines\">Engines</a></li><li><a href=\"#matrix\">Engine-pair matrix</a></li><li><a href=\"#summary\">Summary</a></li><li><a href=\"#models\">Model differences</a></li><li><a href=\"#analytic\">Analytic checks</a></li><li><a href=\"#runs\">Engine runs</a></li><li><a href=\"#stability\">Stability limits</a></li><li><a href=\"#accuracy\">Speed against accuracy</a></li><li><a href=\"#claims\">Paper claims</a></li><li><a href=\"#environment\">Environment</a></li></ul><p>Scenes:</p><ul>");
    for s in &v.scenes {
        let _ = write!(
            h,
            "<li><a href=\"#{0}\">{0}</a> ({1} particles)</li>",
            escape(&s.scene),
            s.particles
        );
    }
    h.push_str("</ul></nav>");
}

/// The engines and what was skipped.
fn engines_section(h: &mut String, v: &Validation) {
    // Engines.
    h.push_str("<section id=\"engines\"><h2>Engines</h2>");
    let rows: Vec<Vec<String>> = v
        .engines
        .iter()
        .map(|(e, ver)| vec![escape(e), escape(ver)])
        .collect();
    h.push_str(&html_table(&["engine", "version"], &rows));
    if !v.skipped.is_empty() {
        h.push_str("<ul>");
        for s in &v.skipped {
            let _ = write!(h, "<li>skipped {}</li>", escape(s));
        }
        h.push_str("</ul>");
    }
    h.push_str("</section>");
}

/// Scenes × engine pairs, coloured by the largest per-particle deviation.
fn matrix(h: &mut String, v: &Validation) {
    // Engine-pair matrix: scenes × pairs, coloured by the largest per-particle deviation.
    let mut pair_names: Vec<String> = Vec::new();
    for s in &v.scenes {
        for p in &s.pairs {
            let n = format!("{} vs {}", p.a, p.b);
            if !pair_names.contains(&n) {
                pair_names.push(n);
            }
        }
    }
    h.push_str("<section id=\"matrix\"><h2>Engine-pair matrix: largest per-particle stress deviation</h2><p>Largest |Δσ| of a particle relative to its row's scale, per scene and engine pair.</p><p class=\"legend\"><span class=\"dev-1\">≤ 1e-8</span><span class=\"dev-2\">≤ 1e-5</span><span class=\"dev-3\">&gt; 1e-5, agrees</span><span class=\"dev-inv\">state not unique: invariants compared</span><span class=\"dev-model\">known model difference (of the largest stress)</span><span class=\"dev-bad\">disagrees</span></p><table><tr><th>scene</th>");
    for n in &pair_names {
        let _ = write!(h, "<th>{}</th>", escape(n));
    }
    h.push_str("</tr>");
    for s in &v.scenes {
        let _ = write!(h, "<tr><td><a href=\"#{0}\">{0}</a></td>", escape(&s.scene));
        for n in &pair_names {
            match s.pairs.iter().find(|p| &format!("{} vs {}", p.a, p.b) == n) {
                Some(p) => {
                    let text = if p.verdict == Verdict::Disagree.label() {
                        format!("{:.1e} DISAGREE: {}", p.max_stress_rel, p.failed.join(", "))
                    } else if p.verdict == Verdict::AgreeOnInvariantsOnly.label() {
                        format!("invariants agree ({:.1e})", p.max_stress_rel)
                    } else if p.verdict == Verdict::ModelDifference.label() {
                        format!("{:.1e} model difference", p.deviation)
                    } else {
                        format!("{:.1e}", p.max_stress_rel)
                    };
                    let _ = write!(
                        h,
                        "<td class=\"num {}\" title=\"{}\">{}</td>",
                        deviation_class(p),
                        escape(&p.reason),
                        escape(&text)
                    );
                }
                None => h.push_str("<td></td>"),
            }
        }
        h.push_str("</tr>");
    }
    h.push_str("</table></section>");
}

/// The pairs of engines that run different models: deviation, verdict, the differences.
fn model_section(h: &mut String, v: &Validation) {
    let rows: Vec<Vec<String>> = v
        .scenes
        .iter()
        .flat_map(|s| s.pairs.iter().map(move |p| (s, p)))
        .filter(|(_, p)| !p.model_differences.is_empty())
        .map(|(s, p)| {
            vec![
                format!("<a href=\"#{0}\">{0}</a>", escape(&s.scene)),
                format!("{} vs {}", escape(&p.a), escape(&p.b)),
                escape(&p.protocol),
                format!("{:.2e}", p.deviation),
                format!("<b>{}</b> — {}", escape(&p.verdict), escape(&p.reason)),
                p.model_differences
                    .iter()
                    .map(|d| format!("<div>{}</div>", escape(d)))
                    .collect(),
            ]
        })
        .collect();
    if rows.is_empty() {
        return;
    }
    h.push_str("<section id=\"models\"><h2>Model differences</h2><p>Where a peer cannot run pilestress's model exactly, the difference is named with its reason. A dashpot-only difference (Hertz) is compared at rest as usual; a different tangential model changes the state itself, so the invariants are judged and the per-particle deviation (of the largest stress) is held to the band measured for that scene and pair: MODEL DIFFERENCE is not a failure, outside its band it is DISAGREE.</p>");
    h.push_str(&html_table(
        &[
            "scene",
            "pair",
            "protocol",
            "deviation",
            "verdict",
            "differences",
        ],
        &rows,
    ));
    h.push_str("</section>");
}

/// One row per scene.
fn summary(h: &mut String, v: &Validation) {
    // Summary per scene.
    h.push_str("<section id=\"summary\"><h2>Summary</h2>");
    let rows: Vec<Vec<String>> = v
        .scenes
        .iter()
        .map(|s| {
            let mut cells = String::new();
            for p in &s.pairs {
                let cls = if p.verdict == Verdict::Disagree.label() {
                    "fail"
                } else {
                    "pass"
                };
                let _ = write!(
                    cells,
                    "<div class=\"{cls}\">{} vs {} ({}): {}</div>",
                    escape(&p.a),
                    escape(&p.b),
                    escape(&p.protocol),
                    escape(&verdict_cell(p))
                );
            }
            if let Some(e) = &s.error {
                let _ = write!(
                    cells,
                    "<div class=\"fail\">ERROR: {}</div>",
                    escape(e.lines().next().unwrap_or_default())
                );
            }
            vec![
                format!("<a href=\"#{0}\">{0}</a>", escape(&s.scene)),
                s.particles.to_string(),
                match s.well_posed {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "?",
                }
                .into(),
                if cells.is_empty() {
                    "native only".into()
                } else {
                    cells
                },
            ]
        })
        .collect();
    h.push_str(&html_table(
        &["scene", "particles", "well-posed", "comparisons"],
        &rows,
    ));
    h.push_str("</section>");
}

/// The analytic checks.
fn analytic_section(h: &mut String, v: &Validation) {
    // Analytic checks.
    h.push_str("<section id=\"analytic\"><h2>Analytic checks of the native solver</h2>");
    let rows: Vec<Vec<String>> = v
        .analytic
        .iter()
        .map(|a| {
            vec![
                escape(&a.name),
                format!("{:.6e}", a.value),
                format!("{:.6e}", a.expected),
                format!("{:.1e}", a.tolerance),
                if a.passed {
                    "<span class=\"pass\">pass</span>".into()
                } else {
                    "<span class=\"fail\">FAIL</span>".into()
                },
            ]
        })
        .collect();
    h.push_str(&html_table(
        &["check", "value", "expected", "tolerance", "result"],
        &rows,
    ));
    h.push_str("</section>");
}

/// Every engine run.
fn runs(h: &mut String, v: &Validation) {
    // Engine runs.
    h.push_str("<section id=\"runs\"><h2>Engine runs</h2>");
    let rows: Vec<Vec<String>> = v
        .scenes
        .iter()
        .flat_map(|s| {
            s.runs.iter().map(move |r| {
                vec![
                    escape(&s.scene),
                    escape(&r.engine),
                    escape(&r.source),
                    escape(&r.integrator),
                    escape(&r.protocol),
                    escape(&r.status),
                    r.steps.to_string(),
                    format!("{:.2}", r.wall_seconds),
                ]
            })
        })
        .collect();
    h.push_str(&html_table(
        &[
            "scene",
            "engine",
            "source",
            "integrator",
            "protocol",
            "status",
            "steps",
            "wall s",
        ],
        &rows,
    ));
    h.push_str("</section>");
}

/// The stability limits.
fn stability(h: &mut String, v: &Validation) {
    // Stability.
    h.push_str("<section id=\"stability\"><h2>Stability limits (largest stable ω·dt)</h2><p>Undamped: measured as the largest ω·dt at which the oscillator's amplitude does not grow over 10⁶ steps; theory: spectral radius ρ ≤ 1 of the scheme's step map. The 20 000-step measurement (energy below 1e8 × its start) misses growth slower than ρ = 1 + 4.6e-4 per step, which a pile relaxed for 10⁶ steps does not.</p>");
    let rows: Vec<Vec<String>> = v
        .stability
        .iter()
        .map(|s| {
            vec![
                escape(&s.integrator),
                format!("{:.6}", s.undamped),
                format!("{:.6}", s.undamped_theory),
                format!("{:.1e}", s.radius_at_undamped - 1.0),
                format!("{:.4}", s.undamped_20k),
                format!("{:.1e}", s.radius_at_undamped_20k - 1.0),
                format!("{:.4} (ζ = {:.2})", s.damped, s.zeta),
                format!("{:.4}", s.pile),
                format!("{:.4}", s.enforced),
            ]
        })
        .collect();
    h.push_str(&html_table(
        &[
            "integrator",
            "undamped (10⁶ steps)",
            "theory",
            "ρ − 1 there",
            "20 000 steps",
            "ρ − 1 there",
            "damped",
            "pile",
            "enforced by run",
        ],
        &rows,
    ));
    h.push_str("</section>");
}

/// Speed against accuracy of the collision sweep.
fn accuracy(h: &mut String, v: &Validation) {
    // Speed against accuracy.
    let mut ch = Chart::new(
        "Head-on collision, two mobile discs: error of ε against cost",
        "force evaluations per contact",
        "|Δε/ε|",
    )
    .log(true, true);
    for kind in IntegratorKind::ALL.map(|k| k.name()) {
        let pts = v
            .accuracy
            .iter()
            .filter(|c| c.integrator == kind && c.partner == "mobile")
            .map(|c| (c.force_evaluations, c.eps_rel_error))
            .collect();
        ch = ch.with(Series::new(kind, pts));
    }
    let rows: Vec<Vec<String>> = v
        .accuracy
        .iter()
        .filter(|c| c.partner == "mobile")
        .map(|c| {
            vec![
                escape(&c.integrator),
                format!("{:.2e}", c.dt_over_tc),
                format!("{:.0}", c.force_evaluations),
                format!("{:.2e}", c.eps_rel_error),
                format!("{:.2e}", c.tc_rel_error),
            ]
        })
        .collect();
    let _ = write!(
        h,
        "<section id=\"accuracy\"><h2>Speed against accuracy</h2>{}{}<p>The full sweep, the pile accuracy and the peers: <code>pilestress bench --out DIR</code>.</p></section>",
        ch.svg(),
        html_table(
            &[
                "integrator",
                "dt/t_c",
                "force evaluations",
                "|Δε/ε|",
                "|Δt_c/t_c|"
            ],
            &rows
        )
    );
}

/// The paper claims, when a claims.csv was given.
fn claims_section(h: &mut String, claims: Option<&str>) {
    // Claims.
    h.push_str("<section id=\"claims\"><h2>Paper claims</h2>");
    match claims {
        Some(c) => {
            let mut rd = csv::ReaderBuilder::new()
                .flexible(true)
                .from_reader(c.as_bytes());
            let head: Vec<String> = rd
                .headers()
                .map(|hd| hd.iter().map(String::from).collect())
                .unwrap_or_default();
            let rows: Vec<Vec<String>> = rd
                .records()
                .filter_map(|r| r.ok())
                .map(|r| r.iter().map(escape).collect())
                .collect();
            let head: Vec<&str> = head.iter().map(String::as_str).collect();
            h.push_str(&html_table(&head, &rows));
        }
        None => h.push_str("<p>Not included: run <code>pilestress figures --out DIR</code> and pass <code>--claims DIR/claims.csv</code>.</p>"),
    }
    h.push_str("</section>");
}

/// The environment, then each scene's section.
fn environment(h: &mut String, v: &Validation, sections: &[String]) {
    let _ = write!(
        h,
        "<section id=\"environment\"><h2>Environment</h2><ul><li>date (UTC): {}</li><li>pilestress {} (commit {})</li><li>machine: {}</li><li>scene parameters: every scene file of <code>reference/scenes/</code> with its defaults is in each result's <code>scene.toml</code>; the scenes run here are listed above.</li></ul></section>",
        escape(&v.date),
        escape(&v.version),
        escape(&v.commit),
        escape(&v.machine)
    );
    for s in sections {
        h.push_str(s);
    }
    h.push_str("</body></html>");
}

pub(super) fn scene_html(
    s: &SceneResult,
    results: &[Labeled],
    cmp: Option<&(usize, usize, Comparison)>,
) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<section class=\"scene\" id=\"{0}\"><h2>{0}</h2><p>{1}</p>",
        escape(&s.scene),
        escape(&s.description)
    );
    let _ = write!(
        h,
        "<p>Well-posed: <b>{}</b> — {}</p>",
        match s.well_posed {
            Some(true) => "yes",
            Some(false) => "no",
            None => "unknown",
        },
        escape(&s.well_posed_reason)
    );
    if let Some(first) = results.first() {
        let lowest = if first.result.particles.first().is_some_and(|p| p.fixed) {
            1
        } else {
            0
        };
        for (comp, label) in [("V", "V = S_zz"), ("H", "H = S_xx"), ("Q", "Q = S_xz")] {
            let mut ch = Chart::new(
                &format!("{} of row {lowest}: {label}", s.scene),
                "X = x/l",
                comp,
            );
            ch.size = (520, 320);
            for r in results {
                let pts = profile::row(&r.result.stress, lowest)
                    .iter()
                    .map(|st| {
                        (
                            st.x_scaled,
                            match comp {
                                "V" => st.v,
                                "H" => st.h,
                                _ => st.q,
                            },
                        )
                    })
                    .collect();
                ch = ch.with(Series::new(r.label.clone(), pts));
            }
            h.push_str(&ch.svg());
        }
        h.push_str(&differences_svg(s, results));
    }
    if let Some((i, j, c)) = cmp {
        let mut style = NetworkStyle {
            title: format!(
                "contact network of {} (red: only in {}, blue: only in {})",
                results[*i].label, results[*i].label, results[*j].label
            ),
            ..Default::default()
        };
        style.red = c.network.only_in_a.iter().map(contact_ref_key).collect();
        style.blue = c.network.only_in_b.iter().map(contact_ref_key).collect();
        let _ = write!(
            h,
            "<div>{}</div>",
            network::svg(&results[*i].result, Some(&results[*j].result), &style)
        );
        let _ = write!(h, "<h3>Largest deviations ({} vs {})</h3><table><tr><th>component</th><th>max |Δσ| (m0 g/d0)</th><th>particle</th><th>relative to row</th></tr>", escape(&results[*i].label), escape(&results[*j].label));
        for e in &c.stress {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{:.3e}</td><td>{}</td><td>{:.3e}</td></tr>",
                e.component,
                e.max_abs,
                e.worst_abs
                    .as_ref()
                    .map(|p| p.to_string())
                    .unwrap_or_default(),
                e.max_rel
            );
        }
        h.push_str("</table>");
    }
    h.push_str("<h3>Invariants</h3><table><tr><th>engine</th><th>|base/W − 1|</th><th>virial error</th><th>steps</th><th>converged by</th></tr>");
    for r in results {
        let inv = r.result.summary.invariants;
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{:.2e}</td><td>{:.2e}</td><td>{}</td><td>{}</td></tr>",
            escape(&r.label),
            inv.base_error,
            inv.virial_error,
            r.result.summary.steps,
            escape(&r.result.summary.converged_by)
        );
    }
    h.push_str("</table></section>");
    h
}

/// |Δσ| per particle (largest component, over max |σ| of the first of the pair) for every
/// compared engine pair, on a log axis: agreement at 1e-9 shows as a band at 1e-9 instead
/// of curves drawn over each other. Exact zeros are drawn at 1e-17.
fn differences_svg(s: &SceneResult, results: &[Labeled]) -> String {
    let by_label = |l: &str| results.iter().find(|r| r.label == l);
    let mut ch = Chart::new(
        &format!("{}: |Δσ| between engines, per particle", s.scene),
        "particle id",
        "max |Δσ| / max |σ| (zero drawn at 10⁻¹⁷)",
    )
    .log(false, true);
    ch.size = (520, 320);
    for p in &s.pairs {
        let (Some(a), Some(b)) = (by_label(&p.a), by_label(&p.b)) else {
            continue;
        };
        let scale = a
            .result
            .stress
            .iter()
            .map(|t| t.sxx.abs().max(t.szz.abs()).max(t.sxz.abs()))
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let other: BTreeMap<usize, &crate::observe::StressRecord> =
            b.result.stress.iter().map(|t| (t.id, t)).collect();
        let pts: Vec<(f64, f64)> = a
            .result
            .stress
            .iter()
            .filter_map(|t| {
                let u = other.get(&t.id)?;
                let d = (t.sxx - u.sxx)
                    .abs()
                    .max((t.szz - u.szz).abs())
                    .max((t.sxz - u.sxz).abs());
                Some((t.id as f64, (d / scale).max(1e-17)))
            })
            .collect();
        ch = ch.with(crate::report::plot::Series {
            line: false,
            ..Series::new(format!("{} vs {}", p.a, p.b), pts)
        });
    }
    if ch.series.is_empty() {
        return String::new();
    }
    ch.svg()
}

/// The `observe::contact_key` of a contact named in a comparison.
fn contact_ref_key(c: &compare::ContactRef) -> (i64, i64) {
    let i = c.i.id as i64;
    match &c.j {
        Some(j) => (i.min(j.id as i64), i.max(j.id as i64)),
        None => (
            i,
            match c.partner.as_str() {
                "left wall" => crate::model::WALL_LEFT,
                "right wall" => crate::model::WALL_RIGHT,
                _ => crate::model::WALL_BOTTOM,
            },
        ),
    }
}
