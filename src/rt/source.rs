//! Which client commands the hoist: one at a time. The first client to send a well-formed
//! `DriveCommand` becomes the command source (or the one named with `--command-client`,
//! which the socketcand server gives client number 1); commands from any other client are
//! rejected and counted for that client. The source changes only after its silence tripped
//! the watchdog (a controller that crashed and reconnected), never while it commands. Every
//! change is a loop event (an audit line and a row in `events.csv`). Frames without a client
//! (SocketCAN, in-memory) are not arbitrated: the bus itself is the source.

/// What to do with a well-formed command from a client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admit {
    /// From the source.
    Source,
    /// From a client that now becomes the source (`previous`: 0 = none before).
    NewSource {
        /// The source before.
        previous: u16,
    },
    /// From another client: rejected.
    Reject,
}

/// The arbiter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CommandArbiter {
    fixed: Option<u16>,
    current: Option<u16>,
}

impl CommandArbiter {
    /// `fixed`: only this client may command (the named `--command-client`).
    pub fn new(fixed: Option<u16>) -> Self {
        Self {
            fixed,
            current: None,
        }
    }

    /// The command source now (0 = none yet).
    pub fn source(&self) -> u16 {
        self.current.unwrap_or(0)
    }

    /// A well-formed command from `client`; `watchdog_tripped`: the source's silence tripped
    /// the watchdog (it may then be replaced).
    pub fn admit(&mut self, client: u16, watchdog_tripped: bool) -> Admit {
        if client == 0 {
            return Admit::Source;
        }
        if let Some(f) = self.fixed {
            if client != f {
                return Admit::Reject;
            }
        }
        match self.current {
            Some(c) if c == client => Admit::Source,
            Some(c) if watchdog_tripped => {
                self.current = Some(client);
                Admit::NewSource { previous: c }
            }
            Some(_) => Admit::Reject,
            None => {
                self.current = Some(client);
                Admit::NewSource { previous: 0 }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_client_commands_until_its_silence_trips_the_watchdog() {
        let mut a = CommandArbiter::new(None);
        assert_eq!(a.admit(3, false), Admit::NewSource { previous: 0 });
        assert_eq!(a.admit(3, false), Admit::Source);
        assert_eq!(
            a.admit(5, false),
            Admit::Reject,
            "another client while 3 commands"
        );
        assert_eq!(a.admit(5, true), Admit::NewSource { previous: 3 });
        assert_eq!(a.admit(3, false), Admit::Reject);
        assert_eq!(
            a.admit(0, false),
            Admit::Source,
            "no client identity: not arbitrated"
        );
    }

    #[test]
    fn a_named_client_is_the_only_one_ever() {
        let mut a = CommandArbiter::new(Some(1));
        assert_eq!(a.admit(2, false), Admit::Reject);
        assert_eq!(a.admit(2, true), Admit::Reject);
        assert_eq!(a.admit(1, false), Admit::NewSource { previous: 0 });
    }
}
