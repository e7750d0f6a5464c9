//! Loop statistics: per-phase duration and wake-up lateness histograms (hdrhistogram, ns),
//! and counters. The real-time thread records into its own histograms and periodically swaps
//! them for empty ones through two bounded channels (no allocation, no formatting on that
//! thread); the statistics thread merges, logs and reports.

use hdrhistogram::Histogram;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;

/// Histograms of one reporting interval, ns.
#[derive(Debug, Clone)]
pub struct PhaseHists {
    /// Wake-up lateness after the deadline.
    pub(crate) lateness: Histogram<u64>,
    /// read bus + decode + latch.
    pub(crate) read: Histogram<u64>,
    /// plant step.
    pub(crate) step: Histogram<u64>,
    /// encode + write bus + record.
    pub(crate) write: Histogram<u64>,
    /// The whole tick (actions to stats).
    pub(crate) tick: Histogram<u64>,
    /// Gap between the arrivals of consecutive valid commands (stamped arrivals, or the
    /// tick times at which they were read).
    pub(crate) command_gap: Histogram<u64>,
}

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds are valid")
}

impl PhaseHists {
    /// Empty histograms (1 ns .. 10 s, 3 significant digits).
    pub fn new() -> Self {
        Self {
            lateness: hist(),
            read: hist(),
            step: hist(),
            write: hist(),
            tick: hist(),
            command_gap: hist(),
        }
    }
    /// Empty them (no allocation).
    pub(crate) fn reset(&mut self) {
        self.lateness.reset();
        self.read.reset();
        self.step.reset();
        self.write.reset();
        self.tick.reset();
        self.command_gap.reset();
    }
    /// Add another set.
    pub(crate) fn add(&mut self, o: &PhaseHists) {
        let _ = self.lateness.add(&o.lateness);
        let _ = self.read.add(&o.read);
        let _ = self.step.add(&o.step);
        let _ = self.write.add(&o.write);
        let _ = self.tick.add(&o.tick);
        let _ = self.command_gap.add(&o.command_gap);
    }
    /// Record without allocating (values saturate at the upper bound).
    #[inline]
    pub(crate) fn record(h: &mut Histogram<u64>, v_ns: u64) {
        h.saturating_record(v_ns.max(1));
    }
}

impl Default for PhaseHists {
    fn default() -> Self {
        Self::new()
    }
}

