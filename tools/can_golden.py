#!/usr/bin/env python3
"""Golden vectors for the Rust codec, computed by cantools (the reference implementation).

stdin: JSON {"encode": [[message, {signal: value}], ...], "decode": [[message, "hexbytes"], ...],
             "log": "path to a candump log to parse (optional)"}
stdout: JSON {"encoded": ["hex", ...], "decoded": [{signal: value}, ...], "log_frames": N,
              "log_decoded": N}
"""
import json
import sys

import cantools


def main() -> None:
    req = json.load(sys.stdin)
    db = cantools.database.load_file(sys.argv[1])
    out = {"encoded": [], "decoded": []}
    for name, values in req.get("encode", []):
        msg = db.get_message_by_name(name)
        full = {sig.name: 0 for sig in msg.signals}  # the Rust structs default to 0 as well
        full.update(values)
        out["encoded"].append(msg.encode(full, scaling=True, strict=True).hex())
    for name, hexdata in req.get("decode", []):
        msg = db.get_message_by_name(name)
        out["decoded"].append(msg.decode(bytes.fromhex(hexdata), decode_choices=False))
    log = req.get("log")
    if log:
        import can  # python-can's LogReader must read our candump log

        frames = list(can.LogReader(log))
        out["log_frames"] = len(frames)
        import subprocess

        with open(log) as f:  # the `cantools decode` command line must read it too
            cli = subprocess.run([sys.executable, "-m", "cantools", "decode", sys.argv[1]], stdin=f, capture_output=True, text=True, check=True)
        out["cli_decoded"] = sum(1 for line in cli.stdout.splitlines() if line.rstrip().endswith("::") and "#" in line)
        out["log_decoded"] = sum(1 for f in frames if f.arbitration_id in {m.frame_id for m in db.messages} and db.decode_message(f.arbitration_id, f.data) is not None)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
