//! The one status line on a terminal: redrawn in place (`\r`, clear to end of line), and
//! kept below every log line: the log writer clears it, writes the log record, and draws it
//! again. In a pipe (CI logs, files) nothing here is used: the status goes out as periodic log
//! lines, and nothing is ever drawn in place.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;

/// The line drawn now (None: nothing drawn).
static LINE: Mutex<Option<String>> = Mutex::new(None);

/// stderr is a terminal and `TERM` is not `dumb`: the status line is drawn in place.
pub fn interactive() -> bool {
    std::io::stderr().is_terminal() && std::env::var("TERM").map_or(true, |t| t != "dumb")
}

/// Draw `text` as the status line (cut to the terminal's width).
pub(crate) fn draw(text: &str) {
    let width = std::env::var("COLUMNS")
        .ok()
        .and_then(|c| c.parse::<usize>().ok())
        .unwrap_or(160);
    let text: String = text.chars().take(width.saturating_sub(1)).collect();
    if let Ok(mut l) = LINE.lock() {
        let mut e = std::io::stderr().lock();
        let _ = write!(e, "\r\x1b[2K{text}");
        let _ = e.flush();
        *l = Some(text);
    }
}

/// Clear the status line for good (the run ended: what follows is the summary).
pub(crate) fn finish() {
    if let Ok(mut l) = LINE.lock() {
        if l.take().is_some() {
            let mut e = std::io::stderr().lock();
            let _ = write!(e, "\r\x1b[2K");
            let _ = e.flush();
        }
    }
}

/// The log writer on a terminal: each record is written above the status line.
#[derive(Debug, Clone, Copy, Default)]
pub struct LogWriter;

/// One record being written.
#[derive(Debug)]
pub struct Record(Vec<u8>);

impl Write for Record {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for Record {
    fn drop(&mut self) {
        let line = LINE.lock().ok();
        let mut e = std::io::stderr().lock();
        let drawn = line.as_ref().and_then(|l| l.as_ref());
        if drawn.is_some() {
            let _ = write!(e, "\r\x1b[2K");
        }
        let _ = e.write_all(&self.0);
        if let Some(l) = drawn {
            let _ = write!(e, "{l}");
        }
        let _ = e.flush();
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for LogWriter {
    type Writer = Record;
    fn make_writer(&'a self) -> Record {
        Record(Vec::with_capacity(256))
    }
}
