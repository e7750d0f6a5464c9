//! JUnit XML of rehearsals for CI systems (GitLab, Jenkins, GitHub test reporters): one
//! `<testsuite>` per scenario, one `<testcase>` per expectation (its failure text says what
//! was measured against what bound), and one more, `verdict`, for what fails a run besides
//! its expectations (timing, recording, an unexpected safe state).

use super::report::ScenarioReport;
use std::fmt::Write as _;

use crate::xml::escape as esc;

/// One scenario's result: its report and the reasons its verdict failed (empty: passed).
pub(crate) struct Case<'a> {
    /// The file it came from (the suite's name in CI).
    pub(crate) file: &'a str,
    /// The report.
    pub(crate) report: &'a ScenarioReport,
    /// Every reason against the verdict.
    pub(crate) reasons: &'a [String],
}

/// The XML document for `cases`.
pub(crate) fn xml(cases: &[Case<'_>]) -> String {
    let tests: usize = cases.iter().map(|c| c.report.expects.len() + 1).sum();
    let failures: usize = cases
        .iter()
        .map(|c| {
            c.report.expects.iter().filter(|e| !e.pass).count() + usize::from(!c.reasons.is_empty())
        })
        .sum();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    // No `time` attributes: JUnit's are wall-clock seconds, a rehearsal's are plant seconds
    // (a property below).
    let _ = writeln!(
        x,
        "<testsuites name=\"hoistsim rehearsals\" tests=\"{tests}\" failures=\"{failures}\">"
    );
    for c in cases {
        let r = c.report;
        let f = r.expects.iter().filter(|e| !e.pass).count() + usize::from(!c.reasons.is_empty());
        let _ = writeln!(
            x,
            "  <testsuite name=\"{}\" file=\"{}\" tests=\"{}\" failures=\"{f}\">",
            esc(&r.name),
            esc(c.file),
            r.expects.len() + 1,
        );
        let _ = writeln!(
            x,
            "    <properties><property name=\"model\" value=\"{}\"/><property name=\"final_mode\" value=\"{}\"/><property name=\"plant_time_s\" value=\"{:.3}\"/></properties>",
            esc(&r.model),
            esc(&r.final_mode),
            r.run_s
        );
        for e in &r.expects {
            let _ = write!(
                x,
                "    <testcase classname=\"{}\" name=\"{}\"",
                esc(&r.name),
                esc(&e.label)
            );
            if e.pass {
                let _ = writeln!(x, "/>");
            } else {
                let _ = writeln!(
                    x,
                    "><failure message=\"{}\" type=\"expectation\">{}</failure></testcase>",
                    esc(&e.measured),
                    esc(&format!("{}: {}", e.label, e.measured))
                );
            }
        }
        let _ = write!(
            x,
            "    <testcase classname=\"{}\" name=\"verdict\"",
            esc(&r.name)
        );
        if c.reasons.is_empty() {
            let _ = writeln!(x, "/>");
        } else {
            let _ = writeln!(
                x,
                "><failure message=\"{}\" type=\"verdict\">{}</failure></testcase>",
                esc(&c.reasons[0]),
                esc(&c.reasons.join("\n"))
            );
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
}
