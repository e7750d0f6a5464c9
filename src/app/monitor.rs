//! What a person watching a run sees while it runs, off the real-time thread: the status
//! line, the rate-limited warnings and the `--stats-log` interval lines.

use super::error::RunError;
use crate::can::command::Reject;
use crate::rt::stats::{Counters, Percentiles, PhaseHists};
use std::time::{Duration, Instant};

/// The live status: on a terminal one line redrawn in place five times a second (depth,
/// speed, the distance to the target, tensions, torques, mode, lateness, stalls, and the
/// warnings of the last seconds folded into it); in a pipe a log line every `every` (as
/// CI logs want them).
pub(crate) struct StatusLine {
    every: Duration,
    last: Instant,
    prev: [u64; 5],
    interactive: bool,
    target_m: Option<f64>,
    notices: Vec<(Instant, String)>,
}

/// How long a warning stays in the status line, s.
const NOTICE_S: f64 = 5.0;

impl StatusLine {
    pub(crate) fn new(every_s: f64, target_m: Option<f64>) -> Self {
        Self {
            every: Duration::from_secs_f64(every_s.max(0.0)),
            last: Instant::now(),
            prev: [0; 5],
            interactive: super::terminal::interactive() && every_s > 0.0,
            target_m,
            notices: Vec::new(),
        }
    }
    /// Warnings go into the line on a terminal (true), or to the log (false).
    pub(crate) fn folds_warnings(&self) -> bool {
        self.interactive
    }
    /// A warning to show in the line for a few seconds.
    pub(crate) fn notice(&mut self, text: String) {
        self.notices.push((Instant::now(), text));
    }
    pub(crate) fn maybe_print(
        &mut self,
        snapshot: &crate::rt::snapshot::SnapshotCell,
        c: &Counters,
        server: Option<&crate::can::socketcand::ServerStats>,
        window: &mut PhaseHists,
    ) {
        let period = if self.interactive {
            Duration::from_millis(200)
        } else {
            self.every
        };
        if period.is_zero() || self.last.elapsed() < period {
            return;
        }
        self.last = Instant::now();
        let s = snapshot.read().unwrap_or_default();
        let mode = ["?", "Ready", "Running", "SafeState", "Fault"]
            .get(s.mode as usize)
            .unwrap_or(&"?");
        let to_target = self
            .target_m
            .map(|t| {
                format!(
                    " ({} to target)",
                    super::verdict::distance(t - s.cabin_depth_m[0])
                )
            })
            .unwrap_or_default();
        if self.interactive {
            let lat = Percentiles::of(&window.lateness);
            self.notices
                .retain(|(at, _)| at.elapsed().as_secs_f64() < NOTICE_S);
            let notes: Vec<&str> = self.notices.iter().map(|(_, n)| n.as_str()).collect();
            let warn = if notes.is_empty() {
                String::new()
            } else {
                format!(" | ! {}", notes.join("; "))
            };
            super::terminal::draw(&format!(
                "t {:7.1} s {:9} | cabin 1 {:8.2} m {:+6.2} m/s{to_target} | wheel {:6.0}/{:6.0} kN | torque cmd {:7.0} applied {:7.0} kN m | late p99 {:.0} us | stalls {}{warn}",
                s.t_s,
                mode,
                s.cabin_depth_m[0],
                -s.cabin_velocity_m_s[0],
                s.tension_drum_n[0] / 1e3,
                s.tension_drum_n[1] / 1e3,
                s.commanded_torque_nm / 1e3,
                s.drive_torque_nm / 1e3,
                lat.p99_us,
                s.stalls,
            ));
            // The window stays for the once-a-second figures of a pipe's line.
            if self.prev[0] == 0 || self.last.elapsed() >= self.every {
                window.reset();
            }
            return;
        }
        let g = Counters::get;
        let now = [
            g(&c.overruns),
            g(&c.catch_up_ticks),
            g(&c.stalls),
            g(&c.frames_rx),
            g(&c.rejected),
        ];
        let d: Vec<u64> = now.iter().zip(&self.prev).map(|(a, b)| a - b).collect();
        self.prev = now;
        let lat = Percentiles::of(&window.lateness);
        let gap = Percentiles::of(&window.command_gap);
        window.reset();
        let srv = server
            .map(|st| {
                let g =
                    |a: &std::sync::atomic::AtomicU64| a.load(std::sync::atomic::Ordering::Relaxed);
                format!(
                    " | clients {} refused {} dropped {}",
                    g(&st.clients_now),
                    g(&st.refused),
                    g(&st.to_plant_dropped) + g(&st.slow_clients_dropped)
                )
            })
            .unwrap_or_default();
        tracing::info!(
            "t={:7.2}s {:9} cabin1 {:8.3} m {:+6.2} m/s{to_target} | T1 wheel {:7.1} kN | torque cmd {:8.1} applied {:8.1} kNm | late p50/p99/max {:.0}/{:.0}/{:.0} us | cmd gap max {:.1} ms | overruns {} catch-up {} stalls {} | rx {} rej {}{}",
            s.t_s,
            mode,
            s.cabin_depth_m[0],
            -s.cabin_velocity_m_s[0],
            s.tension_drum_n[0] / 1e3,
            s.commanded_torque_nm / 1e3,
            s.drive_torque_nm / 1e3,
            lat.p50_us,
            lat.p99_us,
            lat.max_us,
            gap.max_us / 1e3,
            d[0],
            d[1],
            d[2],
            d[3],
            d[4],
            srv,
        );
    }
}

