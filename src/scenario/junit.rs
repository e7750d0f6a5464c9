//! JUnit XML of rehearsals for CI systems (Jenkins xUnit's `junit-10.xsd`, GitLab, GitHub
//! test reporters): one `<testsuite>` per case, one `<testcase>` per expectation and one,
//! `verdict`, for what decides a run besides its expectations (timing, recording, an
//! unexpected safe state).
//!
//! * a failed expectation is a `<failure>` whose text gives the measured value, the bound and
//!   when it was measured;
//! * a case that could not run, or ran with timing the plant declared invalid (INCONCLUSIVE:
//!   the host, not the controller, decided it), is an `<error>` with the reason; the
//!   expectations of an inconclusive run are `<skipped>` (they judged nothing reliable);
//! * `tests`, `failures`, `errors`, `skipped` and `time` (wall seconds) on every suite;
//!   properties named `<case id>:<key>`, unique in the whole document (xunitparser keeps
//!   one property table for every suite).

use super::report::ScenarioReport;
use std::fmt::Write as _;

use crate::xml::escape as esc;

/// How a case ran, for its suite.
pub(crate) enum Ran<'a> {
    /// It ran: its report, the reasons its verdict failed and why its timing is invalid.
    Report {
        /// The report.
        report: &'a ScenarioReport,
        /// Reasons against the verdict (empty: none).
        reasons: &'a [String],
        /// Why the run's timing is invalid (non-empty: INCONCLUSIVE).
        timing: &'a [String],
    },
    /// It could not run (or is missing from a merged campaign): why.
    Error {
        /// `could-not-run`, `missing`.
        kind: &'a str,
        /// The reason.
        message: &'a str,
    },
}

/// One case's suite.
pub(crate) struct Suite<'a> {
    /// The case id (the suite's name).
    pub(crate) id: &'a str,
    /// The scenario file.
    pub(crate) file: &'a str,
    /// Wall time of its last attempt, s.
    pub(crate) time_s: f64,
    /// Attempts made.
    pub(crate) attempts: usize,
    /// The outcome (`PASS`, `FAILED`, `INCONCLUSIVE`, `ERROR`, ...).
    pub(crate) outcome: &'a str,
    /// What happened.
    pub(crate) ran: Ran<'a>,
}

/// `time` as junit-10.xsd's SUREFIRE_TIME: digits, at most three decimals.
fn secs(t: f64) -> String {
    format!("{:.3}", if t.is_finite() && t > 0.0 { t } else { 0.0 })
}

/// (tests, failures, errors, skipped) of one suite.
fn counts(s: &Suite<'_>) -> (usize, usize, usize, usize) {
    match &s.ran {
        Ran::Error { .. } => (1, 0, 1, 0),
        Ran::Report {
            report,
            reasons,
            timing,
        } => {
            let n = report.expects.len() + 1;
            if !timing.is_empty() {
                (n, 0, 1, report.expects.len())
            } else {
                let f = report.expects.iter().filter(|e| !e.pass).count()
                    + usize::from(!reasons.is_empty());
                (n, f, 0, 0)
            }
        }
    }
}

fn expectation_text(e: &super::report::ExpectLine) -> String {
    let at = e
        .at_s
        .map(|t| format!(" at t = {t:.3} s"))
        .unwrap_or_default();
    format!("{}{at}; bound: {}", e.measured, e.bound)
}

