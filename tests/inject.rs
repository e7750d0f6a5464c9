//! Live fault injection over the plant's unix socket: a request is validated by the
//! listener, answered, and applied at the loop's next tick; a bad request is refused with
//! the reason and changes nothing.

mod common;

use common::{config, memory_loop};
use hoistsim::scenario::live as inject;

#[test]
fn an_injection_reaches_the_loop_at_its_next_tick_and_is_undone_after_its_duration() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("plant.sock");
    let cfg = config("rehearsal-shaft.toml");
    let (mut lp, _ctrl, _) = memory_loop(&cfg);
    let (injector, live) = inject::channel(&cfg);
    inject::listen(&sock, injector).unwrap();
    lp.set_injections(live.rx, live.acks);
    let line = hoistsim::app::inject_line(
        "encoder-drift",
        &["counts_per_s=500".into(), "duration_s=0.01".into()],
    )
    .unwrap();
    assert_eq!(
        line,
        "kind = \"encoder-drift\", counts_per_s = 500, duration_s = 0.01"
    );
    // The answer comes once the loop has applied it: tick until it has, then the sender
    // gets its `ok`.
    let sock2 = sock.clone();
    let sender = std::thread::spawn(move || inject::send(&sock2, &line).unwrap());
    let mut n = 0;
    while lp.hoist_state().sens.encoder_drift_counts_s != 500.0 {
        common::vtick(&mut lp);
        n += 1;
        assert!(n < 10_000_000, "never applied");
    }
    assert_eq!(sender.join().unwrap(), "ok encoder-drift");
    assert_eq!(lp.hoist_state().faults_active, 1);
    for _ in 0..10 {
        common::vtick(&mut lp);
    }
    // Refusals name the problem and change nothing.
    for (bad, why) in [
        ("kind = \"levitate\"", "unknown kind"),
        ("kind = \"payload\", mass_kg = 1000", "needs `cabin`"),
        ("kind = \"bus-off\", at_s = 3", "fires now"),
        ("this is not toml", "does not parse"),
        (
            "kind = \"payload\", cabin = 2, mass_kg = -40000",
            "would leave cabin 2 with",
        ),
    ] {
        let a = inject::send(&sock, bad).unwrap();
        common::vtick(&mut lp);
        assert!(a.starts_with("error") && a.contains(why), "{bad} -> {a}");
    }
    common::vtick(&mut lp);
    assert_eq!(lp.hoist_state().faults_active, 0);
    // A second plant cannot take over a live socket.
    assert!(inject::listen(&sock, inject::channel(&cfg).0).is_err());
}
