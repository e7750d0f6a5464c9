//! The campaign's HTML report: a pass/fail matrix (the case id but its last segment down,
//! the last segment across: a sweep's faults or last axis), each cell linking to its case's report, then the totals and every case that did
//! not pass with its first reason. One static file, no script, every text escaped.

use super::campaign::{slug, Summary};
use crate::xml::escape as esc;
use std::fmt::Write as _;

fn class(outcome: &str) -> &'static str {
    match outcome {
        "PASS" => "pass",
        "FAILED" => "fail",
        "INCONCLUSIVE" => "inc",
        "MISSING" => "miss",
        _ => "err",
    }
}

/// The page.
pub(crate) fn page(s: &Summary) -> String {
    // Rows: the id but its last segment; columns: the last segment.
    let split = |id: &str| -> (String, String) {
        match id.rsplit_once('/') {
            Some((a, b)) => (a.to_string(), b.to_string()),
            None => (id.to_string(), "-".to_string()),
        }
    };
    let mut rows: Vec<String> = Vec::new();
    let mut cols: Vec<String> = Vec::new();
    for id in &s.case_ids {
        let (r, c) = split(id);
        if !rows.contains(&r) {
            rows.push(r);
        }
        if !cols.contains(&c) {
            cols.push(c);
        }
    }
    let outcome_of = |id: &str| -> Option<(&str, usize)> {
        if let Some(c) = s.cases.iter().find(|c| c.id == id) {
            return Some((c.outcome.as_str(), c.attempts.len()));
        }
        s.missing.iter().any(|m| m == id).then_some(("MISSING", 0))
    };
    let n = &s.counts;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title><style>\
body{{font:14px system-ui,sans-serif;margin:1.5em;color:#222}}table{{border-collapse:collapse}}\
td,th{{border:1px solid #ccc;padding:3px 6px;font-size:12px}}th{{background:#f4f4f4;text-align:left}}\
th.col{{max-width:14em;word-break:break-all}}\
td.pass{{background:#c8f0c8}}td.fail{{background:#f6b6b6}}td.inc{{background:#f9e3a3}}\
td.err{{background:#d9b3f0}}td.miss{{background:#ddd}}td a{{color:#222;text-decoration:none}}\
.k span{{display:inline-block;padding:2px 8px;margin-right:6px}}</style></head><body>\n\
<h1>{t}</h1>\n<p>{cases} case(s) of {total}; {} passed, {} failed, {} inconclusive, {} could not run, {} missing, {} duplicated; {:.1} s wall time.</p>\n",
        n.pass,
        n.failed,
        n.inconclusive,
        n.error,
        n.missing,
        s.duplicated.len(),
        s.wall_s,
        t = esc(&s.campaign),
        cases = s.cases.len(),
        total = s.case_ids.len(),
    );
    if let Some(sh) = &s.shard {
        let _ = writeln!(h, "<p>Shard {}/{} ({})</p>", sh.k, sh.n, esc(&sh.source));
    }
    for m in &s.merged_from {
        let _ = writeln!(h, "<p>Merged from {}</p>", esc(m));
    }
    h.push_str("<p class=\"k\"><span style=\"background:#c8f0c8\">PASS</span><span style=\"background:#f6b6b6\">FAILED</span><span style=\"background:#f9e3a3\">INCONCLUSIVE</span><span style=\"background:#d9b3f0\">could not run</span><span style=\"background:#ddd\">missing / not in this shard</span></p>\n");
    // A matrix too large to read (every case its own column) is left out: the list below
    // still names every case that did not pass.
    let matrix = rows.len().saturating_mul(cols.len()) <= 20_000;
    if !matrix {
        h.push_str("<p>(the matrix has too many cells to draw)</p>\n");
        rows.clear();
    }
    h.push_str("<table><tr><th>case</th>");
    for c in &cols {
        let _ = write!(h, "<th class=\"col\">{}</th>", esc(c));
    }
    h.push_str("</tr>\n");
    for r in &rows {
        let _ = write!(h, "<tr><th>{}</th>", esc(r));
        for c in &cols {
            let id = if c == "-" {
                r.clone()
            } else {
                format!("{r}/{c}")
            };
            match outcome_of(&id) {
                Some(("MISSING", _)) => {
                    let _ = write!(h, "<td class=\"miss\" title=\"{}\">missing</td>", esc(&id));
                }
                Some((o, tries)) => {
                    let mark = match o {
                        "PASS" => "ok",
                        "FAILED" => "FAIL",
                        "INCONCLUSIVE" => "?",
                        _ => "ERR",
                    };
                    let again = if tries > 1 {
                        format!(" x{tries}")
                    } else {
                        String::new()
                    };
                    let _ = write!(
                        h,
                        "<td class=\"{}\" title=\"{}: {}\"><a href=\"cases/{}/report.txt\">{mark}{again}</a></td>",
                        class(o),
                        esc(&id),
                        esc(o),
                        esc(&slug(&id))
                    );
                }
                None if s.case_ids.contains(&id) => h.push_str("<td class=\"miss\"></td>"),
                None => h.push_str("<td></td>"),
            }
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n<h2>Not passed</h2>\n<table><tr><th>case</th><th>outcome</th><th>attempts</th><th>first reason</th></tr>\n");
    for c in s.cases.iter().filter(|c| c.outcome != "PASS") {
        let a = c.attempts.last();
        let why = a
            .and_then(|a| {
                a.error
                    .clone()
                    .or_else(|| a.timing.first().cloned())
                    .or_else(|| a.reasons.first().cloned())
            })
            .unwrap_or_default();
        let _ = writeln!(
            h,
            "<tr><td><a href=\"cases/{}/report.txt\">{}</a></td><td class=\"{}\">{}</td><td>{}</td><td>{}</td></tr>",
            esc(&slug(&c.id)),
            esc(&c.id),
            class(&c.outcome),
            esc(&c.outcome),
            c.attempts.len(),
            esc(&why)
        );
    }
    for m in &s.missing {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td class=\"miss\">MISSING</td><td>0</td><td>in no shard's output</td></tr>",
            esc(m)
        );
    }
    h.push_str("</table>\n</body></html>\n");
    h
}