/// The XML document of a campaign called `name`.
pub(crate) fn xml(name: &str, suites: &[Suite<'_>]) -> String {
    let (mut tests, mut failures, mut errors, mut time) = (0, 0, 0, 0.0);
    for s in suites {
        let (t, f, e, _) = counts(s);
        tests += t;
        failures += f;
        errors += e;
        time += s.time_s.max(0.0);
    }
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<testsuites name=\"{}\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{}\">",
        esc(name),
        secs(time)
    );
    for s in suites {
        let (t, f, e, k) = counts(s);
        let _ = writeln!(
            x,
            "  <testsuite name=\"{}\" file=\"{}\" tests=\"{t}\" failures=\"{f}\" errors=\"{e}\" skipped=\"{k}\" time=\"{}\">",
            esc(s.id),
            esc(s.file),
            secs(s.time_s),
        );
        let mut props: Vec<(&str, String)> = vec![
            ("outcome", s.outcome.to_string()),
            ("attempts", s.attempts.to_string()),
        ];
        if let Ran::Report { report: r, .. } = &s.ran {
            props.push(("scenario", r.name.clone()));
            props.push(("model", r.model.clone()));
            props.push(("final_mode", r.final_mode.clone()));
            props.push(("plant_time_s", format!("{:.3}", r.run_s)));
        }
        x.push_str("    <properties>");
        for (i, (k, v)) in props.iter().enumerate() {
            debug_assert!(props[..i].iter().all(|(o, _)| o != k), "property {k} twice");
            // Named by the case too: xunitparser keeps one property table for the whole
            // document and refuses a name twice.
            let _ = write!(
                x,
                "<property name=\"{}:{k}\" value=\"{}\"/>",
                esc(s.id),
                esc(v)
            );
        }
        x.push_str("</properties>\n");
        match &s.ran {
            Ran::Error { kind, message } => {
                let _ = writeln!(
                    x,
                    "    <testcase classname=\"{id}\" name=\"verdict\" time=\"{}\"><error message=\"{m}\" type=\"{}\">{m}</error></testcase>",
                    secs(s.time_s),
                    esc(kind),
                    id = esc(s.id),
                    m = esc(message),
                );
            }
            Ran::Report {
                report,
                reasons,
                timing,
            } => {
                for e in &report.expects {
                    // The name carries the bound (stable whatever the outcome).
                    let _ = write!(
                        x,
                        "    <testcase classname=\"{}\" name=\"{}: {}\"",
                        esc(s.id),
                        esc(&e.label),
                        esc(&e.bound)
                    );
                    if !timing.is_empty() {
                        let _ = writeln!(
                            x,
                            "><skipped message=\"not judged: the run's timing was invalid\"/></testcase>"
                        );
                    } else if e.pass {
                        let _ = writeln!(x, "/>");
                    } else {
                        let t = expectation_text(e);
                        let _ = writeln!(
                            x,
                            "><failure message=\"{m}\" type=\"expectation\">{}: {m}</failure></testcase>",
                            esc(&e.label),
                            m = esc(&t),
                        );
                    }
                }
                let _ = write!(
                    x,
                    "    <testcase classname=\"{}\" name=\"verdict\" time=\"{}\"",
                    esc(s.id),
                    secs(s.time_s)
                );
                if !timing.is_empty() {
                    let _ = writeln!(
                        x,
                        "><error message=\"{}\" type=\"inconclusive\">{}</error></testcase>",
                        esc(&timing[0]),
                        esc(&timing.join("\n"))
                    );
                } else if reasons.is_empty() {
                    let _ = writeln!(x, "/>");
                } else {
                    let _ = writeln!(
                        x,
                        "><failure message=\"{}\" type=\"verdict\">{}</failure></testcase>",
                        esc(&reasons[0]),
                        esc(&reasons.join("\n"))
                    );
                }
            }
        }
        let _ = writeln!(x, "  </testsuite>");
    }
    x.push_str("</testsuites>\n");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markup_and_control_characters_never_break_the_document() {
        assert_eq!(esc("a<b & \"c\"\u{1}"), "a&lt;b &amp; &quot;c&quot; ");
    }

    #[test]
    fn times_are_surefire_times() {
        assert_eq!(secs(1.23456), "1.235");
        assert_eq!(secs(f64::NAN), "0.000");
        assert_eq!(secs(-1.0), "0.000");
    }
}
