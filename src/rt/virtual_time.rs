//! The in-process virtual-time driver: the plant and an [`InProcessController`] in one
//! process over an in-memory bus, one command per tick, as fast as the machine goes. Shared
//! by `run --fast` and the scenario runner, so both take the same path.

use super::clock::Clock;
use super::hooks::{InProcessController, TickHooks};
use super::tick::{HilLoop, TickTime};
use crate::can::memory::MemoryBus;
use crate::can::Bus;

/// One virtual-time tick: the controller takes the plant's frames, sends its command for this
/// tick (unless an injected `controller-silence` mutes it), then the plant ticks.
pub(crate) fn tick_virtual<B: Bus, H: TickHooks, C: InProcessController + ?Sized, K: Clock>(
    lp: &mut HilLoop<B, H>,
    ctrl_bus: &mut MemoryBus,
    ctrl: &mut C,
    clock: &K,
    force_publish: bool,
) {
    while let Ok(Some(f)) = ctrl_bus.recv() {
        ctrl.on_frame(&f);
    }
    let cmd = ctrl.command(lp.t_s());
    if !lp.controller_silenced() {
        let _ = ctrl_bus.send(&cmd);
    }
    let period_ns = (lp.model().dt_s * 1e9).round() as u64;
    lp.tick(&TickTime::virtual_time(period_ns, force_publish), clock);
}

/// Run until `after_done_ticks` ticks after the controller finished its trip, or
/// `max_ticks`.
pub fn run_virtual<H: TickHooks, C: InProcessController, K: Clock>(
    lp: &mut HilLoop<MemoryBus, H>,
    ctrl_bus: &mut MemoryBus,
    ctrl: &mut C,
    clock: &K,
    after_done_ticks: u64,
    max_ticks: u64,
) {
    let mut done_at = None;
    while lp.ticks() < max_ticks {
        if ctrl.done() {
            let d = *done_at.get_or_insert(lp.ticks());
            if lp.ticks() >= d + after_done_ticks {
                break;
            }
        }
        tick_virtual(lp, ctrl_bus, ctrl, clock, true);
    }
    lp.publish_stats();
}
