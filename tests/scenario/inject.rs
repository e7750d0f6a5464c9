//! Live fault injection over the plant's unix socket: a request is validated by the
//! listener, answered, and applied at the loop's next tick; a bad request is refused with
//! the reason and changes nothing.

use crate::common;

use common::{config, memory_loop};
use hoistsim::scenario::live as inject;
use hoistsim::scenario::socket;

#[test]
fn an_injection_reaches_the_loop_at_its_next_tick_and_is_undone_after_its_duration() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("plant.sock");
    let cfg = config("rehearsal-shaft.toml");
    let (mut lp, _ctrl, _) = memory_loop(&cfg);
    let (injector, live) = inject::channel(&cfg);
    let _served = socket::listen(&sock, injector, socket::PlantId::this("test shaft")).unwrap();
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
    let sender = std::thread::spawn(move || socket::send(&sock2, &line).unwrap());
    let mut n = 0;
    while lp.hoist_state().sens.encoder_drift_counts_s != 500.0 {
        common::vtick(&mut lp);
        n += 1;
        assert!(n < 10_000_000, "never applied");
    }
    let r = sender.join().unwrap();
    assert!(r.ok, "{r:?}");
    assert_eq!(r.message, "encoder-drift applied");
    assert_eq!(
        r.plant.pid,
        std::process::id(),
        "the answer names the plant"
    );
    assert_eq!(r.plant.config, "test shaft");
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
        let a = socket::send(&sock, bad).unwrap();
        common::vtick(&mut lp);
        assert!(!a.ok && a.message.contains(why), "{bad} -> {a:?}");
    }
    common::vtick(&mut lp);
    assert_eq!(lp.hoist_state().faults_active, 0);
    // A second plant cannot take over a live socket.
    assert!(socket::listen(&sock, inject::channel(&cfg).0, socket::PlantId::this("x")).is_err());
}

/// Tick `lp` until `done` holds for the reply of `line` sent from another thread.
fn request(lp: &mut common::MemoryLoop, sock: &std::path::Path, line: &str) -> socket::Reply {
    let (sock, line) = (sock.to_path_buf(), line.to_string());
    let sender = std::thread::spawn(move || socket::send(&sock, &line).unwrap());
    while !sender.is_finished() {
        common::vtick(lp);
    }
    sender.join().unwrap()
}

#[test]
fn an_undo_needs_no_parameters_and_removes_exactly_what_was_added() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("plant.sock");
    let cfg = config("rehearsal-shaft.toml");
    let (mut lp, _ctrl, _) = memory_loop(&cfg);
    let (injector, live) = inject::channel(&cfg);
    let _served = socket::listen(&sock, injector, socket::PlantId::this("t")).unwrap();
    lp.set_injections(live.rx, live.acks);
    let m0 = lp.hoist_state().live.cabin_mass_kg;
    let a = request(
        &mut lp,
        &sock,
        "kind = \"payload\", cabin = 1, mass_kg = 5000",
    );
    assert!(a.ok, "{a:?}");
    let b = request(
        &mut lp,
        &sock,
        "kind = \"payload\", cabin = 2, mass_kg = 700",
    );
    assert!(b.ok, "{b:?}");
    common::vtick(&mut lp);
    assert_eq!(lp.hoist_state().live.cabin_mass_kg[0], m0[0] + 5000.0);
    let u = request(&mut lp, &sock, "undo = \"payload\"");
    assert!(u.ok && u.message == "payload undone", "{u:?}");
    common::vtick(&mut lp);
    assert_eq!(
        lp.hoist_state().live.cabin_mass_kg,
        m0,
        "each undone with its own mass"
    );
    let again = request(&mut lp, &sock, "undo = \"payload\"");
    assert!(
        !again.ok && again.message.contains("no operator injection"),
        "{again:?}"
    );
    let events: Vec<String> = lp.log().iter().map(|e| e.kind.detail()).collect();
    assert!(
        events
            .iter()
            .any(|d| d == "undo payload (2 ended) from the inject socket"),
        "{events:?}"
    );
}

#[test]
fn every_request_gets_exactly_one_json_line_whatever_it_is() {
    use std::io::{BufRead, BufReader, Write};
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("plant.sock");
    let cfg = config("rehearsal-shaft.toml");
    let (injector, _live) = inject::channel(&cfg);
    let _served = socket::listen(&sock, injector, socket::PlantId::this("t")).unwrap();
    let mut s = std::os::unix::net::UnixStream::connect(&sock).unwrap();
    // A TOML error that spans several lines, bytes that are not UTF-8, a line far too long,
    // a bad claim, and the plant's identity.
    let long = "x".repeat(10_000);
    s.write_all(b"kind = \n\xff\xfe bad\n").unwrap();
    s.write_all(long.as_bytes()).unwrap();
    s.write_all(b"\nclaim = 0\ninfo = true\n").unwrap();
    let mut r = BufReader::new(s);
    let mut answers = Vec::new();
    for _ in 0..5 {
        let mut line = String::new();
        r.read_line(&mut line).unwrap();
        let v: socket::Reply =
            serde_json::from_str(line.trim_end()).unwrap_or_else(|e| panic!("{e}: {line:?}"));
        answers.push(v);
    }
    assert!(!answers[0].ok, "{:?}", answers[0]);
    assert!(answers[1].message.contains("not UTF-8"), "{:?}", answers[1]);
    assert!(
        answers[2].message.contains("longer than"),
        "{:?}",
        answers[2]
    );
    assert!(
        answers[3].message.contains("client number"),
        "{:?}",
        answers[3]
    );
    assert!(
        answers[4].ok && answers[4].request == "info",
        "{:?}",
        answers[4]
    );
    assert_eq!(answers[4].plant.pid, std::process::id());
}