/// Counters shared with the statistics side (relaxed atomics).
#[derive(Debug)]
pub struct Counters {
    /// Ticks run.
    pub ticks: AtomicU64,
    /// Ticks that ended after the next tick's deadline.
    pub overruns: AtomicU64,
    /// Deadlines skipped without a tick (beyond the catch-up limit).
    pub missed_cycles: AtomicU64,
    /// Ticks that started a whole period or more behind their deadline (run back to back).
    pub catch_up_ticks: AtomicU64,
    /// Gaps between tick starts longer than the period plus `hil.max_stall_ms`.
    pub stalls: AtomicU64,
    /// The longest stall, ns.
    pub max_stall_ns: AtomicU64,
    /// Plant time stood still for stalls (policy `pause`), ns.
    pub paused_ns: AtomicU64,
    /// Stalls in the real-time rest after a lockstep controller left, before any frame or action
    /// arrived: no input was timed, so they leave the run timing-valid (`rt::lockstep`).
    pub tail_stalls: AtomicU64,
    /// The longest of [`Self::tail_stalls`], ns.
    pub tail_max_stall_ns: AtomicU64,
    /// Deadlines skipped beyond the catch-up limit in that untimed rest.
    pub tail_missed_cycles: AtomicU64,
    /// Frames received.
    pub(crate) frames_rx: AtomicU64,
    /// Frames sent.
    pub(crate) frames_tx: AtomicU64,
    /// Frames the bus could not take (TX queue full).
    pub(crate) tx_dropped: AtomicU64,
    /// Bus errors (interface down, I/O).
    pub(crate) bus_errors: AtomicU64,
    /// Command frames rejected (all kinds; per kind in the checker's counters).
    pub rejected: AtomicU64,
    /// Valid commands applied.
    pub commands: AtomicU64,
    /// Records the recorder could not take.
    pub record_dropped: AtomicU64,
    /// Watchdog trips.
    pub watchdog_trips: AtomicU64,
    /// Plant signals sent saturated at their DBC range.
    pub(crate) saturated_signals: AtomicU64,
    /// Rejections by kind (indexed like `Reject::ALL`).
    pub(crate) rejected_by_kind: [AtomicU64; crate::can::command::REJECT_KINDS],
    /// Supervision trips (all functions; per function in the plant's supervision state).
    pub(crate) supervision_trips: AtomicU64,
    /// Safety-circuit openings by supervision functions whose action is `trip`.
    pub(crate) safety_circuit_trips: AtomicU64,
    /// Faults and events injected (scenario events and live injections, starts and ends).
    pub(crate) events_applied: AtomicU64,
    /// Live injections refused because every timed-injection slot was busy.
    pub(crate) injections_refused: AtomicU64,
    /// Received frames an injected bus fault dropped.
    pub injected_rx_dropped: AtomicU64,
    /// Plant frames an injected bus fault kept off the bus.
    pub injected_tx_dropped: AtomicU64,
    /// Command frames an injected fault corrupted.
    pub injected_corrupted: AtomicU64,
    /// The client commanding now (0 = none, or a bus without clients).
    pub command_source: AtomicU64,
    /// Changes of the command source.
    pub(crate) command_source_changes: AtomicU64,
    /// Valid commands by client (index `Frame::client`: 0 = unknown or single peer).
    pub client_commands: [AtomicU64; Counters::CLIENT_SLOTS],
    /// Rejected frames by client (as `client_commands`).
    pub client_rejected: [AtomicU64; Counters::CLIENT_SLOTS],
}

