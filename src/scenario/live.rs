//! The operators' requests to a running plant, whichever way they come (`hoistsim inject`
//! over the plant's unix socket, [`super::socket`], or the console): parsed and validated
//! here, numbered, queued for the loop and answered only with what the loop did.
//!
//! A request is one line, an inline TOML table body:
//! * the keys of a scenario event row without a trigger, to start a fault:
//!   `kind = "encoder-freeze", duration_s = 2`;
//! * `undo = "KIND"`: end the operator's injections of that kind now, each with its own
//!   parameters (no parameters needed);
//! * `claim = N`: command authority for client N (the commander's session ends; the plant
//!   goes to its safe state if it was running; client N's next valid command takes
//!   authority);
//! * `info = true`: which plant this is (answered without the loop).

use crate::rt::action::{Injection, InjectionAcks, Origin, Outcome, Request};
use crate::scenario::file::{check_payload, parse_live};
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Queue depth between the operators and the loop.
pub(crate) const QUEUE: usize = 16;
/// How long a sender waits for the loop to take a request before it says so.
pub(crate) const APPLY_TIMEOUT: Duration = Duration::from_secs(5);
/// Longest request line, bytes.
pub(crate) const MAX_LINE: usize = 4096;

/// What the loop needs: the requests and where to acknowledge them.
#[derive(Debug)]
pub struct LiveInjections {
    /// Requests, in order.
    pub rx: Receiver<Injection>,
    /// Where the loop acknowledges them.
    pub acks: Arc<InjectionAcks>,
}

/// One parsed request line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parsed {
    /// For the loop.
    Loop(Request),
    /// Which plant this is.
    Info,
}

/// Parse and validate one request line against the shaft in `cfg` (never panics, whatever
/// the line says).
pub fn parse_request(line: &str, cfg: &crate::config::Config) -> Result<Parsed, String> {
    let t = line.trim();
    if t.len() > MAX_LINE {
        return Err(format!("request longer than {MAX_LINE} bytes"));
    }
    let doc = if t.starts_with('{') {
        format!("e = {t}")
    } else {
        format!("e = {{ {t} }}")
    };
    let table: toml::Table = toml::from_str(&doc)
        .map_err(|e| format!("the request does not parse: {}", one_line(e.message())))?;
    let Some(toml::Value::Table(e)) = table.get("e") else {
        return Err("expected the keys of one request".into());
    };
    let only = |key: &str| -> Result<&toml::Value, String> {
        if e.len() != 1 {
            return Err(format!("`{key}` takes no other keys"));
        }
        Ok(&e[key])
    };
    if e.contains_key("info") {
        return match only("info")? {
            toml::Value::Boolean(true) => Ok(Parsed::Info),
            _ => Err("`info` must be true".into()),
        };
    }
    if e.contains_key("undo") {
        let toml::Value::String(k) = only("undo")? else {
            return Err("`undo` names a fault kind, e.g. undo = \"brake-fade\"".into());
        };
        let kind = crate::scenario::event::KINDS
            .iter()
            .find(|x| **x == k.as_str())
            .ok_or_else(|| {
                format!(
                    "unknown kind {k:?}; known: {}",
                    crate::scenario::event::KINDS.join(", ")
                )
            })?;
        if *kind == "emergency-stop" {
            return Err(
                "an emergency stop is not undone: it is latched, and the commander leaves the safe state by disabling and enabling the drive".into(),
            );
        }
        return Ok(Parsed::Loop(Request::Undo { kind }));
    }
    if e.contains_key("claim") {
        let toml::Value::Integer(n) = only("claim")? else {
            return Err("`claim` takes a client number, e.g. claim = 2".into());
        };
        let max = crate::can::socketcand::server::MAX_CLIENTS as i64;
        if !(1..=max).contains(n) {
            return Err(format!("`claim` = {n}: a client number is 1..={max}"));
        }
        return Ok(Parsed::Loop(Request::Claim { client: *n as u16 }));
    }
    let ev = parse_live(t)
        .and_then(|ev| check_payload(&ev.action, cfg, "injection").map(|_| ev))
        .map_err(|e| one_line(&e.to_string()))?;
    Ok(Parsed::Loop(Request::Start {
        action: ev.action,
        duration_s: ev.duration_s,
    }))
}

/// An error message as one line (TOML's messages span several).
fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The answer to one request.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub(crate) struct Answer {
    /// Done.
    pub(crate) ok: bool,
    /// What was asked (`emergency-stop`, `undo`, `claim`, `info`; empty if unreadable).
    pub(crate) request: String,
    /// What happened, in words.
    pub(crate) message: String,
}

impl Answer {
    /// A refusal.
    pub(crate) fn error(request: &str, message: impl Into<String>) -> Self {
        Self {
            ok: false,
            request: request.into(),
            message: message.into(),
        }
    }
}