/// `--stats-log`: one JSON line of interval statistics per interval.
pub(crate) struct StatsLog {
    w: std::io::BufWriter<std::fs::File>,
    path: String,
    every_s: f64,
    last: Instant,
    started: Instant,
    prev: [u64; 8],
}

impl StatsLog {
    /// `--stats-log FILE` every `every_s` (None: no log asked for).
    pub(crate) fn open(
        file: Option<&std::path::Path>,
        every_s: f64,
    ) -> Result<Option<Self>, RunError> {
        let Some(p) = file else {
            return Ok(None);
        };
        let path = p.display().to_string();
        let err = |source| RunError::Stats {
            path: path.clone(),
            source,
        };
        let f = std::fs::File::create(p).map_err(err)?;
        let mut l = Self {
            w: std::io::BufWriter::new(f),
            path: path.clone(),
            every_s,
            last: Instant::now(),
            started: Instant::now(),
            prev: [0; 8],
        };
        l.line(
            serde_json::json!({"t_s": 0.0, "rss_kb": crate::rt::stats::rss_kb(), "start": true}),
        )?;
        Ok(Some(l))
    }
    fn line(&mut self, v: serde_json::Value) -> Result<(), RunError> {
        use std::io::Write;
        let r = writeln!(self.w, "{v}").and_then(|_| self.w.flush());
        r.map_err(|source| RunError::Stats {
            path: self.path.clone(),
            source,
        })
    }
    pub(crate) fn maybe_write(
        &mut self,
        sink: &mut crate::rt::stats::StatsSink,
        c: &Counters,
    ) -> Result<(), RunError> {
        if self.last.elapsed().as_secs_f64() < self.every_s {
            return Ok(());
        }
        self.last = Instant::now();
        let (lat, step) = sink.take_interval();
        let g = Counters::get;
        let now = [
            g(&c.ticks),
            g(&c.overruns),
            g(&c.frames_rx),
            g(&c.frames_tx),
            g(&c.tx_dropped),
            g(&c.record_dropped),
            g(&c.catch_up_ticks),
            g(&c.stalls),
        ];
        let d: Vec<u64> = now.iter().zip(&self.prev).map(|(a, b)| a - b).collect();
        self.prev = now;
        self.line(serde_json::json!({
            "t_s": self.started.elapsed().as_secs_f64(),
            "ticks": d[0], "overruns": d[1], "frames_rx": d[2], "frames_tx": d[3],
            "tx_dropped": d[4], "record_dropped": d[5], "catch_up_ticks": d[6], "stalls": d[7],
            "missed_cycles_total": g(&c.missed_cycles),
            "catch_up_ticks_total": g(&c.catch_up_ticks),
            "stalls_total": g(&c.stalls),
            "max_stall_ms": g(&c.max_stall_ns) as f64 / 1e6,
            "watchdog_trips_total": g(&c.watchdog_trips),
            "supervision_trips_total": g(&c.supervision_trips),
            "lateness_us": {"p50": lat.p50_us, "p99": lat.p99_us, "p999": lat.p999_us, "max": lat.max_us},
            "step_us": {"p50": step.p50_us, "p99": step.p99_us, "max": step.max_us},
            "rss_kb": crate::rt::stats::rss_kb(),
        }))
    }
}

