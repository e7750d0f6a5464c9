//! `hoistsim controller`: the reference drive controller as its own process, like a real PLC,
//! over any bus (a socketcand client, or SocketCAN). It ends with a verdict on its own trip.
//!
//! Real time: one command per period at absolute deadlines on its own monotonic clock; after
//! a stall of its own it skips the missed periods (counted) instead of sending a burst of
//! commands computed from the same stale measurements.

use super::error::ControllerError;
use super::verdict::Verdict;
use crate::can::any::{AnyBus, BusSpec};
use crate::can::dbc::PlantStatus;
use crate::can::Bus;
use crate::config::Config;
use crate::controller::RefController;
use crate::rt::clock::{Clock, MonotonicClock};
use crate::rt::sched::{period_ns, setup_current_thread, RtOptions};
use std::time::Duration;

/// `hoistsim controller CONFIG`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Config file (the same shaft and trip the plant uses; `-` reads it from stdin).
    pub(crate) config: std::path::PathBuf,
    /// socketcand:HOST:PORT (connect), socketcand-fd:N (an inherited connection) or
    /// socketcan:IFACE.
    #[arg(long, default_value = "socketcand:127.0.0.1:29536")]
    pub(crate) bus: BusSpec,
    /// Lockstep: send one command, wait for the plant's status frame of that tick.
    #[arg(long)]
    pub(crate) lockstep: bool,
    /// Command rate in real-time mode, Hz (default: from the config).
    #[arg(long)]
    pub(crate) rate_hz: Option<f64>,
    /// Keep commanding (brake applied, drive disabled) this many ticks after the trip.
    #[arg(long, default_value_t = 200)]
    pub(crate) linger_ticks: u64,
    /// Fault injection: stop dead after this many commands (exit code 3).
    #[arg(long)]
    pub(crate) die_after_commands: Option<u64>,
    /// Shuttle: after each trip (and --linger-ticks) drive back, forever (soak runs).
    #[arg(long)]
    pub(crate) shuttle: bool,
    /// SCHED_FIFO priority for the controller (with mlockall; warns and continues if
    /// refused).
    #[arg(long)]
    pub(crate) fifo: Option<i32>,
    /// Pin the controller to this CPU.
    #[arg(long)]
    pub(crate) cpu: Option<usize>,
    /// The plant's codec: dbc, or canopen (this controller is then the CANopen master: NMT,
    /// SDO configuration, RPDO1 and SYNC each period; docs/canopen.md). Default: the
    /// config's hil.profile.
    #[arg(long, value_enum)]
    pub(crate) profile: Option<crate::config::Profile>,
}

/// Run the reference controller over a bus; its verdict on stderr, its report as the last
/// stdout line (JSON, for `demo`).
pub fn exec(a: Args) -> super::Result<super::Ended> {
    let mut cfg = super::load(&a.config, None)?;
    if let Some(p) = a.profile {
        cfg.hil.profile = p;
    }
    let rate = a.rate_hz.unwrap_or(1.0 / cfg.sim.dt_s);
    if !(rate.is_finite() && (1.0..=100_000.0).contains(&rate)) {
        return Err(super::Error::Usage(format!(
            "--rate-hz {rate:e}: must be in [1, 100000] Hz"
        )));
    }
    let r = run(
        &cfg,
        &ControllerOptions {
            bus: a.bus,
            lockstep: a.lockstep,
            rate_hz: rate,
            linger_ticks: a.linger_ticks,
            die_after: a.die_after_commands,
            shuttle: a.shuttle,
            rt: RtOptions {
                fifo_priority: a.fifo,
                mlockall: a.fifo.is_some(),
                cpu: a.cpu,
            },
        },
    )?;
    let v = r.verdict();
    // Not eprint!: it panics when stderr is closed.
    let _ = std::io::Write::write_all(&mut std::io::stderr(), v.text().as_bytes());
    // The last stdout line is the machine-readable report (the demo reads it).
    println!("{}", serde_json::to_string(&r).unwrap_or_default());
    Ok(if v.passed() {
        super::Ended::Pass
    } else {
        super::Ended::Failed
    })
}

