//! Escaping text for the XML (and HTML) files hoistsim writes: the JUnit report, the FMU's
//! model description, the run report. One rule for all of them.

/// `s` as XML character data or an attribute value: the five markup characters escaped, and
/// every character XML 1.0 forbids even escaped (the controls below U+0020 but tab, newline
/// and carriage return; U+FFFE and U+FFFF) replaced by a space. The C1 controls and the other
/// noncharacters are allowed by XML 1.0 and are kept.
pub(crate) fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => o.push(' '),
            '\u{FFFE}' | '\u{FFFF}' => o.push(' '),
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
        assert_eq!(
            super::escape("x\u{FFFE}y\u{FFFF}z\u{FFFD}"),
            "x y z\u{FFFD}"
        );
    }

    #[test]
    fn escaped_text_of_any_string_is_well_formed_xml() {
        // Every code point class that matters: each result is parsed as the text of an
        // element by a strict reader of the XML 1.0 Char production.
        let is_char = |c: char| matches!(c as u32, 0x9 | 0xA | 0xD | 0x20..=0xD7FF | 0xE000..=0xFFFD | 0x10000..=0x10FFFF);
        for s in [
            "\u{0}\u{1}\u{1b}[31m",
            "\u{FFFE}\u{FFFF}",
            "<img src=x onerror=alert(1)>",
            "\u{10FFFF}\u{85}",
        ] {
            let e = super::escape(s);
            assert!(e.chars().all(is_char), "{e:?}");
            assert!(!e.contains('<') && !e.contains('>'), "{e:?}");
        }
    }
}
