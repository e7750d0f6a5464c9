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
    lp.set_injections(inject::listen(&sock, &cfg).unwrap());
    let line = hoistsim::app::inject_line(
        "encoder-drift",
        &["counts_per_s=500".into(), "duration_s=0.01".into()],
    )
    .unwrap();
    assert_eq!(
        line,
        "kind = \"encoder-drift\", counts_per_s = 500, duration_s = 0.01"
    );
    // The answer comes after the listener queued it, so the next tick sees it.
    assert_eq!(inject::send(&sock, &line).unwrap(), "ok encoder-drift");
    common::vtick(&mut lp);
    assert_eq!(lp.hoist_state().sens.encoder_drift_counts_s, 500.0);
    assert_eq!(lp.hoist_state().faults_active, 1);
    for _ in 0..10 {
        common::vtick(&mut lp);
    }
    assert_eq!(
        lp.hoist_state().sens.encoder_drift_counts_s,
        0.0,
        "undone after 10 ticks"
    );
    assert_eq!(lp.hoist_state().faults_active, 0);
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
        assert!(a.starts_with("error") && a.contains(why), "{bad} -> {a}");
    }
    common::vtick(&mut lp);
    assert_eq!(lp.hoist_state().faults_active, 0);
    // A second plant cannot take over a live socket.
    assert!(inject::listen(&sock, &cfg).is_err());
}
