//! Opening the bus a run uses, before anything else starts: a socketcand port bound (a taken
//! one fails here, before a controller could reach someone else's plant), a SocketCAN
//! interface opened, or the null bus; and who may reach it (README "Security").

use super::error::RunError;
use crate::can::any::{AnyBus, BusSpec};
use crate::model::settings::Transport;
use crate::rt::sched::{setup_current_thread, RtOptions};
use std::sync::{Arc, Mutex};

/// Who may reach the bus (socketcand; README "Security").
#[derive(Debug, Clone, Default)]
pub(crate) struct Access {
    /// Listening on an address other than loopback is allowed (`--allow-remote`).
    pub(crate) allow_remote: bool,
    /// Only these peers may connect (`--allow-client`).
    pub(crate) allow: Option<Vec<std::net::IpAddr>>,
    /// The one client allowed to command (`--command-client`).
    pub(crate) commander: Option<std::net::SocketAddr>,
}

/// An opened bus and the runtime that serves it.
pub(crate) struct OpenBus {
    pub(crate) bus: AnyBus,
    pub(crate) runtime: Option<tokio::runtime::Runtime>,
    pub(crate) transport: Transport,
    pub(crate) io_warnings: Arc<Mutex<Vec<String>>>,
    pub(crate) fixed_source: Option<u16>,
}

impl OpenBus {
    /// The socketcand address, when serving one.
    pub(crate) fn socketcand_addr(&self) -> Option<std::net::SocketAddr> {
        match &self.bus {
            AnyBus::Server(s) => Some(s.local_addr()),
            _ => None,
        }
    }
}

/// Open the bus now: bind a socketcand port (a taken one fails here), open a SocketCAN
/// interface. `io_rt`: scheduling for the socketcand I/O threads.
pub(crate) fn open_bus(
    spec: &BusSpec,
    io_rt: &RtOptions,
    access: &Access,
) -> Result<OpenBus, RunError> {
    let err = |m: String| RunError::Bus {
        spec: spec.to_string(),
        message: m,
    };
    let io_warnings: Arc<Mutex<Vec<String>>> = Arc::default();
    match spec {
        BusSpec::SocketcandFd(_) => Err(RunError::BadBus(format!(
            "--bus {spec}: an inherited connection is a controller's bus; the plant serves socketcand:HOST:PORT"
        ))),
        BusSpec::Socketcand(addr) => {
            let bind = resolve(addr).map_err(RunError::BadBus)?;
            if !bind.ip().is_loopback() {
                if !access.allow_remote {
                    return Err(RunError::NotPermitted(format!(
                        "listening on {bind} would let other hosts drive the hoist; pass --allow-remote to mean it (README \"Security\")"
                    )));
                }
                tracing::warn!(
                    %bind,
                    allow = ?access.allow,
                    commander = ?access.commander,
                    "SOCKETCAND IS LISTENING BEYOND THIS HOST (--allow-remote): anyone who reaches {bind} can connect; only an authenticated tunnel makes that safe, and nothing here replaces a hard-wired safety circuit"
                );
            }
            let reserved_ids = crate::can::dbc::MESSAGES
                .iter()
                .filter(|(_, id, ext)| !ext && *id != crate::can::dbc::DriveCommand::ID)
                .map(|(_, id, _)| *id)
                .collect();
            // The I/O threads get the loop's real-time treatment (one priority below).
            let io = io_rt.clone();
            let w = io_warnings.clone();
            let setup: Arc<dyn Fn() + Send + Sync> = Arc::new(move || {
                let s = setup_current_thread(&io);
                if let Ok(mut g) = w.lock() {
                    g.extend(s.warnings);
                }
            });
            let cfg = crate::can::socketcand::ServerConfig {
                bind,
                thread_setup: Some(crate::can::socketcand::server::ThreadSetup(setup.clone())),
                allow: access.allow.clone(),
                commander: access.commander,
                reserved_ids,
                ..Default::default()
            };
            let bound = crate::can::socketcand::server::bind(cfg).map_err(|e| {
                let hint = if e.kind() == std::io::ErrorKind::AddrInUse {
                    " (another plant or program holds this port: give another one, e.g. --port or --bus socketcand:127.0.0.1:PORT; port 0 picks a free one)"
                } else {
                    ""
                };
                err(format!("cannot listen on {bind}: {e}{hint}"))
            })?;
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(1)
                .thread_name("hoistsim-io")
                .on_thread_start(move || setup())
                .enable_all()
                .build()
                .map_err(|e| err(format!("starting the I/O runtime: {e}")))?;
            let bus = crate::can::socketcand::server::serve(runtime.handle(), bound)
                .map_err(|e| err(format!("serving {addr}: {e}")))?;
            Ok(OpenBus {
                bus: AnyBus::Server(bus),
                runtime: Some(runtime),
                transport: Transport::Socketcand,
                io_warnings,
                fixed_source: access.commander.map(|_| 1),
            })
        }
        #[cfg(all(target_os = "linux", feature = "socketcan"))]
        BusSpec::SocketCan(iface) => Ok(OpenBus {
            bus: crate::can::socketcan_bus::open(iface)
                .map(AnyBus::SocketCan)
                .map_err(|e| err(e.to_string()))?,
            runtime: None,
            transport: Transport::SocketCan,
            io_warnings,
            fixed_source: None,
        }),
        #[cfg(not(all(target_os = "linux", feature = "socketcan")))]
        BusSpec::SocketCan(iface) => Err(err(crate::can::socketcan_bus::open(iface)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default())),
        BusSpec::Null => Ok(OpenBus {
            bus: AnyBus::Null,
            runtime: None,
            transport: Transport::Null,
            io_warnings,
            fixed_source: None,
        }),
    }
}

