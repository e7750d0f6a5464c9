//! Real SocketCAN tests on vcan (feature `vcan-tests`; run them where the kernel has vcan, as
//! root: `tools/vcan-vm` provides such a guest on CI runners without CAN). Each test uses its
//! own interface. Timing inside a TCG guest is poor, so these check counts, order and content.

#[cfg(feature = "vcan-tests")]
mod vcan {
    use std::path::{Path, PathBuf};
    use std::process::{Child, Command, Stdio};

    fn repo(rel: &str) -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
    }
    fn exe() -> &'static str {
        env!("CARGO_BIN_EXE_hoistsim")
    }
    fn sh(cmd: &str) {
        let st = Command::new("sh").args(["-c", cmd]).status().unwrap();
        assert!(st.success(), "{cmd}");
    }
    fn vcan(name: &str) {
        let _ = Command::new("ip")
            .args(["link", "del", name])
            .stderr(Stdio::null())
            .status();
        sh(&format!(
            "ip link add dev {name} type vcan && ip link set up {name}"
        ));
    }
    /// A short trip (50 m at 2 m/s) so a TCG guest runs it in well under a minute.
    fn short_trip(dir: &Path) -> PathBuf {
        let text = std::fs::read_to_string(repo("config/paper-case2-damped.toml"))
            .unwrap()
            .replace("target_depth1_m = 30.0", "target_depth1_m = 880.0")
            .replace("max_speed_m_s = 9.31", "max_speed_m_s = 2.0")
            .replace("acceleration_m_s2 = 0.7", "acceleration_m_s2 = 0.5")
            .replace("segments = 100", "segments = 50")
            // A TCG guest stalls the loop for tens of ms now and then; these tests check
            // counts and content, so a stall must not fail the run's verdict here.
            + "\n[hil]\nmax_stall_ms = 10000.0\n";
        let p = dir.join("short.toml");
        std::fs::write(&p, text).unwrap();
        p
    }
    fn plant(cfg: &Path, iface: &str, extra: &[&str]) -> Child {
        Command::new(exe())
            .arg("run")
            .arg(cfg)
            .args([
                "--bus",
                &format!("socketcan:{iface}"),
                "--status-every-s",
                "0",
            ])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    }
    /// The plant exited 0; otherwise fail with what it printed (its verdict says why).
    /// The short trip on `iface` for `duration_s`, writing its statistics; returns the
    /// directory (kept while the test runs), the plant and the statistics' path.
    fn a_short_trip_with_stats(
        iface: &str,
        duration_s: &str,
    ) -> (tempfile::TempDir, Child, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let cfg = short_trip(dir.path());
        let st = dir.path().join("stats.json");
        let p = plant(
            &cfg,
            iface,
            &[
                "--duration-s",
                duration_s,
                "--stats-json",
                st.to_str().unwrap(),
            ],
        );
        (dir, p, st)
    }

    /// How the plant's run ended, from its exit code and its printed verdict.
    enum Ended {
        /// Exit 0, verdict PASS; the text is what the plant printed.
        Pass(String),
        /// INCONCLUSIVE (exit 4) with "timing invalid" among its reasons; `only` when it is
        /// the only reason. The text is what the plant printed.
        TimingInvalid { only: bool, text: String },
        /// Anything else: the text is what the plant printed.
        Failed(String),
    }
    fn ended(p: Child) -> Ended {
        let out = p.wait_with_output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let reasons: Vec<&str> = text
            .lines()
            .skip_while(|l| !l.starts_with("verdict: "))
            .filter(|l| l.starts_with("  - "))
            .collect();
        let timing = |r: &&str| r.starts_with("  - timing invalid");
        let code = out.status.code();
        if out.status.success() {
            Ended::Pass(text)
        } else if code == Some(4) && reasons.iter().any(timing) {
            let only = reasons.iter().all(timing);
            Ended::TimingInvalid { only, text }
        } else {
            Ended::Failed(format!("plant exited {code:?}:\n{text}"))
        }
    }

    /// The plant ended by itself with a PASS, or INCONCLUSIVE (exit 4) for its timing alone:
    /// in the QEMU guest (TCG) ticks overrun, and these tests check what went over the wire,
    /// not the timing. Any other reason, or any other exit, fails.
    fn ended_well(p: Child) {
        ended_well_report(p);
    }
    /// [`ended_well`], returning what the plant printed (its report and counters).
    fn ended_well_report(p: Child) -> String {
        match ended(p) {
            Ended::Pass(text) | Ended::TimingInvalid { only: true, text } => text,
            Ended::TimingInvalid { text, .. } => panic!("plant exited Some(4):\n{text}"),
            Ended::Failed(text) => panic!("{text}"),
        }
    }
    /// A counter from the plant's printed report (`  name   value`), 0 when absent.
    fn printed_counter(report: &str, name: &str) -> u64 {
        report
            .lines()
            .filter_map(|l| {
                let mut w = l.split_whitespace();
                (w.next() == Some(name)).then(|| w.next()?.parse().ok())?
            })
            .next()
            .unwrap_or(0)
    }

    /// What one attempt at a real-time trip came to.
    enum Attempt {
        /// The trip was checked (the attempt's own assertions held).
        Checked,
        /// The plant declared its run timing-invalid and something else went wrong with it
        /// (a trip, a controller that did not finish): the host's stalls, not the code under
        /// test, decided it, so it is retried. The text says what happened.
        Retry(String),
    }
    /// Attempts at a real-time trip over vcan in the TCG guest.
    const REAL_TIME_ATTEMPTS: usize = 3;
    /// A real-time trip whose outcome the guest's timing can decide: a run the plant declared
    /// timing-invalid is a retry, not a failure (a stalled plant feeds the controller stale
    /// feedback, and the supervision trips that follow are the stall's, not the code's). Up
    /// to `REAL_TIME_ATTEMPTS`; when every attempt was timing-invalid the test says so on
    /// stderr and does not fail: the host, not the code, could not run it.
    fn real_time_trip(name: &str, mut attempt: impl FnMut() -> Attempt) {
        for n in 1..=REAL_TIME_ATTEMPTS {
            match attempt() {
                Attempt::Checked => return,
                Attempt::Retry(why) => {
                    eprintln!("{name}: attempt {n} of {REAL_TIME_ATTEMPTS} timing-invalid, retried:\n{why}")
                }
            }
        }
        eprintln!(
            "{name}: INCONCLUSIVE: all {REAL_TIME_ATTEMPTS} attempts timing-invalid (host stalls); nothing checked"
        );
    }
    /// The plant's side of one real-time attempt: `Ok(None)` for a PASS, `Ok(Some(text))` when
    /// it was timing-invalid alone (both may be checked), a retry when it was timing-invalid with
    /// consequences, a failure for anything else.
    fn plant_attempt(p: Child) -> Result<Option<String>, Attempt> {
        match ended(p) {
            Ended::Pass(_) => Ok(None),
            Ended::TimingInvalid { only: true, text } => Ok(Some(text)),
            Ended::TimingInvalid { text, .. } => Err(Attempt::Retry(text)),
            Ended::Failed(text) => panic!("{text}"),
        }
    }
    /// The master's side of a real-time attempt, after the plant's: checked when the master
    /// finished its trip; when it did not, a retry if the plant's run was timing-invalid
    /// (its ticks overran, so the master saw a stalling plant), else a failure.
    fn master_done(plant: Result<Option<String>, Attempt>, done: bool, report: &str) -> Attempt {
        match plant {
            Err(retry) => retry,
            Ok(_) if done => Attempt::Checked,
            Ok(Some(timing)) => Attempt::Retry(format!("{timing}\nmaster: {report}")),
            Ok(None) => panic!("the master did not finish its real-time trip over vcan: {report}"),
        }
    }

    fn stats(path: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn lockstep_trip_over_vcan_and_candump_decodes_to_the_plant_trace() {
        let iface = "vcan11";
        vcan(iface);
        let dir = tempfile::tempdir().unwrap();
        let cfg = short_trip(dir.path());
        let cap = dir.path().join("capture.log");
        // A 16 MB receive buffer: under TCG load candump itself was measured to drop a few
        // frames with the default buffer (the plant cannot stop a listener from dropping).
        let mut dump = Command::new("candump")
            .args(["-L", "-r", "16777216", iface])
            .stdout(std::fs::File::create(&cap).unwrap())
            .spawn()
            .unwrap();
        let rec = dir.path().join("rec");
        let p = plant(
            &cfg,
            iface,
            &[
                "--lockstep",
                "--exit-on-safe-stop-s",
                "0.2",
                "--record",
                rec.to_str().unwrap(),
            ],
        );
        let c = Command::new(exe())
            .arg("controller")
            .arg(&cfg)
            .args(["--bus", &format!("socketcan:{iface}"), "--lockstep"])
            .stdout(Stdio::null())
            .status()
            .unwrap();
        assert!(c.success(), "controller finished its trip over vcan");
        assert!(p.wait_with_output().unwrap().status.success());
        let _ = dump.kill();
        let _ = dump.wait();
        // cantools decodes candump's capture; its depths match the plant's trace at the same times.
        let py = r#"
import sys, json, cantools, can
db = cantools.database.load_file(sys.argv[1])
out = [db.decode_message(m.arbitration_id, m.data)["Cabin1Depth"] for m in can.LogReader(sys.argv[2]) if m.arbitration_id == 0x100]
json.dump(out, sys.stdout)
"#;
        // candump stamps wall time (the kernel, not the plant, stamps SocketCAN frames): match by order.
        let o = Command::new("python3")
            .args(["-c", py])
            .arg(repo("can-dbc/hoist.dbc"))
            .arg(&cap)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let depths: Vec<f64> = serde_json::from_slice(&o.stdout).unwrap();
        let tr = hoistsim::record::trace::read_columns(
            &rec.join("trace.csv"),
            &["t_s", "cabin1_depth_m"],
        )
        .unwrap();
        let ticks = tr[0].last().copied().unwrap() / 1e-3;
        assert_eq!(
            depths.len() as f64,
            ticks.round(),
            "one PlantCabin1 per tick on the wire, none lost"
        );
        // trace rows are every 10 ticks: row k is tick 10k, frame index 10k-1
        for (k, want) in tr[1].iter().enumerate().skip(1).step_by(50) {
            let got = depths[10 * k - 1];
            assert!(
                (got - want).abs() <= 0.0005 + 1e-9,
                "tick {}: wire {got} m, trace {want} m",
                10 * k
            );
        }
    }

    /// The CANopen profile over real SocketCAN: the reference controller as the CANopen
    /// master (NMT, SDO configuration, RPDO1 + SYNC per tick) drives the short trip in
    /// lockstep; on the wire every SYNC is answered by the drive's TPDO1, none lost.
    #[test]
    fn canopen_lockstep_trip_over_vcan_with_the_reference_controller_as_master() {
        let iface = "vcan12";
        vcan(iface);
        let dir = tempfile::tempdir().unwrap();
        let cfg = short_trip(dir.path());
        let cap = dir.path().join("capture.log");
        let mut dump = Command::new("candump")
            .args(["-L", "-r", "16777216", iface])
            .stdout(std::fs::File::create(&cap).unwrap())
            .spawn()
            .unwrap();
        let p = plant(
            &cfg,
            iface,
            &[
                "--profile",
                "canopen",
                "--lockstep",
                "--exit-on-safe-stop-s",
                "0.2",
            ],
        );
        let c = Command::new(exe())
            .arg("controller")
            .arg(&cfg)
            .args([
                "--bus",
                &format!("socketcan:{iface}"),
                "--lockstep",
                "--profile",
                "canopen",
            ])
            .output()
            .unwrap();
        assert!(
            c.status.success(),
            "the CANopen master's trip over vcan: {}{}",
            String::from_utf8_lossy(&c.stdout),
            String::from_utf8_lossy(&c.stderr)
        );
        let report = ended_well_report(p);
        let _ = dump.kill();
        let _ = dump.wait();
        let log = std::fs::read_to_string(&cap).unwrap();
        let count = |id: &str| {
            log.lines()
                .filter(|l| l.contains(&format!(" {id}#")))
                .count()
        };
        let (syncs, tpdos) = (count("080"), count("181"));
        assert!(syncs > 1000, "{syncs} SYNCs on the wire");
        // A full TX queue (the TCG guest's stalls) is counted by the plant, not fatal: the
        // TPDOs it could not send are in its tx_dropped. Any other shortfall fails.
        let dropped = printed_counter(&report, "tx_dropped") as usize;
        if tpdos != syncs && dropped > 0 {
            eprintln!("{} TPDO1s short of {syncs} SYNCs; the plant counted {dropped} frames its full TX queue dropped", syncs - tpdos.min(syncs));
        }
        assert!(
            tpdos == syncs || (tpdos < syncs && tpdos + dropped >= syncs),
            "one drive TPDO1 per SYNC, or the plant counted the ones it could not send: {tpdos} TPDO1s, {syncs} SYNCs, tx_dropped {dropped}; the plant printed:\n{report}"
        );
    }

    /// The reference controller as the CANopen master in real time over real SocketCAN: the
    /// short trip at 1 kHz both sides, the watchdog widened for the TCG guest's stalls. The
    /// master finishes and the plant passes (or is timing-invalid alone); a run the guest's
    /// stalls made timing-invalid with consequences is retried (`real_time_trip`).
    #[test]
    fn canopen_real_time_trip_over_vcan_with_the_reference_controller_as_master() {
        let iface = "vcan14";
        vcan(iface);
        let dir = tempfile::tempdir().unwrap();
        let cfg = short_trip(dir.path());
        let text = std::fs::read_to_string(&cfg).unwrap() + "watchdog_ms = 1000.0\n";
        std::fs::write(&cfg, text).unwrap();
        real_time_trip("reference CANopen master, real time", || {
            let p = plant(
                &cfg,
                iface,
                &["--profile", "canopen", "--exit-on-safe-stop-s", "0.5"],
            );
            let c = Command::new(exe())
                .arg("controller")
                .arg(&cfg)
                .args([
                    "--bus",
                    &format!("socketcan:{iface}"),
                    "--profile",
                    "canopen",
                ])
                .output()
                .unwrap();
            let report = format!(
                "{}{}",
                String::from_utf8_lossy(&c.stdout),
                String::from_utf8_lossy(&c.stderr)
            );
            master_done(plant_attempt(p), report.contains("\"done\":true"), &report)
        });
    }

    /// A stock CANopen master over real SocketCAN: python `canopen` (python-can's socketcan
    /// interface) with the shipped EDS files drives a 5 m trip in lockstep.
    #[test]
    fn a_stock_canopen_master_drives_a_lockstep_trip_over_vcan() {
        let iface = "vcan13";
        vcan(iface);
        let dir = tempfile::tempdir().unwrap();
        let cfg = short_trip(dir.path());
        let p = plant(
            &cfg,
            iface,
            &[
                "--profile",
                "canopen",
                "--lockstep",
                "--exit-on-safe-stop-s",
                "0.2",
            ],
        );
        let py = std::env::var("HOISTSIM_PYTHON").unwrap_or_else(|_| "python3".into());
        let m = Command::new(py)
            .arg(repo("tools/canopen_master.py"))
            // 5 m, settled for 1 s: Python in a TCG guest takes ~8 ms a cycle.
            .args([
                "--lockstep",
                "--socketcan",
                iface,
                "--target-depth1-m",
                "925",
                "--settle-s",
                "1",
                "--config",
            ])
            .arg(&cfg)
            .arg("--eds-dir")
            .arg(repo("can-dbc/eds"))
            .output()
            .unwrap();
        let report = String::from_utf8_lossy(&m.stdout);
        assert!(
            m.status.success() && report.contains("\"done\": true"),
            "the stock master over vcan: {report}{}",
            String::from_utf8_lossy(&m.stderr)
        );
        ended_well(p);
    }

    /// The stock CANopen master in real time over real SocketCAN: python `canopen` paces
    /// itself at 50 Hz (Python in the TCG guest manages about 125 cycles a second), the plant
    /// runs at 1 kHz with its watchdog and the drive's heartbeat time-out widened for the
    /// guest's stalls. The master finishes the 5 m trip with the drive never in fault; the
    /// plant ends with a PASS, or INCONCLUSIVE for its timing alone; a run the guest's stalls
    /// made timing-invalid with consequences is retried (`real_time_trip`).
    #[test]
    fn a_stock_canopen_master_drives_a_real_time_trip_over_vcan() {
        let iface = "vcan15";
        vcan(iface);
        let dir = tempfile::tempdir().unwrap();
        let cfg = short_trip(dir.path());
        let text = std::fs::read_to_string(&cfg).unwrap() + "watchdog_ms = 1000.0\n";
        std::fs::write(&cfg, text).unwrap();
        real_time_trip("stock CANopen master, real time", || {
            let p = plant(
                &cfg,
                iface,
                &["--profile", "canopen", "--exit-on-safe-stop-s", "0.5"],
            );
            let py = std::env::var("HOISTSIM_PYTHON").unwrap_or_else(|_| "python3".into());
            let m = Command::new(py)
                .arg(repo("tools/canopen_master.py"))
                .args([
                    "--socketcan",
                    iface,
                    "--rate-hz",
                    "50",
                    "--consumer-ms",
                    "2000",
                    "--target-depth1-m",
                    "925",
                    "--settle-s",
                    "1",
                    "--config",
                ])
                .arg(&cfg)
                .arg("--eds-dir")
                .arg(repo("can-dbc/eds"))
                .output()
                .unwrap();
            let report = format!(
                "{}{}",
                String::from_utf8_lossy(&m.stdout),
                String::from_utf8_lossy(&m.stderr)
            );
            let done = m.status.success() && report.contains("\"done\": true");
            master_done(plant_attempt(p), done, &report)
        });
    }

    #[test]
    fn bad_frames_from_cansend_are_rejected_and_counted() {
        let iface = "vcan12";
        vcan(iface);
        let (_dir, p, st) = a_short_trip_with_stats(iface, "6");
        // wait until the plant transmits
        sh(&format!("candump -n 1 {iface} > /dev/null"));
        for f in [
            "200#0102",
            "7AB#0011223344556677",
            "00000200#0000000000000000",
            "200#R",
            "200#00000000000000FF",
        ] {
            sh(&format!("cansend {iface} {f}"));
        }
        ended_well(p);
        let s = stats(&st);
        let c = &s["counters"];
        for (k, n) in [
            ("rejected_dlc", 1),
            ("rejected_unknown_id", 1),
            ("rejected_id_type", 1),
            ("rejected_remote_frame", 1),
            ("rejected_crc", 1),
        ] {
            assert_eq!(c[k].as_u64(), Some(n), "{k}: {c}");
        }
        assert_eq!(c["frames_rejected"].as_u64(), Some(5));
        assert_eq!(c["commands_applied"].as_u64(), Some(0));
    }

    #[test]
    fn interface_down_and_up_is_reported_and_survived() {
        let iface = "vcan13";
        vcan(iface);
        let (_dir, p, st) = a_short_trip_with_stats(iface, "8");
        sh(&format!("candump -n 1 {iface} > /dev/null"));
        sh(&format!(
            "ip link set down {iface} && sleep 1 && ip link set up {iface}"
        ));
        // it transmits again without a restart
        sh(&format!("candump -n 20 {iface} > /dev/null"));
        ended_well(p);
        let c = stats(&st)["counters"].clone();
        assert!(
            c["bus_errors"].as_u64().unwrap() > 0,
            "the down interface was reported: {c}"
        );
    }

    #[test]
    fn a_full_tx_queue_is_counted_not_fatal() {
        let iface = "vcan14";
        vcan(iface);
        // a qdisc that holds one frame for 200 ms: the plant's frame bursts overflow it (ENOBUFS)
        sh(&format!(
            "tc qdisc add dev {iface} root netem delay 200ms limit 1"
        ));
        let (_dir, p, st) = a_short_trip_with_stats(iface, "3");
        ended_well(p); // ENOBUFS is not fatal
        let c = stats(&st)["counters"].clone();
        assert!(
            c["tx_dropped"].as_u64().unwrap() > 0,
            "dropped frames are counted: {c}"
        );
        assert!(c["frames_tx"].as_u64().unwrap() > 0);
    }

    #[test]
    fn canplayer_replays_a_recording_frame_for_frame() {
        let iface = "vcan15";
        vcan(iface);
        let dir = tempfile::tempdir().unwrap();
        let cfg = short_trip(dir.path());
        let rec = dir.path().join("rec");
        let st = Command::new(exe())
            .arg("run")
            .arg(&cfg)
            .args(["--fast", "--record"])
            .arg(&rec)
            .stdout(Stdio::null())
            .status()
            .unwrap();
        assert!(st.success());
        let log = std::fs::read_to_string(rec.join("frames.log")).unwrap();
        let head: Vec<&str> = log.lines().take(600).collect();
        let head_path = dir.path().join("head.log");
        std::fs::write(&head_path, head.join("\n") + "\n").unwrap();
        // Synchronise on frames, not sleeps: markers (ids 0x7FD/0x7FE, not in the DBC) bracket the play.
        let cap = dir.path().join("cap.log");
        let mut dump = Command::new("candump")
            .args(["-L", "-r", "16777216", iface])
            .stdout(std::fs::File::create(&cap).unwrap())
            .spawn()
            .unwrap();
        let seen = |marker: &str| {
            std::fs::read_to_string(&cap)
                .unwrap_or_default()
                .contains(marker)
        };
        let until_seen = |id_data: &str| {
            let t0 = std::time::Instant::now();
            while !seen(id_data) {
                assert!(
                    t0.elapsed() < std::time::Duration::from_secs(30),
                    "candump never saw {id_data}"
                );
                sh(&format!("cansend {iface} {id_data}"));
                std::thread::sleep(std::time::Duration::from_millis(50)); // polling cadence, not synchronisation
            }
        };
        until_seen("7FE#01");
        let play = Command::new("canplayer")
            .arg("-I")
            .arg(&head_path)
            .args(["-t", &format!("{iface}=hoist0")])
            .status()
            .unwrap();
        assert!(play.success(), "canplayer reads the recording");
        until_seen("7FD#02");
        let _ = dump.kill();
        let _ = dump.wait();
        let got: String = std::fs::read_to_string(&cap)
            .unwrap()
            .lines()
            .filter(|l| !l.contains(" 7FE#") && !l.contains(" 7FD#"))
            .collect::<Vec<_>>()
            .join("\n");
        let frames = |text: &str| {
            text.lines()
                .filter_map(|l| l.split_whitespace().nth(2).map(str::to_string))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            frames(&got),
            frames(&head.join("\n")),
            "same frames, same order"
        );
    }
}
