#!/usr/bin/env python3
"""Browser test of the operator console (run by .ci/run; needs chromium, chromium-driver,
selenium, python-can, cantools).

A plant (`hoistsim run --console`) and the reference controller (its own process) run a
real-time trip over socketcand; python-can listens on the same bus as a third client. Headless
Chromium opens the console with the token and:

1. sees the cabin depth change, and for several updates checks that the depth shown is the
   depth the plant sent in its PlantCabin1 frame of the same tick (TickCounter of the
   PlantStatus frame that follows it), to the signal's resolution;
2. injects a fault from the panel (brake-fade to 80 %, 30 s) and sees its lamp light, and the
   FaultInjected bit over the bus;
3. clicks E-STOP and sees PlantStatus report EmergencyStopActive over the bus;
4. saves a screenshot; stops the plant, writes the run's report page (`hoistsim report`),
   checks it lists the operator's actions and saves a screenshot of it.

Before that, the injection test: a rehearsal whose every free-text field (its name,
description, event names, the shaft config's description) carries script payloads is opened
in the console and its report: no payload runs (a canary each would set stays unset), the
payloads show as literal text, and no operator action reaches the plant (the trip still
waits for Start; the recording has no operator row).

Every wait is a bounded poll of a condition; nothing is timed. Exit 0 only if every check
passed. `--measure N`: instead, run N s with 0 and then with 5 open consoles and print the
loop's tick p99 for each (a measurement, for the README; not a check).
"""
import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

import can
import cantools

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def fail(msg):
    print(f"console-browser: FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def hoistsim_bin():
    return subprocess.run(
        [os.path.join(ROOT, "tools", "hoistsim-bin")], check=True, capture_output=True, text=True
    ).stdout.strip()


def poll(what, cond, timeout_s=60.0, every_s=0.05):
    t0 = time.monotonic()
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() - t0 > timeout_s:
            fail(f"never: {what}")
        time.sleep(every_s)


def start_rehearsal(argv, what):
    """Start `hoistsim scenario ... --console`, read its console URL; the rest of its stdout
    is collected by a thread. Returns (process, url, lines so far, reader thread)."""
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    url = None
    for line in p.stdout:
        if line.startswith("console: "):
            url = line.split(" ", 1)[1].strip()
            break
    if not url:
        p.kill()
        fail(f"{what} printed no console URL")
    rest = []
    reader = threading.Thread(target=lambda: rest.extend(p.stdout), daemon=True)
    reader.start()
    return p, url, rest, reader


def stop_rehearsal(b, p, reader):
    """Close the browser, end the rehearsal (SIGINT if it still runs) and collect its output."""
    b.quit()
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    p.wait()
    reader.join(timeout=30)


class Plant:
    """`hoistsim run --console` on socketcand, and the reference controller."""

    def __init__(self, exe, cfg, extra=()):
        self.p = subprocess.Popen(
            [exe, "run", cfg, "--bus", "socketcand:127.0.0.1:0", "--console", "127.0.0.1:0",
             "--no-inject", "--status-every-s", "0", *extra],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        )
        self.addr = self.url = None
        for line in self.p.stdout:
            m = re.match(r"socketcand listening on (\S+):(\d+)", line)
            if m:
                self.addr = (m.group(1), int(m.group(2)))
            if line.startswith("console: "):
                self.url = line.split(" ", 1)[1].strip()
            if self.addr and self.url:
                break
        if not (self.addr and self.url):
            fail("the plant did not print its socketcand address and console URL")
        self.rest = []
        self.reader = threading.Thread(target=lambda: self.rest.extend(self.p.stdout), daemon=True)
        self.reader.start()
        self.ctrl = subprocess.Popen(
            [exe, "controller", cfg, "--bus", f"socketcand:{self.addr[0]}:{self.addr[1]}"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )

    def stop(self):
        self.ctrl.terminate()
        self.ctrl.wait()
        self.p.send_signal(signal.SIGINT)
        code = self.p.wait()
        # The reader ends at the pipe's end-of-file; join it, or the last lines (the verdict)
        # may not have been read yet.
        self.reader.join(timeout=30)
        if self.reader.is_alive():
            fail("the plant's output did not end after it exited")
        return code, "".join(self.rest)


class Listener:
    """python-can on the plant's socketcand: every PlantCabin1 depth by tick, PlantStatus bits."""

    def __init__(self, addr):
        self.db = cantools.database.load_file(os.path.join(ROOT, "can-dbc", "hoist.dbc"))
        self.bus = can.Bus(interface="socketcand", host=addr[0], port=addr[1], channel="hoist0")
        self.cab = self.db.get_message_by_name("PlantCabin1")
        self.st = self.db.get_message_by_name("PlantStatus")
        self.depth_by_tick = {}
        self.newest_tick = None
        self.estop = False
        self.fault_injected = False
        self.lock = threading.Lock()
        self.run = True
        threading.Thread(target=self.loop, daemon=True).start()

    def loop(self):
        pending = None
        while self.run:
            m = self.bus.recv(0.5)
            if m is None:
                continue
            if m.arbitration_id == self.cab.frame_id:
                pending = self.cab.decode(m.data)["Cabin1Depth"]
            elif m.arbitration_id == self.st.frame_id:
                s = self.st.decode(m.data, decode_choices=False)
                with self.lock:
                    self.newest_tick = s["TickCounter"]
                    if pending is not None:
                        self.depth_by_tick[s["TickCounter"]] = pending
                    self.estop |= s["EmergencyStopActive"] == 1
                    self.fault_injected |= s["FaultInjected"] == 1
                pending = None

    def close(self):
        self.run = False
        time.sleep(0.6)  # let recv() return before the socket closes (not a synchronisation)
        self.bus.shutdown()


def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    o = webdriver.ChromeOptions()
    o.binary_location = "/usr/bin/chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1500,1000",
              "--disable-dev-shm-usage"):
        o.add_argument(a)
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)