impl Default for Counters {
    fn default() -> Self {
        Self {
            ticks: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            missed_cycles: AtomicU64::new(0),
            catch_up_ticks: AtomicU64::new(0),
            stalls: AtomicU64::new(0),
            max_stall_ns: AtomicU64::new(0),
            paused_ns: AtomicU64::new(0),
            tail_stalls: AtomicU64::new(0),
            tail_max_stall_ns: AtomicU64::new(0),
            tail_missed_cycles: AtomicU64::new(0),
            frames_rx: AtomicU64::new(0),
            frames_tx: AtomicU64::new(0),
            tx_dropped: AtomicU64::new(0),
            bus_errors: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            commands: AtomicU64::new(0),
            record_dropped: AtomicU64::new(0),
            watchdog_trips: AtomicU64::new(0),
            saturated_signals: AtomicU64::new(0),
            rejected_by_kind: std::array::from_fn(|_| AtomicU64::new(0)),
            supervision_trips: AtomicU64::new(0),
            safety_circuit_trips: AtomicU64::new(0),
            events_applied: AtomicU64::new(0),
            injections_refused: AtomicU64::new(0),
            injected_rx_dropped: AtomicU64::new(0),
            injected_tx_dropped: AtomicU64::new(0),
            injected_corrupted: AtomicU64::new(0),
            command_source: AtomicU64::new(0),
            command_source_changes: AtomicU64::new(0),
            client_commands: std::array::from_fn(|_| AtomicU64::new(0)),
            client_rejected: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }
}

impl Counters {
    /// Client slots counted (socketcand's 64 clients and "unknown").
    pub(crate) const CLIENT_SLOTS: usize = crate::can::socketcand::server::MAX_CLIENTS + 1;
    /// Raise a counter to `v` if it is below.
    #[inline]
    pub(crate) fn max(c: &AtomicU64, v: u64) {
        c.fetch_max(v, Ordering::Relaxed);
    }
    /// Add to a counter.
    #[inline]
    pub(crate) fn add(c: &AtomicU64, n: u64) {
        c.fetch_add(n, Ordering::Relaxed);
    }
    /// Read a counter.
    pub fn get(c: &AtomicU64) -> u64 {
        c.load(Ordering::Relaxed)
    }
}

/// Real-time side of the histogram swap.
#[derive(Debug)]
pub struct StatsPipe {
    /// Histograms being recorded.
    pub cur: Box<PhaseHists>,
    full: SyncSender<Box<PhaseHists>>,
    empty: Receiver<Box<PhaseHists>>,
}

/// Statistics side of the histogram swap.
#[derive(Debug)]
pub struct StatsSink {
    full: Receiver<Box<PhaseHists>>,
    empty: SyncSender<Box<PhaseHists>>,
    /// Everything merged so far.
    pub(crate) total: PhaseHists,
    /// Merged since the last [`StatsSink::take_interval`] (per-minute soak statistics).
    pub(crate) interval: PhaseHists,
}

/// A connected pipe/sink pair with two spare histogram sets.
pub fn stats_channel() -> (StatsPipe, StatsSink) {
    let (ft, fr) = sync_channel(2);
    let (et, er) = sync_channel(2);
    for _ in 0..2 {
        et.send(Box::new(PhaseHists::new()))
            .expect("fresh channel has room");
    }
    (
        StatsPipe {
            cur: Box::new(PhaseHists::new()),
            full: ft,
            empty: er,
        },
        StatsSink {
            full: fr,
            empty: et,
            total: PhaseHists::new(),
            interval: PhaseHists::new(),
        },
    )
}

impl StatsPipe {
    /// Hand the current histograms over if an empty set is available (never blocks).
    pub(crate) fn publish(&mut self) {
        if let Ok(fresh) = self.empty.try_recv() {
            let full = std::mem::replace(&mut self.cur, fresh);
            if let Err(e) = self.full.try_send(full) {
                // cannot happen with the pool sizes above; keep recording into it
                let back = match e {
                    std::sync::mpsc::TrySendError::Full(b)
                    | std::sync::mpsc::TrySendError::Disconnected(b) => b,
                };
                let fresh = std::mem::replace(&mut self.cur, back);
                let _ = self.full.try_send(fresh);
            }
        }
    }
}

impl StatsSink {
    /// Lateness and step percentiles since the last call, then start a new interval.
    pub(crate) fn take_interval(&mut self) -> (Percentiles, Percentiles) {
        let r = (
            Percentiles::of(&self.interval.lateness),
            Percentiles::of(&self.interval.step),
        );
        self.interval.reset();
        r
    }

    /// Merge every set handed over into the totals, the soak interval and `status` (the
    /// status line's window, which its caller resets when it prints).
    pub fn drain(&mut self, status: &mut PhaseHists) {
        while let Ok(mut h) = self.full.try_recv() {
            self.total.add(&h);
            self.interval.add(&h);
            status.add(&h);
            h.reset();
            let _ = self.empty.try_send(h);
        }
    }
}

/// Percentiles of one histogram, us.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Percentiles {
    /// Samples.
    pub(crate) count: u64,
    /// Median, us.
    pub(crate) p50_us: f64,
    /// 99th percentile, us.
    pub(crate) p99_us: f64,
    /// 99.9th percentile, us.
    pub(crate) p999_us: f64,
    /// Maximum, us.
    pub(crate) max_us: f64,
}

impl Percentiles {
    /// From a ns histogram.
    pub(crate) fn of(h: &Histogram<u64>) -> Self {
        let us = |v: u64| v as f64 / 1000.0;
        if h.is_empty() {
            return Self {
                count: 0,
                p50_us: 0.0,
                p99_us: 0.0,
                p999_us: 0.0,
                max_us: 0.0,
            };
        }
        Self {
            count: h.len(),
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
        }
    }
}

