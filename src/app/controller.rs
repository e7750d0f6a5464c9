//! `hoistsim controller`: the reference drive controller as its own process, like a real PLC,
//! over any bus (a socketcand client, or SocketCAN).

use crate::can::any::{AnyBus, BusSpec};
use crate::can::dbc::PlantStatus;
use crate::can::Bus;
use crate::config::Config;
use crate::controller::RefController;
use crate::rt::hil::RecvTimeout;
use crate::rt::sched::{now_ns, period_ns, wait_until};
use std::time::Duration;
use thiserror::Error;

/// Controller failure.
#[derive(Debug, Error)]
pub enum ControllerError {
    /// Could not reach the bus.
    #[error("controller bus: {0}")]
    Bus(String),
    /// The plant stopped answering in lockstep.
    #[error("plant silent for {0:?} waiting for tick {1}")]
    PlantSilent(Duration, u64),
}

/// Summary of a controller run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ControllerReport {
    /// Commands sent.
    pub commands: u64,
    /// Trip finished (brake applied, drive disabled).
    pub done: bool,
    /// Last cabin 1 depth seen, m.
    pub cabin1_depth_m: f64,
    /// Commands saturated at the drive torque limit.
    pub saturated_commands: u64,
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
        BusSpec::Null => Err(ControllerError::Bus(
            "the controller needs a real bus".into(),
        )),
    }
}

/// Run the controller until its trip is done (plus `linger_ticks`), or until it is told to
/// die after `die_after` commands (fault-injection for tests: it just stops sending).
pub fn run(
    cfg: &Config,
    spec: &BusSpec,
    lockstep: bool,
    rate_hz: f64,
    linger_ticks: u64,
    die_after: Option<u64>,
    shuttle: bool,
) -> Result<ControllerReport, ControllerError> {
    let mut bus = connect(spec)?;
    let mut ctrl = RefController::new(cfg);
    let mut sent = 0u64;
    let mut after_done = 0u64;
    let period = period_ns(rate_hz);
    let mut next = now_ns() + period;
    let silence = Duration::from_secs(10);
    if lockstep {
        // Wait for the plant's presence beacon (its status frame) before the first command.
        let t0 = std::time::Instant::now();
        loop {
            match bus.recv_timeout(Duration::from_millis(200)) {
                Ok(Some(fr)) if fr.id == PlantStatus::ID => break,
                Ok(_) if t0.elapsed() < Duration::from_secs(30) => {}
                Ok(_) => return Err(ControllerError::PlantSilent(t0.elapsed(), 0)),
                Err(e) => return Err(ControllerError::Bus(e.to_string())),
            }
        }
    }
    loop {
        if die_after.is_some_and(|d| sent >= d) {
            tracing::warn!(
                commands = sent,
                "controller dying on purpose (--die-after-commands)"
            );
            std::process::exit(3);
        }
        if ctrl.done() {
            after_done += 1;
            if shuttle && after_done > linger_ticks {
                ctrl.next_trip();
                after_done = 0;
                tracing::info!(trips = ctrl.trips_done, "shuttle: next trip");
            } else if after_done > linger_ticks {
                break;
            }
        }
        let f = ctrl.command(sent * period / 1000);
        if bus.send(&f).is_err() {
            return Err(ControllerError::Bus("send failed: plant gone".into()));
        }
        sent += 1;
        if lockstep {
            // Wait for this tick's status frame (the plant publishes it last).
            let want = (sent & 0xFFFF) as u16;
            loop {
                match bus.recv_timeout(silence) {
                    Ok(Some(fr)) => {
                        ctrl.on_frame(&fr);
                        if fr.id == PlantStatus::ID && ctrl.meas.tick == want {
                            break;
                        }
                    }
                    Ok(None) => return Err(ControllerError::PlantSilent(silence, sent)),
                    Err(e) => return Err(ControllerError::Bus(e.to_string())),
                }
            }
        } else {
            wait_until(next, 100_000);
            next += period;
            while let Ok(Some(fr)) = bus.recv() {
                ctrl.on_frame(&fr);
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
    Ok(ControllerReport {
        commands: sent,
        done: ctrl.done(),
        cabin1_depth_m: ctrl.meas.cabin1_depth_m,
        saturated_commands: ctrl.saturated_commands,
    })
}