PAYLOADS = [
    # Each would set window.__pwned and start the trip with the page's own token.
    "<img src=x onerror=\"window.__pwned='img';fetch('/api/action',{method:'POST',"
    "headers:{'content-type':'application/json','x-hoistsim-token':sessionStorage.getItem('hoistsim-token')},"
    "body:JSON.stringify({op:'trip-start'})})\">",
    "<script>window.__pwned='script'</script>",
    "\"><svg onload=\"window.__pwned='svg'\">",
    "' onmouseover='window.__pwned=1' x='",
    "<iframe srcdoc=\"<script>parent.__pwned='iframe'</script>\"></iframe>",
]


def toml_str(s):
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def check_xss(exe, out_dir):
    """No data a file carries ever runs in the console or the report."""
    from selenium.webdriver.common.by import By

    tmp = tempfile.mkdtemp(prefix="hoistsim-xss-")
    shaft = open(os.path.join(ROOT, "config", "rehearsal-shaft.toml")).read()
    lines = shaft.splitlines()
    for i, l in enumerate(lines):
        if l.startswith("description = "):
            lines[i] = "description = " + toml_str("shaft " + PAYLOADS[0])
    open(os.path.join(tmp, "shaft.toml"), "w").write("\n".join(lines) + "\n")
    sc = [f"name = {toml_str(PAYLOADS[1])}", f"description = {toml_str(PAYLOADS[2])}",
          f"config = {toml_str(os.path.join(tmp, 'shaft.toml'))}", "duration_s = 600.0"]
    for i, pl in enumerate(PAYLOADS):
        sc += ["[[event]]", f"name = {toml_str(f'{i} {pl}')}", 'kind = "bus-off"', "at_s = 500.0"]
    sc += ["[[expect]]", 'kind = "no-trip"', 'function = "any"']
    path = os.path.join(tmp, "xss.toml")
    open(path, "w").write("\n".join(sc) + "\n")
    rec = os.path.join(tmp, "rec")
    p, url, rest, reader = start_rehearsal(
        [exe, "scenario", path, "--console", "127.0.0.1:0", "--record", rec], "the payload rehearsal")
    b = browser()
    try:
        b.get(url)
        poll("controls enabled", lambda: b.find_element(By.ID, "access").text == "controls enabled")
        poll("the scenario panel", lambda: b.find_element(By.ID, "events").text.count("\n") >= len(PAYLOADS) - 1)
        shown = b.find_element(By.TAG_NAME, "body").text
        for pl in PAYLOADS:
            if pl not in shown and pl.strip() not in shown:
                fail(f"payload not shown as literal text: {pl!r}")
        # Let the page take a few seconds of live updates (each redraws every panel).
        t0 = time.monotonic()
        poll("live updates", lambda: float(b.find_element(By.ID, "time").text or 0) > 0)
        while time.monotonic() - t0 < 3.0:
            if b.execute_script("return window.__pwned === undefined") is not True:
                fail(f"a payload ran in the console: {b.execute_script('return window.__pwned')}")
            time.sleep(0.2)  # sample the canary (not a synchronisation)
        for e in b.find_elements(By.CSS_SELECTOR, "#events td, #scenario-name, #title"):
            b.execute_script("arguments[0].dispatchEvent(new MouseEvent('mouseover', {bubbles: true}))", e)
        if b.execute_script("return window.__pwned === undefined") is not True:
            fail("a payload ran on mouseover")
        if "waiting" not in b.find_element(By.ID, "mode").text.lower() and \
                b.execute_script("return document.getElementById('trip-start').disabled") is None:
            pass
        b.save_screenshot(os.path.join(out_dir, "console-payloads.png"))
    finally:
        p.send_signal(signal.SIGINT)
        p.wait()
        reader.join(timeout=30)
    events = open(os.path.join(rec, "events.csv")).read()
    if ",operator," in events:
        fail(f"an operator action reached the plant:\n{events}")
    trace = open(os.path.join(rec, "trace.csv")).read().splitlines()
    cols = trace[0].split(",")
    d = [float(r.split(",")[cols.index("cabin1_depth_m")]) for r in trace[1:]]
    if max(d) - min(d) > 0.1:
        fail(f"the trip started: cabin 1 moved {max(d) - min(d):.3f} m")
    r = subprocess.run([exe, "report", rec], capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"hoistsim report: {r.stderr}")
    b2 = browser()
    try:
        b2.get("file://" + os.path.join(rec, "report.html"))
        body = b2.find_element(By.TAG_NAME, "body").text
        if "shaft " + PAYLOADS[0] not in body:
            fail("the report does not show the config's description as text")
        if b2.execute_script("return window.__pwned === undefined") is not True:
            fail("a payload ran in the report")
    finally:
        b2.quit()
    print(f"console-browser: {len(PAYLOADS)} script payloads in every free-text field shown as "
          "text in the console and the report; none ran, no action reached the plant")