/// Rate-limited warnings: at most one line per counter per second, summing what happened
/// between.
#[derive(Default)]
pub(crate) struct Warnings {
    last: Option<Instant>,
    prev: [u64; 8],
    prev_rej: [u64; Reject::ALL.len()],
}

impl Warnings {
    /// Log what grew (at most once a second per counter), or, with `into` (a terminal's
    /// status line), put it there instead.
    pub(crate) fn maybe_log(&mut self, c: &Counters, mut into: Option<&mut StatusLine>) {
        if self
            .last
            .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
        {
            return;
        }
        self.last = Some(Instant::now());
        let g = Counters::get;
        let now = [
            g(&c.overruns),
            g(&c.stalls),
            g(&c.tx_dropped),
            g(&c.bus_errors),
            g(&c.watchdog_trips),
            g(&c.record_dropped),
            g(&c.saturated_signals),
            g(&c.injections_refused),
        ];
        let names = [
            "overruns",
            "stalls",
            "tx_dropped",
            "bus_errors",
            "watchdog_trips",
            "record_dropped",
            "saturated_signals",
            "injections_refused",
        ];
        for i in 0..now.len() {
            if now[i] > self.prev[i] {
                if names[i] == "stalls" {
                    tracing::warn!(
                        new = now[i] - self.prev[i],
                        total = now[i],
                        max_stall_ms = g(&c.max_stall_ns) as f64 / 1e6,
                        "the loop stalled (host stall, SIGSTOP or debugger): timing invalid"
                    );
                } else if let Some(st) = into.as_deref_mut() {
                    st.notice(format!("{} +{}", names[i], now[i] - self.prev[i]));
                } else {
                    tracing::warn!(
                        counter = names[i],
                        new = now[i] - self.prev[i],
                        total = now[i],
                        "loop counter increased"
                    );
                }
            }
        }
        self.prev = now;
        for (i, r) in Reject::ALL.iter().enumerate() {
            let v = g(&c.rejected_by_kind[i]);
            if v > self.prev_rej[i] {
                if let Some(st) = into.as_deref_mut() {
                    st.notice(format!("rejected {} +{}", r.name(), v - self.prev_rej[i]));
                } else {
                    tracing::warn!(
                        kind = r.name(),
                        new = v - self.prev_rej[i],
                        total = v,
                        "command frames rejected (not applied)"
                    );
                }
                self.prev_rej[i] = v;
            }
        }
    }
}

/// The supervision function that tripped last in a live view: (function, time, value).
pub(crate) fn latest_trip(
    v: &crate::rt::snapshot::LiveView,
) -> Option<(crate::plant::hoist::supervision::Function, f64, f64)> {
    use crate::plant::hoist::supervision::FUNCTIONS;
    FUNCTIONS
        .iter()
        .enumerate()
        .filter(|(i, _)| v.trip_t_s[*i].is_finite())
        .max_by(|a, b| v.trip_t_s[a.0].total_cmp(&v.trip_t_s[b.0]))
        .map(|(i, f)| (*f, v.trip_t_s[i], v.trip_value[i]))
}