/// Options.
#[derive(Debug, Clone)]
pub(crate) struct ControllerOptions {
    /// Bus.
    pub(crate) bus: BusSpec,
    /// Lockstep.
    pub(crate) lockstep: bool,
    /// Command rate in real time, Hz.
    pub(crate) rate_hz: f64,
    /// Keep commanding (brake applied, drive disabled) this many periods after the trip.
    pub(crate) linger_ticks: u64,
    /// Stop dead after this many commands (fault injection for tests).
    pub(crate) die_after: Option<u64>,
    /// Shuttle trips forever (soak).
    pub(crate) shuttle: bool,
    /// Scheduling of the controller's thread.
    pub(crate) rt: RtOptions,
}

/// Summary of a controller run.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct ControllerReport {
    /// Commands sent.
    pub(crate) commands: u64,
    /// Trip finished as planned (brake applied, drive disabled).
    pub(crate) done: bool,
    /// The plant's frames stopped for longer than the controller's limit: trip abandoned.
    pub(crate) feedback_lost: bool,
    /// Last cabin 1 depth seen, m.
    pub(crate) cabin1_depth_m: f64,
    /// The target including the static stretch there, m.
    pub(crate) target_depth1_m: f64,
    /// Commands saturated at the drive torque limit.
    pub(crate) saturated_commands: u64,
    /// Commands held to the torque slew limit.
    pub(crate) slew_limited_commands: u64,
    /// Commands computed without fresh measurements.
    pub(crate) stale_commands: u64,
    /// CANopen: target torques beyond the 16-bit per-mille object 0x6071, sent at its limit.
    #[serde(default)]
    pub(crate) canopen_torque_clamped: u64,
    /// Periods skipped after a stall of the controller itself.
    pub(crate) skipped_periods: u64,
    /// The longest gap between two of its own commands, ms (real time).
    pub(crate) max_command_gap_ms: f64,
    /// Status frames that reported the plant in `SafeState` or `Fault`.
    pub(crate) plant_safe_frames: u64,
    /// The plant went to its safe state during the trip at this controller time, s: the
    /// controller disabled the drive and applied the brake.
    #[serde(default)]
    pub(crate) plant_safe_at_s: Option<f64>,
    /// Scheduling achieved.
    pub(crate) rt_setup: crate::rt::sched::RtSetup,
}

/// Largest stop error at the target before a trip counts as missed, m.
pub(crate) const TARGET_TOLERANCE_M: f64 = 0.05;

impl ControllerReport {
    /// The controller's verdict on its trip.
    pub(crate) fn verdict(&self) -> Verdict {
        let mut v = Verdict::default();
        if self.feedback_lost {
            v.fail("the plant's frames stopped: trip abandoned (brake applied, drive disabled)");
        } else if let Some(t) = self.plant_safe_at_s {
            v.fail(format!(
                "the plant went to its safe state at t = {t:.3} s: the controller took the torque to zero, disabled the drive and applied the brake; trip abandoned"
            ));
        } else if !self.done {
            v.fail("the trip did not finish");
        }
        let err = self.cabin1_depth_m - self.target_depth1_m;
        if self.done && err.abs() > TARGET_TOLERANCE_M {
            v.fail(format!(
                "target missed by {} (tolerance {:.0} mm)",
                super::verdict::distance(err),
                TARGET_TOLERANCE_M * 1e3
            ));
        }
        if self.plant_safe_frames > 0 {
            v.fail(format!(
                "the plant reported SafeState or Fault in {} status frame(s)",
                self.plant_safe_frames
            ));
        }
        if self.saturated_commands > 0 {
            v.note(format!(
                "{} command(s) saturated at the drive limit",
                self.saturated_commands
            ));
        }
        if self.canopen_torque_clamped > 0 {
            v.note(format!(
                "{} CANopen target torque(s) beyond 0x6071's range, sent at its limit",
                self.canopen_torque_clamped
            ));
        }
        if self.stale_commands > 0 {
            v.note(format!(
                "{} command(s) without fresh measurements (feedback held)",
                self.stale_commands
            ));
        }
        if self.skipped_periods > 0 {
            v.note(format!(
                "{} period(s) skipped after stalls of the controller (longest gap {:.1} ms)",
                self.skipped_periods, self.max_command_gap_ms
            ));
        }
        v
    }
}