/// The scheduling of the socketcand I/O threads for a loop scheduled `rt`: the same, one
/// FIFO priority below the loop, not pinned (they share the other CPU with the controller).
pub(crate) fn io_thread_options(rt: &RtOptions) -> RtOptions {
    RtOptions {
        fifo_priority: rt.fifo_priority.map(|p| (p - 1).max(1)),
        mlockall: false,
        cpu: None,
    }
}

/// `IP` or `IP:PORT` (a peer on the command line).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PeerArg(pub std::net::SocketAddr);

impl std::str::FromStr for PeerArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        s.parse::<std::net::SocketAddr>()
            .or_else(|_| {
                s.parse::<std::net::IpAddr>()
                    .map(|ip| std::net::SocketAddr::new(ip, 0))
            })
            .map(PeerArg)
            .map_err(|_| format!("{s:?}: give an IP address or IP:PORT"))
    }
}

/// `HOST:PORT` as the address to bind: an IP literal, or a name that resolves on this host
/// (`localhost`); the IPv4 address first.
pub(crate) fn resolve(addr: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::ToSocketAddrs;
    if let Ok(a) = addr.parse() {
        return Ok(a);
    }
    let all: Vec<std::net::SocketAddr> = addr
        .to_socket_addrs()
        .map_err(|e| format!("{addr}: {e} (give an address, e.g. 127.0.0.1:29536)"))?
        .collect();
    all.iter()
        .find(|a| a.is_ipv4())
        .or(all.first())
        .copied()
        .ok_or_else(|| format!("{addr}: resolves to no address"))
}

/// A TCP socket bound now on 127.0.0.1, to be connected to the plant and handed to a
/// controller process: its address is known before the plant serves, so the plant can pin it
/// as its only commander (`--commander`). No other process can bind that address meanwhile,
/// and the connection is made by this process: nothing can race it.
pub(crate) struct CommanderSocket {
    sock: socket2::Socket,
    local: std::net::SocketAddr,
}

impl CommanderSocket {
    /// Bind a fresh port on 127.0.0.1.
    pub(crate) fn bind() -> std::io::Result<Self> {
        let sock = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None)?;
        sock.bind(&std::net::SocketAddr::from(([127, 0, 0, 1], 0)).into())?;
        let local = sock
            .local_addr()?
            .as_socket()
            .ok_or_else(|| std::io::Error::other("not an IP socket"))?;
        Ok(Self { sock, local })
    }
    /// The address the plant pins.
    pub(crate) fn local(&self) -> std::net::SocketAddr {
        self.local
    }
    /// Connect to the plant; the connected stream, to hand to the controller with
    /// [`pass_stream`].
    pub(crate) fn connect(
        self,
        plant: std::net::SocketAddr,
    ) -> std::io::Result<std::net::TcpStream> {
        self.sock.connect(&plant.into())?;
        Ok(self.sock.into())
    }
}

/// Let `cmd`'s child inherit `stream` as its descriptor (returned: the `N` of
/// `--bus socketcand-fd:N`); every other descriptor stays close-on-exec. The parent's copy
/// closes when `stream` drops after the spawn.
pub(crate) fn pass_stream(cmd: &mut std::process::Command, stream: &std::net::TcpStream) -> i32 {
    use std::os::fd::AsRawFd;
    use std::os::unix::process::CommandExt;
    let fd = stream.as_raw_fd();
    // SAFETY: fcntl is async-signal-safe; between fork and exec only this descriptor's flag
    // changes, in the child.
    unsafe {
        cmd.pre_exec(move || {
            let flags = libc::fcntl(fd, libc::F_GETFD);
            if flags < 0 || libc::fcntl(fd, libc::F_SETFD, flags & !libc::FD_CLOEXEC) < 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    fd
}
