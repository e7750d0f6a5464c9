//! Who the console answers: the rules every request passes before a route sees it, and the
//! security headers every response carries.
//!
//! * `Host` must name the address the console is bound to (an IP literal of that address, or
//!   `localhost` on a loopback bind, or any IP literal on an unspecified bind such as
//!   `0.0.0.0`), or a name given with `--console-host`, and the bound port. A page served
//!   under another name (DNS rebinding: an attacker's domain resolving to 127.0.0.1) gets
//!   nothing, not even the telemetry.
//! * A request that changes anything (`POST`) from a browser must come from the console's
//!   own origin: an `Origin` of another site, `Origin: null` or `Sec-Fetch-Site: cross-site`
//!   is refused, token or not. Clients that send no `Origin` (curl, scripts) need the token
//!   as always.
//! * Every response: a Content-Security-Policy that runs only the console's own script file
//!   (no inline script, no `eval`, nothing from elsewhere, no framing), `X-Frame-Options:
//!   DENY`, `X-Content-Type-Options: nosniff`, `Referrer-Policy: no-referrer`.

use axum::http::{HeaderMap, HeaderValue, Method};
use std::net::{IpAddr, SocketAddr};

/// The Content-Security-Policy of every response.
pub(crate) const CSP: &str =
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; \
connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// The names and the port a request may address.
#[derive(Debug, Clone)]
pub struct Allowed {
    bound: SocketAddr,
    names: Vec<String>,
}

/// Why a request was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Refusal {
    /// No `Host`, or one that is not this console.
    Host,
    /// A state-changing request from another origin.
    Origin,
}

impl Refusal {
    /// The text the client gets.
    pub(crate) fn message(self) -> &'static str {
        match self {
            Refusal::Host => "this console answers only requests addressed to it (Host must name its bound address, or a name given with --console-host)",
            Refusal::Origin => "refused: a state-changing request from another origin (the console accepts actions only from its own page)",
        }
    }
}

impl Allowed {
    /// For a console bound to `bound`, also answering under `names` (lower case, no port).
    pub fn new(bound: SocketAddr, names: &[String]) -> Self {
        Self {
            bound,
            names: names
                .iter()
                .map(|n| n.trim().to_ascii_lowercase())
                .collect(),
        }
    }

    /// Whether `host` (a `Host` header value, or the authority of an `Origin`) names this
    /// console.
    pub(crate) fn host_ok(&self, host: &str) -> bool {
        let Some((name, port)) = split_host(host) else {
            return false;
        };
        if port.unwrap_or(80) != self.bound.port() {
            return false;
        }
        let name = name.to_ascii_lowercase();
        if let Ok(ip) = name.parse::<IpAddr>() {
            let b = self.bound.ip();
            return ip == b || b.is_unspecified();
        }
        (self.bound.ip().is_loopback() && name == "localhost") || self.names.contains(&name)
    }

    /// The rules above for one request.
    pub(crate) fn screen(&self, method: &Method, h: &HeaderMap) -> Result<(), Refusal> {
        let host = h
            .get(axum::http::header::HOST)
            .and_then(|v| v.to_str().ok());
        if !host.is_some_and(|v| self.host_ok(v)) {
            return Err(Refusal::Host);
        }
        if method == Method::GET || method == Method::HEAD {
            return Ok(());
        }
        if let Some(site) = h.get("sec-fetch-site").and_then(|v| v.to_str().ok()) {
            if site.eq_ignore_ascii_case("cross-site") || site.eq_ignore_ascii_case("same-site") {
                return Err(Refusal::Origin);
            }
        }
        match h.get(axum::http::header::ORIGIN) {
            None => Ok(()),
            Some(o) => {
                let o = o.to_str().map_err(|_| Refusal::Origin)?;
                let authority = o.strip_prefix("http://").ok_or(Refusal::Origin)?;
                if authority.contains('/') || !self.host_ok(authority) {
                    return Err(Refusal::Origin);
                }
                Ok(())
            }
        }
    }
}