fn connect(spec: &BusSpec) -> Result<AnyBus, ControllerError> {
    match spec {
        BusSpec::Socketcand(a) => {
            // The plant may still be starting: retry for up to 10 s.
            let t0 = std::time::Instant::now();
            loop {
                match crate::can::socketcand::client::SocketcandClient::connect(a, "hoist0") {
                    Ok(c) => break Ok(AnyBus::Client(c)),
                    Err(e) if t0.elapsed() > Duration::from_secs(10) => {
                        break Err(ControllerError::Bus(e.to_string()))
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(100)),
                }
            }
        }
        #[cfg(all(target_os = "linux", feature = "socketcan"))]
        BusSpec::SocketCan(i) => crate::can::socketcan_bus::open(i)
            .map(AnyBus::SocketCan)
            .map_err(|e| ControllerError::Bus(e.to_string())),
        #[cfg(not(all(target_os = "linux", feature = "socketcan")))]
        BusSpec::SocketCan(_) => Err(ControllerError::Bus("SocketCAN not compiled in".into())),
        BusSpec::SocketcandFd(fd) => {
            let sock = inherited_stream(*fd).map_err(ControllerError::Bus)?;
            crate::can::socketcand::client::SocketcandClient::over(
                sock,
                &format!("socketcand-fd:{fd}"),
                "hoist0",
            )
            .map(AnyBus::Client)
            .map_err(|e| ControllerError::Bus(e.to_string()))
        }
        BusSpec::Null => Err(ControllerError::Bus(
            "the controller needs a real bus".into(),
        )),
    }
}

/// The connected TCP stream this process inherited as `fd` (checked to be an open stream
/// socket before it is taken over).
fn inherited_stream(fd: i32) -> Result<std::net::TcpStream, String> {
    use std::os::fd::FromRawFd;
    let mut ty: libc::c_int = 0;
    let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: getsockopt on an arbitrary descriptor only reads it; a descriptor that is not
    // an open socket fails with EBADF or ENOTSOCK and is left alone.
    let r = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_TYPE,
            &mut ty as *mut libc::c_int as *mut libc::c_void,
            &mut len,
        )
    };
    if r != 0 || ty != libc::SOCK_STREAM {
        return Err(format!(
            "socketcand-fd:{fd}: not an open stream socket ({})",
            std::io::Error::last_os_error()
        ));
    }
    // SAFETY: fd is an open stream socket handed to this process, which owns it from now on.
    Ok(unsafe { std::net::TcpStream::from_raw_fd(fd) })
}