/// The sending side, shared by every way an operator reaches the loop. `Clone`: every clone
/// feeds the same loop.
#[derive(Clone, Debug)]
pub struct Injector {
    tx: SyncSender<Injection>,
    acks: Arc<InjectionAcks>,
    seq: Arc<AtomicU64>,
    cfg: Arc<crate::config::Config>,
}

/// The channel between the operators and the loop for `cfg`'s shaft.
pub fn channel(cfg: &crate::config::Config) -> (Injector, LiveInjections) {
    let (tx, rx) = sync_channel(QUEUE);
    let acks = Arc::new(InjectionAcks::default());
    (
        Injector {
            tx,
            acks: acks.clone(),
            seq: Arc::new(AtomicU64::new(0)),
            cfg: Arc::new(cfg.clone()),
        },
        LiveInjections { rx, acks },
    )
}

impl Injector {
    /// The shaft the requests are validated against.
    pub(crate) fn config(&self) -> &crate::config::Config {
        &self.cfg
    }

    /// Queue a request for the loop; returns its number.
    pub(crate) fn queue(&self, request: Request, origin: Origin) -> Result<u64, String> {
        let seq = self.seq.fetch_add(1, Ordering::Relaxed);
        match self.tx.try_send(Injection {
            request,
            seq,
            origin,
        }) {
            Ok(()) => Ok(seq),
            Err(TrySendError::Full(_)) => Err("the plant's request queue is full; retry".into()),
            Err(TrySendError::Disconnected(_)) => Err("the plant has stopped".into()),
        }
    }

    /// What the loop did with request `seq`, if it has taken it.
    pub(crate) fn ack(&self, seq: u64) -> Option<Outcome> {
        self.acks.get(seq)
    }

    /// The answer to `request` once the loop took it (or [`APPLY_TIMEOUT`] passed).
    /// Polls the acknowledgement from a blocking thread.
    pub(crate) fn submit(&self, request: Request, origin: Origin) -> Answer {
        let name = request.name();
        let seq = match self.queue(request, origin) {
            Ok(s) => s,
            Err(e) => return Answer::error(name, e),
        };
        let t0 = Instant::now();
        loop {
            if let Some(o) = self.ack(seq) {
                return answer_of(request, o);
            }
            if t0.elapsed() > APPLY_TIMEOUT {
                return Answer::error(name, timeout_message());
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// The answer for a request the loop took with outcome `o`.
pub(crate) fn answer_of(request: Request, o: Outcome) -> Answer {
    let name = request.name();
    let message = match (request, o) {
        (Request::Undo { kind }, Outcome::Applied) => format!("{kind} undone"),
        (Request::Claim { client }, Outcome::Applied) => format!(
            "command authority for client {client}: its next valid command takes it (the plant is in its safe state if it was running)"
        ),
        (_, Outcome::Applied) => format!("{name} applied"),
        (_, o) => o.message().to_string(),
    };
    Answer {
        ok: o.applied(),
        request: match request {
            Request::Undo { .. } => "undo".into(),
            _ => name.into(),
        },
        message,
    }
}

/// The words when the loop did not take a request in time.
pub(crate) fn timeout_message() -> String {
    format!(
        "the loop did not take it within {} s (is the plant running?)",
        APPLY_TIMEOUT.as_secs()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::action::Action;

    fn cfg() -> crate::config::Config {
        crate::model::parse_config(
            &crate::config::read_text(std::path::Path::new("config/rehearsal-shaft.toml")).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn requests_parse_into_one_request_or_a_one_line_error() {
        let c = cfg();
        assert_eq!(
            parse_request("kind = \"emergency-stop\"", &c),
            Ok(Parsed::Loop(Request::Start {
                action: Action::EmergencyStop,
                duration_s: None
            }))
        );
        assert_eq!(
            parse_request("undo = \"brake-fade\"", &c),
            Ok(Parsed::Loop(Request::Undo { kind: "brake-fade" }))
        );
        assert_eq!(
            parse_request("claim = 3", &c),
            Ok(Parsed::Loop(Request::Claim { client: 3 }))
        );
        assert_eq!(parse_request("info = true", &c), Ok(Parsed::Info));
        for bad in [
            "undo = \"emergency-stop\"",
            "undo = \"nope\"",
            "undo = 3",
            "claim = 0",
            "claim = 65",
            "claim = 2, kind = \"bus-off\"",
            "info = false",
            "kind = \"payload\"",
            "= = =",
            "kind = \"",
        ] {
            let e = parse_request(bad, &c).expect_err(bad);
            assert!(!e.contains('\n'), "{bad}: {e:?}");
        }
    }
}