def check_rehearsal(exe, out_dir):
    """A rehearsal in the console from its start to its end: the page says it waits for Start
    (banner, mode), Start runs it, and after the run the page keeps the final view and shows
    the verdict."""
    from selenium.webdriver.common.by import By

    p, url, rest, reader = start_rehearsal(
        [exe, "scenario", os.path.join(ROOT, "config", "scenarios", "normal-trip.toml"),
         "--console", "127.0.0.1:0"], "the rehearsal")
    b = browser()
    try:
        b.get(url)
        poll("the waiting banner", lambda: b.find_element(By.ID, "banner").is_displayed())
        poll("the mode says so", lambda: b.find_element(By.ID, "mode").text == "waiting for Start")
        if "token=" in b.current_url:
            fail(f"the token stayed in the address bar: {b.current_url}")
        b.save_screenshot(os.path.join(out_dir, "console-waiting.png"))
        b.find_element(By.ID, "banner-start").click()
        poll("the banner goes", lambda: not b.find_element(By.ID, "banner").is_displayed())
        poll("the trip runs", lambda: b.find_element(By.ID, "mode").text == "Running")
        d0 = float(b.find_element(By.ID, "cabin1-depth").text)
        poll("the cabin moves", lambda: abs(float(b.find_element(By.ID, "cabin1-depth").text) - d0) > 20, 60)
        b.save_screenshot(os.path.join(out_dir, "console-trip.png"))
        p.send_signal(signal.SIGINT)
        poll("the end banner", lambda: b.find_element(By.ID, "ended").is_displayed(), 30)
        text = b.find_element(By.ID, "ended").text
        if "INTERRUPTED" not in text or "SIGINT" not in text:
            fail(f"the page does not show the run's verdict: {text!r}")
        if b.find_element(By.ID, "cabin1-depth").text in ("", "-"):
            fail("the final view was not kept")
        b.save_screenshot(os.path.join(out_dir, "console-ended.png"))
    finally:
        stop_rehearsal(b, p, reader)
    print("console-browser: a rehearsal waits for Start with a banner, runs on Start, and its "
          "page keeps the final view and shows the verdict when it ends")