/// Run the controller until its trip is done (plus `linger_ticks`), or until it is told to
/// die after `die_after` commands (fault injection for tests: it just stops sending).
pub(crate) fn run(
    cfg: &Config,
    o: &ControllerOptions,
) -> Result<ControllerReport, ControllerError> {
    let setup = setup_current_thread(&o.rt);
    for w in &setup.warnings {
        tracing::warn!("controller: {w}");
    }
    let mut bus = connect(&o.bus)?;
    let mut ctrl = RefController::new(cfg);
    let mut master = (cfg.hil.profile == crate::config::Profile::Canopen)
        .then(|| crate::controller::canopen_master::CanOpenMaster::new(cfg));
    if let Some(m) = master.as_mut() {
        m.boot(&mut bus)
            .map_err(|e| ControllerError::Bus(e.to_string()))?;
    }
    let mut out = [crate::can::Frame::default(); 3];
    let p = crate::model::params(cfg);
    let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
    let mut sent = 0u64;
    let mut after_done = 0u64;
    let mut safe_frames = 0u64;
    let period = period_ns(o.rate_hz);
    let dt_s = period as f64 / 1e9;
    let clock = MonotonicClock;
    let t0 = clock.now_ns();
    let mut next = t0 + period;
    let mut skipped = 0u64;
    let mut max_gap_ns = 0u64;
    let mut last_send: Option<u64> = None;
    let silence = Duration::from_secs(10);
    // A frame into the controller; true at the end of a plant tick (the DBC's status frame,
    // the CANopen drive's TPDO2).
    let mut on_frame = |ctrl: &mut RefController,
                        master: &mut Option<crate::controller::canopen_master::CanOpenMaster>,
                        fr: &crate::can::Frame| {
        let end = match master.as_mut() {
            Some(m) => m.on_frame(fr, ctrl),
            None => {
                ctrl.on_frame(fr);
                fr.id == PlantStatus::ID
            }
        };
        if end
            && matches!(
                ctrl.meas.mode,
                PlantStatus::PLANT_MODE_SAFE_STATE | PlantStatus::PLANT_MODE_FAULT
            )
        {
            safe_frames += 1;
        }
        end
    };
    if o.lockstep && master.is_none() {
        // Wait for the plant's presence beacon (its status frame) before the first command.
        let t0 = std::time::Instant::now();
        loop {
            match bus.recv_timeout(Duration::from_millis(200)) {
                Ok(Some(fr)) if fr.id == PlantStatus::ID => break,
                Ok(_) if t0.elapsed() < Duration::from_secs(30) => {}
                Ok(_) => return Err(ControllerError::PlantSilent(t0.elapsed().as_secs_f64(), 0)),
                Err(e) => return Err(ControllerError::Bus(e.to_string())),
            }
        }
    }
    loop {
        if o.die_after.is_some_and(|d| sent >= d) {
            tracing::warn!(
                commands = sent,
                "controller dying on purpose (--die-after-commands)"
            );
            return Err(ControllerError::DiedOnPurpose(sent));
        }
        if ctrl.finished() {
            after_done += 1;
            if o.shuttle && after_done > o.linger_ticks && ctrl.succeeded() {
                ctrl.next_trip();
                after_done = 0;
                tracing::info!(trips = ctrl.trips_done, "shuttle: next trip");
            } else if after_done > o.linger_ticks {
                break;
            }
        }
        // Lockstep: the controller's clock is the tick count; real time: its own clock.
        let t_s = if o.lockstep {
            sent as f64 * dt_s
        } else {
            (clock.now_ns() - t0) as f64 / 1e9
        };
        let n = match master.as_mut() {
            Some(m) => {
                let c = ctrl.command_values(t_s);
                m.frames(&c, (t_s * 1e6).round() as u64, &mut out)
            }
            None => {
                out[0] = ctrl.command(t_s);
                1
            }
        };
        for f in &out[..n] {
            if bus.send(f).is_err() {
                return Err(ControllerError::Bus("send failed: plant gone".into()));
            }
        }
        sent += 1;
        if o.lockstep {
            // Wait for this tick's last frame (the plant publishes it last).
            let want = (sent & 0xFFFF) as u16;
            loop {
                match bus.recv_timeout(silence) {
                    Ok(Some(fr)) => {
                        if on_frame(&mut ctrl, &mut master, &fr) && ctrl.meas.tick == want {
                            break;
                        }
                    }
                    Ok(None) => {
                        return Err(ControllerError::PlantSilent(silence.as_secs_f64(), sent))
                    }
                    Err(e) => return Err(ControllerError::Bus(e.to_string())),
                }
            }
        } else {
            let now = clock.now_ns();
            if let Some(l) = last_send {
                max_gap_ns = max_gap_ns.max(now - l);
            }
            last_send = Some(now);
            clock.wait_until(next, 100_000);
            let now = clock.now_ns();
            next += period;
            if now > next {
                // Stalled: skip the missed periods, compute the next command fresh.
                let missed = (now - next) / period + 1;
                skipped += missed;
                next += missed * period;
            }
            while let Ok(Some(fr)) = bus.recv() {
                on_frame(&mut ctrl, &mut master, &fr);
            }
        }
    }
    if ctrl.saturated_commands > 0 {
        tracing::warn!(
            count = ctrl.saturated_commands,
            limit_nm = ctrl.torque_limit_nm,
            "controller torque saturated at the drive limit"
        );
    }
    let clamped = master.as_ref().map_or(0, |m| m.torque_clamped);
    if clamped > 0 {
        tracing::warn!(
            count = clamped,
            "CANopen target torque beyond 0x6071's 16-bit per-mille range: sent at its limit"
        );
    }
    Ok(ControllerReport {
        commands: sent,
        canopen_torque_clamped: clamped,
        done: ctrl.succeeded(),
        feedback_lost: ctrl.feedback_lost,
        cabin1_depth_m: ctrl.meas.cabin1_depth_m,
        target_depth1_m: target,
        saturated_commands: ctrl.saturated_commands,
        slew_limited_commands: ctrl.slew_limited_commands,
        stale_commands: ctrl.stale_commands,
        skipped_periods: skipped,
        max_command_gap_ms: max_gap_ns as f64 / 1e6,
        plant_safe_frames: safe_frames,
        plant_safe_at_s: ctrl.plant_safe_at_s,
        rt_setup: setup,
    })
}
