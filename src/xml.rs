//! Escaping text for the XML (and HTML) files hoistsim writes: the JUnit report, the FMU's
//! model description, the run report. One rule for all of them.

/// `s` as XML character data or an attribute value: the five markup characters escaped, and
/// the control characters XML 1.0 forbids even escaped replaced by a space (tab, newline and
/// carriage return kept).
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

#[cfg(test)]
mod tests {
    #[test]
    fn markup_and_forbidden_controls_are_escaped() {
        assert_eq!(
            super::escape("a<b & \"c\" 'd'>\u{1}\n"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt; \n"
        );
    }
}