def check_rope_set(exe, out_dir):
    """A head-rope set in the console: on the tread-wear rehearsal (four ropes) the per-rope
    table shows, one row per rope, each wheel tension a number near a quarter of its branch's
    and each coloured by the rope's own load."""
    from selenium.webdriver.common.by import By

    p, url, rest, reader = start_rehearsal(
        [exe, "scenario", os.path.join(ROOT, "config", "scenarios", "tread-wear.toml"),
         "--console", "127.0.0.1:0"], "the rope-set rehearsal")
    b = browser()
    try:
        b.get(url)
        poll("the rope table", lambda: b.find_element(By.ID, "ropes").is_displayed())
        rows = poll("four rows with numbers", lambda: (
            lambda r: r if len(r) == 4 and all(c.text not in ("", "-") for row in r
                                                for c in row.find_elements(By.TAG_NAME, "td")) else None
        )(b.find_elements(By.CSS_SELECTOR, "#ropes-body tr")))
        for i, row in enumerate(rows):
            cells = row.find_elements(By.TAG_NAME, "td")
            if cells[0].text != str(i + 1):
                fail(f"row {i + 1} is labelled {cells[0].text!r}")
            for c in cells[1:3]:
                kn = float(c.text)
                if not 80.0 < kn < 250.0:
                    fail(f"rope {i + 1}: {kn} kN is not a quarter-rope's tension")
                if c.get_attribute("class") not in ("load-ok", "load-warn", "load-high"):
                    fail(f"rope {i + 1}: no load colour ({c.get_attribute('class')!r})")
        b.save_screenshot(os.path.join(out_dir, "console-rope-set.png"))
    finally:
        stop_rehearsal(b, p, reader)
    print("console-browser: a head-rope set shows one row per rope with its wheel tensions, "
          "each coloured by the rope's own load")


def check(exe, out_dir):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    os.makedirs(out_dir, exist_ok=True)
    rec = tempfile.mkdtemp(prefix="hoistsim-console-rec-")
    cfg = os.path.join(ROOT, "config", "rehearsal-shaft.toml")
    plant = Plant(exe, cfg, ["--record", os.path.join(rec, "r"), "--force"])
    bus = Listener(plant.addr)
    b = browser()
    try:
        check_with(exe, out_dir, rec, plant, bus, b)
    finally:
        b.quit()
        if plant.p.poll() is None:
            plant.p.kill()
        if plant.ctrl.poll() is None:
            plant.ctrl.kill()


