//! Who commands the hoist: command authority is a session of one connection, never a slot
//! number.
//!
//! * A client is a connection: its client number (the transport's slot) and the connection's
//!   serial, which the transport never gives twice. A new connection in a freed slot is a
//!   new client.
//! * While a session holds authority, commands from every other client are rejected and
//!   counted for that client.
//! * The session ends when its connection goes away (the loop then trips the watchdog exactly
//!   as for silence), when its silence trips the watchdog, or when the operator claims
//!   authority for another client.
//! * With no session, a client takes authority with its first valid command, and only while
//!   the plant is safe (Ready with the brake applied, SafeState, Fault): nobody takes over a
//!   moving hoist. An operator's claim (the inject socket or the console) names the only
//!   client that may take it next; `--commander` pins the only one that ever may.
//! * Every change is a loop event (an audit line and a row in `events.csv`).
//!
//! Frames without a client (SocketCAN, in-memory buses) are not arbitrated: the bus itself
//! is the source.

/// A client of a multi-client transport: (client number, connection serial).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Client {
    /// Client number (the transport's slot + 1; 0 = not known).
    pub number: u16,
    /// The connection's serial (never reused; 0 = not known).
    pub(crate) conn: u32,
}

/// How a session began.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handover {
    /// The first commander of the run.
    First,
    /// After the session before ended (disconnect, silence).
    AfterLoss,
    /// The client the operator claimed authority for.
    Operator,
}

impl Handover {
    /// Words for the audit line.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Handover::First => "first valid command",
            Handover::AfterLoss => "first valid command after the last commander's session ended",
            Handover::Operator => "claimed by the operator",
        }
    }
}

/// What to do with a well-formed command from a client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Admit {
    /// From the commander (or from a transport without clients).
    Source,
    /// From a client that now takes authority.
    NewSource {
        /// The commander before (None: none this run).
        previous: Option<Client>,
        /// How.
        how: Handover,
    },
    /// From another client: rejected.
    Reject,
}

/// Why a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionEnd {
    /// The connection closed.
    Disconnected,
    /// Its silence tripped the watchdog.
    Silent,
    /// The operator claimed authority for another client.
    Claimed,
}

impl SessionEnd {
    /// Words for the audit line.
    pub(crate) fn name(self) -> &'static str {
        match self {
            SessionEnd::Disconnected => "its connection closed",
            SessionEnd::Silent => "its silence tripped the watchdog",
            SessionEnd::Claimed => "the operator claimed authority for another client",
        }
    }
}

/// A claim for a client that may not command (`--commander` pins another, or number 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ClaimRefused;

/// The arbiter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct CommandArbiter {
    pinned: Option<u16>,
    designated: Option<u16>,
    current: Option<Client>,
    previous: Option<Client>,
}

impl CommandArbiter {
    /// `pinned`: only this client number may ever command (`--commander`).
    pub(crate) fn new(pinned: Option<u16>) -> Self {
        Self {
            pinned,
            ..Self::default()
        }
    }

    /// The commander now.
    pub(crate) fn current(&self) -> Option<Client> {
        self.current
    }

    /// A well-formed command from `c`; `plant_safe`: the plant is Ready, safe or faulted.
    pub(crate) fn admit(&mut self, c: Client, plant_safe: bool) -> Admit {
        if c.number == 0 {
            return Admit::Source;
        }
        if self.pinned.is_some_and(|p| p != c.number) {
            return Admit::Reject;
        }
        if self.current == Some(c) {
            return Admit::Source;
        }
        if self.current.is_some() || !plant_safe {
            return Admit::Reject;
        }
        if self.designated.is_some_and(|d| d != c.number) {
            return Admit::Reject;
        }
        let how = if self.designated.take().is_some() {
            Handover::Operator
        } else if self.previous.is_some() {
            Handover::AfterLoss
        } else {
            Handover::First
        };
        self.current = Some(c);
        Admit::NewSource {
            previous: self.previous,
            how,
        }
    }

    /// End the commander's session (if any); returns it.
    pub(crate) fn end_session(&mut self) -> Option<Client> {
        let c = self.current.take();
        if c.is_some() {
            self.previous = c;
        }
        c
    }

    /// The operator claims authority for client `number`: it is the only one that may take
    /// authority next. Returns the session this ends, if another client held it. Refused
    /// when `--commander` pins someone else.
    pub(crate) fn claim(&mut self, number: u16) -> Result<Option<Client>, ClaimRefused> {
        if number == 0 || self.pinned.is_some_and(|p| p != number) {
            return Err(ClaimRefused);
        }
        self.designated = Some(number);
        match self.current {
            Some(c) if c.number == number => {
                self.designated = None;
                Ok(None)
            }
            Some(_) => Ok(self.end_session()),
            None => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(number: u16, conn: u32) -> Client {
        Client { number, conn }
    }

    #[test]
    fn authority_is_the_connection_not_the_slot() {
        let mut a = CommandArbiter::new(None);
        assert_eq!(
            a.admit(c(1, 7), true),
            Admit::NewSource {
                previous: None,
                how: Handover::First
            }
        );
        assert_eq!(a.admit(c(1, 7), false), Admit::Source);
        assert_eq!(
            a.admit(c(2, 8), true),
            Admit::Reject,
            "another client while 1 commands"
        );
        assert_eq!(
            a.admit(c(1, 9), true),
            Admit::Reject,
            "a new connection in the same slot is another client"
        );
        assert_eq!(a.end_session(), Some(c(1, 7)));
        assert_eq!(
            a.admit(c(1, 9), false),
            Admit::Reject,
            "nobody takes over a plant that is not safe"
        );
        assert_eq!(
            a.admit(c(1, 9), true),
            Admit::NewSource {
                previous: Some(c(1, 7)),
                how: Handover::AfterLoss
            }
        );
        assert_eq!(
            a.admit(c(0, 0), false),
            Admit::Source,
            "no identity: not arbitrated"
        );
    }

    #[test]
    fn an_operator_claim_names_the_only_client_that_may_take_authority() {
        let mut a = CommandArbiter::new(None);
        assert_eq!(a.claim(3), Ok(None));
        assert_eq!(a.admit(c(2, 1), true), Admit::Reject);
        assert!(matches!(
            a.admit(c(3, 2), true),
            Admit::NewSource {
                how: Handover::Operator,
                ..
            }
        ));
        assert_eq!(a.claim(4), Ok(Some(c(3, 2))), "the claim ends 3's session");
        assert_eq!(a.admit(c(3, 2), true), Admit::Reject);
        assert!(matches!(a.admit(c(4, 5), true), Admit::NewSource { .. }));
        assert_eq!(
            a.claim(4),
            Ok(None),
            "claiming the commander changes nothing"
        );
        assert_eq!(a.admit(c(4, 5), false), Admit::Source);
    }

    #[test]
    fn a_pinned_commander_is_the_only_one_ever() {
        let mut a = CommandArbiter::new(Some(1));
        assert_eq!(a.admit(c(2, 1), true), Admit::Reject);
        assert_eq!(a.claim(2), Err(ClaimRefused));
        assert!(matches!(a.admit(c(1, 2), true), Admit::NewSource { .. }));
        a.end_session();
        assert_eq!(a.admit(c(2, 3), true), Admit::Reject);
        assert!(matches!(a.admit(c(1, 4), true), Admit::NewSource { .. }));
    }
}
