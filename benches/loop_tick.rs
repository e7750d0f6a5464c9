//! Cost of one whole loop tick (read, latch, step, supervise, encode, write) in virtual time
//! on an in-memory bus, per profile: the DBC (one DriveCommand in, seven plant frames out)
//! against CANopen (RPDO1 and SYNC in, the five nodes' eight TPDOs out), every tick. The
//! plant is the rehearsal shaft (Galerkin) holding still, so the difference is the codec's.

use criterion::{criterion_group, criterion_main, Criterion};
use hoistsim::can::memory::MemoryBus;
use hoistsim::can::{Bus, Frame};
use hoistsim::config::{Config, Profile};
use hoistsim::rt::hooks::NoHooks;
use hoistsim::rt::HilLoop;
use std::path::PathBuf;

fn shaft(profile: Profile) -> Config {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/rehearsal-shaft.toml");
    let mut c = Config::load(&p).expect("config");
    c.hil.profile = profile;
    c
}

fn lp(cfg: &Config) -> (HilLoop<MemoryBus, NoHooks>, MemoryBus) {
    let (plant, ctrl) = MemoryBus::pair(256);
    let counters = std::sync::Arc::new(hoistsim::rt::stats::Counters::default());
    let (pipe, _sink) = hoistsim::rt::stats::stats_channel();
    let settings = hoistsim::model::settings::LoopSettings::of(
        cfg,
        hoistsim::model::settings::Transport::InProcess,
        true,
    );
    let l = HilLoop::new(
        hoistsim::model::build(cfg),
        settings,
        plant,
        NoHooks,
        counters,
        pipe,
        None,
    );
    (l, ctrl)
}

fn tick(l: &mut HilLoop<MemoryBus, NoHooks>, ctrl: &mut MemoryBus) {
    let period = (l.model().dt_s * 1e9).round() as u64;
    l.tick(
        &hoistsim::rt::TickTime::virtual_time(period, true),
        &hoistsim::rt::clock::MonotonicClock,
    );
    while let Ok(Some(_)) = ctrl.recv() {}
}

fn loop_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("loop_tick_every_frame");
    {
        let (mut l, mut ctrl) = lp(&shaft(Profile::Dbc));
        let mut alive = 0u8;
        g.bench_function("dbc", |b| {
            b.iter(|| {
                let mut bytes = hoistsim::can::dbc::DriveCommand {
                    torque_command: 0,
                    drive_enable: false,
                    brake_release: false,
                    alive_counter: alive & 0x0F,
                    ..Default::default()
                }
                .encode()
                .expect("in range");
                hoistsim::can::command::seal_command(&mut bytes);
                alive = alive.wrapping_add(1);
                ctrl.send(&Frame::new(0x200, false, &bytes, 0))
                    .expect("queue");
                tick(&mut l, &mut ctrl);
            })
        });
    }
    {
        let (mut l, mut ctrl) = lp(&shaft(Profile::Canopen));
        ctrl.send(&Frame::new(0, false, &[0x01, 0], 0))
            .expect("queue");
        tick(&mut l, &mut ctrl);
        g.bench_function("canopen", |b| {
            b.iter(|| {
                ctrl.send(&Frame::new(0x201, false, &[0x06, 0, 0, 0], 0))
                    .expect("queue");
                ctrl.send(&Frame::new(0x80, false, &[], 0)).expect("queue");
                tick(&mut l, &mut ctrl);
            })
        });
    }
    g.finish();
}

criterion_group!(benches, loop_tick);
criterion_main!(benches);
