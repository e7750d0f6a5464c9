//! The HIL loop's settings, built once here from a validated config and the transport: the
//! real-time side ([`crate::rt`]) never reads the schema, only these numbers.

use crate::config::{self, Config};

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
    pub(crate) fn name(self) -> &'static str {
        match self {
            Transport::SocketCan => "SocketCAN",
            Transport::Socketcand => "socketcand (TCP)",
            Transport::InProcess => "in-process",
            Transport::Null => "null",
        }
    }
}

/// What the real-time loop does about a stall of its own (`hil.stall_policy`; the words are
/// the config's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StallPolicy {
    /// Run the missed ticks back to back (up to the catch-up limit): plant time stays locked
    /// to the wall clock. The stall is flagged.
    CatchUp,
    /// Plant time stops for the stall and resumes, behind the wall clock by the stall.
    Pause,
    /// Catch up, then open the safety circuit: the run is not trusted past a stall.
    Trip,
}

/// Everything the loop, its drivers and its pacer need from the config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Tick period, ns (`sim.dt_s`).
    pub period_ns: u64,
    /// Watchdog: listening time without a valid command before the safe state, ns.
    pub(crate) watchdog_ns: u64,
    /// Safety brake torque when applied, N m.
    pub brake_torque_nm: f64,
    /// Largest drive torque a command may ask for, N m (`hil.max_drive_torque_nm`).
    pub(crate) max_drive_torque_nm: f64,
    /// Publish every this many ticks.
    pub(crate) publish_every: u64,
    /// Trace every this many ticks.
    pub(crate) trace_every: u64,
    /// What a stall does (the tick acts on `Trip`; the pacer on the others).
    pub(crate) stall_policy: StallPolicy,
    /// Most missed deadlines caught up back to back (`hil.max_catch_up_ticks`).
    pub(crate) max_catch_up_ticks: u64,
    /// A gap between tick starts longer than the period plus this is a stall, ns.
    pub(crate) max_stall_ns: u64,
    /// `TimingDegraded` stays set this many ticks after a stall.
    pub(crate) timing_hold_ticks: u64,
    /// Histograms are handed off the thread every this many ticks.
    pub(crate) swap_every: u64,
    /// The transport the watchdog was chosen for.
    pub(crate) transport: Transport,
    /// Only this client may command (`--commander`; the server gives it number 1).
    pub(crate) fixed_source: Option<u16>,
    /// Largest alive-counter step accepted (`hil.max_alive_delta`).
    pub(crate) max_alive_delta: u8,
    /// Seed of the injected bus faults' random choices (`sensors.seed`).
    pub(crate) fault_seed: u64,
    /// Lockstep: wall-clock silence of an armed controller that trips the watchdog, ns.
    pub(crate) lockstep_silence_ns: u64,
    /// The CANopen profile's nodes, when it is the codec (`None`: the DBC).
    pub(crate) canopen: Option<crate::can::canopen::CanOpenSettings>,
}

impl LoopSettings {
    /// From a validated config. `lockstep` publishes every tick.
    pub fn of(cfg: &Config, transport: Transport, lockstep: bool) -> Self {
        let h = &cfg.hil;
        let rate = (1.0 / cfg.sim.dt_s).round().max(1.0) as u64;
        Self {
            period_ns: (cfg.sim.dt_s * 1e9).round().max(1.0) as u64,
            watchdog_ns: (watchdog_ms(cfg, transport) * 1e6).round() as u64,
            brake_torque_nm: h.brake_torque_nm,
            max_drive_torque_nm: h.max_drive_torque_nm,
            publish_every: if lockstep {
                1
            } else {
                h.publish_every_ticks.max(1) as u64
            },
            trace_every: cfg.sim.trace_every.max(1) as u64,
            stall_policy: match h.stall_policy {
                config::StallPolicy::CatchUp => StallPolicy::CatchUp,
                config::StallPolicy::Pause => StallPolicy::Pause,
                config::StallPolicy::Trip => StallPolicy::Trip,
            },
            max_catch_up_ticks: h.max_catch_up_ticks as u64,
            max_stall_ns: (h.max_stall_ms * 1e6).round() as u64,
            timing_hold_ticks: rate,
            swap_every: rate,
            transport,
            fixed_source: None,
            max_alive_delta: h.max_alive_delta,
            fault_seed: cfg.sensors.seed,
            lockstep_silence_ns: (h.lockstep_silence_s * 1e9).round() as u64,
            canopen: (h.profile == config::Profile::Canopen).then(|| canopen_settings(cfg)),
        }
    }

    /// Only client `c` may command.
    pub fn with_fixed_source(self, c: Option<u16>) -> Self {
        Self {
            fixed_source: c,
            ..self
        }
    }

    /// For a run whose controller is in this process (`run --fast`, a scenario in virtual
    /// time): there is no bus to speak a profile on, and the in-process reference controller
    /// talks to the loop in the DBC's frames, so the CANopen profile (if configured) is off.
    pub fn with_in_process_controller(self) -> Self {
        Self {
            canopen: None,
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

    /// The watchdog in force, ms.
    pub(crate) fn watchdog_ms(&self) -> f64 {
        self.watchdog_ns as f64 / 1e6
    }
}

/// The watchdog in force for `transport`, ms.
pub(crate) fn watchdog_ms(cfg: &Config, transport: Transport) -> f64 {
    let h = &cfg.hil;
    h.watchdog_ms.unwrap_or(match transport {
        Transport::Socketcand => h.watchdog_socketcand_ms,
        _ => h.watchdog_socketcan_ms,
    })
}

/// The CANopen node settings of the shaft in `cfg` (`[canopen]`, the drive limit, the
/// encoder and the head-rope count), whatever profile its bus runs.
pub(crate) fn canopen_settings(cfg: &Config) -> crate::can::canopen::CanOpenSettings {
    let (c, h) = (&cfg.canopen, &cfg.hil);
    crate::can::canopen::CanOpenSettings {
        node_ids: c.node_ids(),
        master_node_id: c.master_node_id,
        rated_torque_nm: c.motor_rated_torque_nm,
        max_torque_nm: h.max_drive_torque_nm,
        heartbeat_ms: c.heartbeat_producer_ms,
        consumer_heartbeat_ms: c.heartbeat_consumer_ms,
        counts_per_rev: h.encoder_counts_per_rev,
        ropes: cfg
            .hoist_rope
            .ropes_per_side
            .clamp(1, crate::plant::MAX_ROPES) as u8,
    }
}
