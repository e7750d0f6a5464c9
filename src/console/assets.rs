//! The page, embedded in the binary (nothing is fetched at run time; no CDN).

/// The page.
pub(crate) const INDEX_HTML: &str = include_str!("assets/index.html");
/// Its script (plain JavaScript, canvas drawing; no framework).
pub(crate) const APP_JS: &str = include_str!("assets/app.js");
/// Its style sheet.
pub(crate) const APP_CSS: &str = include_str!("assets/app.css");