/// `name[:port]` or `[v6][:port]`; None when malformed.
fn split_host(h: &str) -> Option<(&str, Option<u16>)> {
    let h = h.trim();
    if h.is_empty() || h.len() > 255 {
        return None;
    }
    let (name, rest) = if let Some(r) = h.strip_prefix('[') {
        let end = r.find(']')?;
        (&r[..end], &r[end + 1..])
    } else {
        match h.rfind(':') {
            Some(i) => (&h[..i], &h[i..]),
            None => (h, ""),
        }
    };
    if name.is_empty()
        || !name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'.' || b == b'-' || b == b':')
    {
        return None;
    }
    let port = match rest {
        "" => None,
        r => Some(r.strip_prefix(':')?.parse::<u16>().ok()?),
    };
    Some((name, port))
}

/// Add the security headers to a response's headers.
pub(crate) fn secure(h: &mut HeaderMap) {
    let set = |h: &mut HeaderMap, k: &'static str, v: &'static str| {
        h.insert(k, HeaderValue::from_static(v));
    };
    set(h, "content-security-policy", CSP);
    set(h, "x-frame-options", "DENY");
    set(h, "x-content-type-options", "nosniff");
    set(h, "referrer-policy", "no-referrer");
    set(h, "cross-origin-opener-policy", "same-origin");
    set(h, "cross-origin-resource-policy", "same-origin");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(&'static str, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, HeaderValue::from_str(v).unwrap());
        }
        h
    }

    #[test]
    fn host_must_name_the_bound_address_and_port() {
        let a = Allowed::new("127.0.0.1:8080".parse().unwrap(), &["hoist-pc".into()]);
        for ok in [
            "127.0.0.1:8080",
            "localhost:8080",
            "LOCALHOST:8080",
            "hoist-pc:8080",
        ] {
            assert!(a.host_ok(ok), "{ok}");
        }
        for bad in [
            "evil.example:8080",
            "127.0.0.1:8081",
            "127.0.0.2:8080",
            "127.0.0.1",
            "",
            "127.0.0.1:8080/x",
            "[::1]:8080",
            "a b:8080",
            "127.0.0.1:99999",
        ] {
            assert!(!a.host_ok(bad), "{bad}");
        }
        let any = Allowed::new("0.0.0.0:80".parse().unwrap(), &[]);
        assert!(any.host_ok("10.1.2.3") && any.host_ok("10.1.2.3:80"));
        assert!(
            !any.host_ok("localhost"),
            "a name needs --console-host off loopback"
        );
        let v6 = Allowed::new("[::1]:9000".parse().unwrap(), &[]);
        assert!(v6.host_ok("[::1]:9000") && v6.host_ok("localhost:9000"));
    }

    #[test]
    fn a_post_from_another_origin_is_refused_and_one_without_origin_is_not() {
        let a = Allowed::new("127.0.0.1:8080".parse().unwrap(), &[]);
        let host = ("host", "127.0.0.1:8080");
        assert_eq!(a.screen(&Method::POST, &headers(&[host])), Ok(()));
        assert_eq!(
            a.screen(
                &Method::POST,
                &headers(&[host, ("origin", "http://127.0.0.1:8080")])
            ),
            Ok(())
        );
        for o in [
            "http://evil.example",
            "null",
            "https://127.0.0.1:8080",
            "http://127.0.0.1:8080/x",
        ] {
            assert_eq!(
                a.screen(&Method::POST, &headers(&[host, ("origin", o)])),
                Err(Refusal::Origin),
                "{o}"
            );
        }
        assert_eq!(
            a.screen(
                &Method::POST,
                &headers(&[host, ("sec-fetch-site", "cross-site")])
            ),
            Err(Refusal::Origin)
        );
        assert_eq!(
            a.screen(
                &Method::GET,
                &headers(&[host, ("origin", "http://evil.example")])
            ),
            Ok(()),
            "reads are judged by Host alone"
        );
        assert_eq!(
            a.screen(&Method::GET, &headers(&[("host", "evil.example:8080")])),
            Err(Refusal::Host)
        );
        assert_eq!(
            a.screen(&Method::GET, &HeaderMap::new()),
            Err(Refusal::Host)
        );
    }
}