/// The final report (`--stats-json`).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Loop mode.
    pub mode: String,
    /// Tick rate, Hz.
    pub(crate) rate_hz: f64,
    /// Wake-up lateness (real-time mode).
    pub(crate) lateness: Percentiles,
    /// Read phase duration.
    pub(crate) read: Percentiles,
    /// Step phase duration.
    pub(crate) step: Percentiles,
    /// Write phase duration.
    pub(crate) write: Percentiles,
    /// Whole tick duration.
    pub(crate) tick: Percentiles,
    /// Gaps between consecutive valid commands.
    pub(crate) command_gap: Percentiles,
    /// The watchdog in force, ms, and the transport it was chosen for.
    pub(crate) watchdog_ms: f64,
    /// See `watchdog_ms`.
    pub(crate) transport: String,
    /// Counters.
    pub(crate) counters: std::collections::BTreeMap<String, u64>,
    /// Real-time set-up achieved.
    pub(crate) rt_setup: super::sched::RtSetup,
    /// The socketcand server's connections, if it served (per client: rx, tx, over quota,
    /// throttled, forward drops; and the plant's per-client commands and rejections).
    pub(crate) clients: Vec<ClientReport>,
}

/// One client connection in the report.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct ClientReport {
    /// The server's view.
    #[serde(flatten)]
    pub(crate) server: crate::can::socketcand::server::ClientSummary,
    /// Valid commands the plant took from this client's slot (all its connections).
    pub(crate) commands_applied: u64,
    /// Frames the plant rejected from this slot (all its connections).
    pub(crate) frames_rejected: u64,
}

impl Report {
    /// Build from the merged histograms and the counters.
    pub(crate) fn new(
        mode: &str,
        rate_hz: f64,
        h: &PhaseHists,
        c: &Counters,
        rt: super::sched::RtSetup,
    ) -> Self {
        let mut m = std::collections::BTreeMap::new();
        let g = Counters::get;
        for (k, v) in [
            ("ticks", g(&c.ticks)),
            ("overruns", g(&c.overruns)),
            ("missed_cycles", g(&c.missed_cycles)),
            ("catch_up_ticks", g(&c.catch_up_ticks)),
            ("stalls", g(&c.stalls)),
            ("max_stall_us", g(&c.max_stall_ns) / 1000),
            ("paused_us", g(&c.paused_ns) / 1000),
            ("tail_stalls", g(&c.tail_stalls)),
            ("tail_max_stall_us", g(&c.tail_max_stall_ns) / 1000),
            ("tail_missed_cycles", g(&c.tail_missed_cycles)),
            ("frames_rx", g(&c.frames_rx)),
            ("frames_tx", g(&c.frames_tx)),
            ("tx_dropped", g(&c.tx_dropped)),
            ("bus_errors", g(&c.bus_errors)),
            ("commands_applied", g(&c.commands)),
            ("frames_rejected", g(&c.rejected)),
            ("record_dropped", g(&c.record_dropped)),
            ("watchdog_trips", g(&c.watchdog_trips)),
            ("saturated_signals", g(&c.saturated_signals)),
            ("supervision_trips", g(&c.supervision_trips)),
            ("safety_circuit_trips", g(&c.safety_circuit_trips)),
            ("events_applied", g(&c.events_applied)),
            ("injections_refused", g(&c.injections_refused)),
            ("injected_rx_dropped", g(&c.injected_rx_dropped)),
            ("injected_tx_dropped", g(&c.injected_tx_dropped)),
            ("injected_corrupted", g(&c.injected_corrupted)),
            ("command_source_changes", g(&c.command_source_changes)),
        ] {
            m.insert(k.to_string(), v);
        }
        for (i, r) in crate::can::command::Reject::ALL.iter().enumerate() {
            m.insert(format!("rejected_{}", r.name()), g(&c.rejected_by_kind[i]));
        }
        Self {
            mode: mode.into(),
            rate_hz,
            lateness: Percentiles::of(&h.lateness),
            read: Percentiles::of(&h.read),
            step: Percentiles::of(&h.step),
            write: Percentiles::of(&h.write),
            tick: Percentiles::of(&h.tick),
            command_gap: Percentiles::of(&h.command_gap),
            watchdog_ms: 0.0,
            transport: String::new(),
            counters: m,
            rt_setup: rt,
            clients: Vec::new(),
        }
    }

