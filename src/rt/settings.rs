//! The loop's settings, built once from the config and the transport (the tick never reads
//! the config).

use super::pacer::{PacerConfig, StallPolicy};
use crate::config::Config;

/// Which kind of transport the plant serves (sets the watchdog default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// Kernel SocketCAN: hardware-like timing.
    SocketCan,
    /// The socketcand TCP server: soft real time.
    Socketcand,
    /// In-process (virtual time, tests): hardware-like.
    InProcess,
    /// No bus (timing benchmarks).
    Null,
}

impl Transport {
    /// Name for logs.
    pub fn name(self) -> &'static str {
        match self {
            Transport::SocketCan => "SocketCAN",
            Transport::Socketcand => "socketcand (TCP)",
            Transport::InProcess => "in-process",
            Transport::Null => "null",
        }
    }
}

/// Everything the tick needs from the config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Watchdog: listening time without a valid command before the safe state, ns.
    pub watchdog_ns: u64,
    /// Safety brake torque when applied, N m.
    pub brake_torque_nm: f64,
    /// Publish every this many ticks.
    pub publish_every: u64,
    /// Trace every this many ticks.
    pub trace_every: u64,
    /// What a stall does (the tick acts on `Trip`; the pacer on the others).
    pub stall_policy: StallPolicy,
    /// `TimingDegraded` stays set this many ticks after a stall.
    pub timing_hold_ticks: u64,
    /// Histograms are handed off the thread every this many ticks.
    pub swap_every: u64,
    /// The transport the watchdog was chosen for.
    pub transport: Transport,
    /// Only this client may command (`--command-client`; the server gives it number 1).
    pub fixed_source: Option<u16>,
    /// Largest alive-counter step accepted (`hil.max_alive_delta`).
    pub max_alive_delta: u8,
}

impl LoopSettings {
    /// From a validated config. `lockstep` publishes every tick.
    pub fn from_config(cfg: &Config, transport: Transport, lockstep: bool) -> Self {
        let h = &cfg.hil;
        let rate = (1.0 / cfg.sim.dt_s).round().max(1.0) as u64;
        Self {
            watchdog_ns: (watchdog_ms(cfg, transport) * 1e6).round() as u64,
            brake_torque_nm: h.brake_torque_nm,
            publish_every: if lockstep {
                1
            } else {
                h.publish_every_ticks.max(1) as u64
            },
            trace_every: cfg.sim.trace_every.max(1) as u64,
            stall_policy: h.stall_policy,
            timing_hold_ticks: rate,
            swap_every: rate,
            transport,
            fixed_source: None,
            max_alive_delta: h.max_alive_delta,
        }
    }

    /// Only client `c` may command.
    pub fn with_fixed_source(self, c: Option<u16>) -> Self {
        Self {
            fixed_source: c,
            ..self
        }
    }

    /// The same with another publish period (the virtual-time runs choose theirs).
    pub fn publishing_every(self, ticks: u64) -> Self {
        Self {
            publish_every: ticks.max(1),
            ..self
        }
    }
}

/// The watchdog in force for `transport`, ms.
pub fn watchdog_ms(cfg: &Config, transport: Transport) -> f64 {
    let h = &cfg.hil;
    h.watchdog_ms.unwrap_or(match transport {
        Transport::Socketcand => h.watchdog_socketcand_ms,
        _ => h.watchdog_socketcan_ms,
    })
}

/// The real-time pacing of a validated config.
pub fn pacer_config(cfg: &Config) -> PacerConfig {
    PacerConfig {
        period_ns: (cfg.sim.dt_s * 1e9).round().max(1.0) as u64,
        max_catch_up: cfg.hil.max_catch_up_ticks as u64,
        max_stall_ns: (cfg.hil.max_stall_ms * 1e6).round() as u64,
        policy: cfg.hil.stall_policy,
    }
}