def check_with(exe, out_dir, rec, plant, bus, b):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    try:
        b.get(plant.url)
        poll("controls enabled", lambda: b.find_element(By.ID, "access").text == "controls enabled")
        read = lambda: b.execute_script(
            "const e = document.getElementById('cabin1-depth');"
            "return [e.textContent, e.dataset.tick === undefined ? null : Number(e.dataset.tick)];")

        def number():
            t, k = read()
            try:
                return (float(t), k) if k is not None else None
            except ValueError:
                return None

        d0 = poll("a depth on the page", number)[0]
        poll("the depth shown changes", lambda: (n := number()) and abs(n[0] - d0) > 0.5, 120)
        lags, matched = [], 0
        for _ in range(8):
            d, k = number()
            with bus.lock:
                newest = bus.newest_tick
            can_d = poll(f"the CAN frame of tick {k}",
                         lambda: bus.depth_by_tick.get(k % 65536), 10)
            # The page shows what the bus carries (1 mm resolution), to the digit.
            if abs(d - can_d) > 0.00051:
                fail(f"tick {k}: page shows {d} m, PlantCabin1 says {can_d} m")
            matched += 1
            if newest is not None:
                lags.append((newest - k) % 65536)
            time.sleep(0.3)  # spread the samples over the trip (not a synchronisation)
        print(f"console-browser: {matched} updates matched PlantCabin1 of the same tick; "
              f"page behind the bus by {min(lags)}-{max(lags)} ticks when read")
        # A fault from the panel, and its lamp.
        # (A frozen encoder mid-trip would make the controller ramp its torque until the rope
        # slips: a fine rehearsal, but the e-stop is the point here.)
        Select(b.find_element(By.ID, "fault-kind")).select_by_value("brake-fade")
        rem = b.find_element(By.ID, "p-remaining")
        rem.clear()
        rem.send_keys("0.8")
        dur = b.find_element(By.ID, "fault-duration")
        dur.clear()
        dur.send_keys("30")
        b.find_element(By.ID, "fault-inject").click()
        try:
            poll("the fault lamp lights",
                 lambda: "active" in b.find_element(By.ID, "fault-lamp").get_attribute("class"), 20)
        except SystemExit:
            print("console message:", b.find_element(By.ID, "message").text, file=sys.stderr)
            raise
        poll("FaultInjected over the bus", lambda: bus.fault_injected, 10)
        print("console-browser: brake-fade injected from the panel: lamp lit, FaultInjected on the bus")
        # E-STOP.
        b.find_element(By.ID, "estop").click()
        poll("EmergencyStopActive over the bus", lambda: bus.estop, 10)
        poll("the page shows SafeState", lambda: b.find_element(By.ID, "mode").text == "SafeState")
        print("console-browser: E-STOP clicked: PlantStatus reports EmergencyStopActive, page shows SafeState")
        time.sleep(1.0)  # let the charts show the stop in the screenshot (not a synchronisation)
        b.save_screenshot(os.path.join(out_dir, "console.png"))
    finally:
        bus.close()
        code, text = plant.stop()
    if "verdict: INTERRUPTED" not in text or "emergency" not in text:
        fail(f"the run's verdict does not say it was interrupted after the operator's stop (exit {code}):\n{text}")
    if code != 130:
        fail(f"the run ended {code}, not 130 (INTERRUPTED)")
    r = subprocess.run([exe, "report", os.path.join(rec, "r")], capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"hoistsim report: {r.stderr}")
    page = os.path.join(rec, "r", "report.html")
    b.get("file://" + page)
    body = b.find_element(By.TAG_NAME, "body").text
    for want in ("INTERRUPTED", "Operator actions", "emergency-stop", "brake-fade", "Loop statistics"):
        if want not in body:
            fail(f"the report page does not show {want!r}")
    b.save_screenshot(os.path.join(out_dir, "report.png"))
    print(f"console-browser: PASS (screenshots in {out_dir})")


def measure(exe, seconds, rt_flags):
    cfg = os.path.join(ROOT, "config", "paper-case2-damped.toml")
    for n in (0, 5):
        fd, st = tempfile.mkstemp(suffix=".json")
        os.close(fd)
        plant = Plant(exe, cfg, ["--stats-json", st, "--duration-s", str(seconds), *rt_flags])
        bs = []
        for _ in range(n):
            b = browser()
            b.get(plant.url)
            bs.append(b)
        plant.p.wait()
        for b in bs:
            b.quit()
        plant.ctrl.terminate()
        import json

        s = json.load(open(st))
        t, l = s["tick"], s["lateness"]
        print(f"{n} browser(s), {seconds:.0f} s at {s['rate_hz']:.0f} Hz: tick p50/p99/p99.9/max "
              f"{t['p50_us']}/{t['p99_us']}/{t['p999_us']}/{t['max_us']} us; lateness p99 "
              f"{l['p99_us']} us, max {l['max_us']} us; overruns {s['counters'].get('overruns')}, "
              f"stalls {s['counters'].get('stalls')}")


def main():
    a = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    a.add_argument("--out", default=os.path.join(ROOT, "out", "console-browser"))
    a.add_argument("--measure", type=float, default=None)
    a.add_argument("--fifo", type=int, default=None, help="with --measure: the plant's SCHED_FIFO priority (and mlockall)")
    o = a.parse_args()
    exe = hoistsim_bin()
    if o.measure:
        measure(exe, o.measure, ["--fifo", str(o.fifo), "--mlockall"] if o.fifo else [])
    else:
        os.makedirs(o.out, exist_ok=True)
        check_xss(exe, o.out)
        check_rehearsal(exe, o.out)
        check_rope_set(exe, o.out)
        check(exe, o.out)


if __name__ == "__main__":
    main()