    /// Add the watchdog in force.
    pub(crate) fn with_watchdog(mut self, ms: f64, transport: &str) -> Self {
        self.watchdog_ms = ms;
        self.transport = transport.into();
        self
    }

    /// Add the socketcand server's counters and connections.
    pub(crate) fn with_server(
        mut self,
        stats: &crate::can::socketcand::ServerStats,
        clients: Vec<crate::can::socketcand::server::ClientSummary>,
        c: &Counters,
    ) -> Self {
        for (k, v) in stats.totals() {
            self.counters.insert(k.to_string(), v);
        }
        let g = Counters::get;
        self.clients = clients
            .into_iter()
            .map(|s| ClientReport {
                commands_applied: g(&c.client_commands[s.slot + 1]),
                frames_rejected: g(&c.client_rejected[s.slot + 1]),
                server: s,
            })
            .collect();
        self
    }

    /// A plain-text table.
    pub(crate) fn table(&self) -> String {
        let mut s = format!(
            "loop statistics ({} mode, {} Hz)\n",
            self.mode, self.rate_hz
        );
        s += &format!(
            "  {:<10} {:>9} {:>9} {:>9} {:>9} {:>10}\n",
            "phase [us]", "p50", "p99", "p99.9", "max", "samples"
        );
        for (n, p) in [
            ("lateness", &self.lateness),
            ("read", &self.read),
            ("step", &self.step),
            ("write", &self.write),
            ("tick", &self.tick),
            ("cmd gap", &self.command_gap),
        ] {
            s += &format!(
                "  {:<10} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>10}\n",
                n, p.p50_us, p.p99_us, p.p999_us, p.max_us, p.count
            );
        }
        if self.watchdog_ms > 0.0 {
            s += &format!(
                "  {:<28} {} ms ({})\n",
                "watchdog", self.watchdog_ms, self.transport
            );
        }
        for (k, v) in &self.counters {
            if *v > 0 || !(k.starts_with("rejected_") || k.starts_with("server_")) {
                s += &format!("  {k:<28} {v}\n");
            }
        }
        if !self.clients.is_empty() {
            // rx, tx, over-quota and throttled are the connection's; the plant counts applied
            // and rejected per client number, over all its connections: shown once, on the
            // number's last row ("-" on its earlier ones).
            s += "  (per connection; applied and rejected per client number, on its last row)\n";
            s += &format!(
                "  {:<6} {:<22} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}  ended\n",
                "client", "peer", "rx", "tx", "applied", "rejected", "over-quota", "throttled"
            );
            for (i, c) in self.clients.iter().enumerate() {
                let last_of_slot = !self.clients[i + 1..]
                    .iter()
                    .any(|o| o.server.slot == c.server.slot);
                let per_number = |v: u64| {
                    if last_of_slot {
                        v.to_string()
                    } else {
                        "-".to_string()
                    }
                };
                s += &format!(
                    "  {:<6} {:<22} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}  {}\n",
                    c.server.slot + 1,
                    c.server.peer,
                    c.server.rx,
                    c.server.tx,
                    per_number(c.commands_applied),
                    per_number(c.frames_rejected),
                    c.server.over_quota,
                    c.server.throttled,
                    if c.server.connected {
                        "connected"
                    } else {
                        &c.server.ended
                    }
                );
            }
        }
        s
    }
}

/// Shared handle to the counters.
pub(crate) type SharedCounters = Arc<Counters>;

/// Resident set size of this process, kB (Linux `/proc/self/statm`; 0 elsewhere).
pub(crate) fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .nth(1)
                .and_then(|p| p.parse::<u64>().ok())
        })
        .map(|pages| pages * (page_size() / 1024))
        .unwrap_or(0)
}

#[cfg(not(target_os = "linux"))]
fn page_size() -> u64 {
    4096
}

#[cfg(target_os = "linux")]
fn page_size() -> u64 {
    // SAFETY: sysconf has no preconditions.
    let p = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    if p > 0 {
        p as u64
    } else {
        4096
    }
}
