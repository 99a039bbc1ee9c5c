"""Time to the first word: how long ``jaxforge`` takes to answer commands that need no simulation.

Each command runs as a fresh process, ``python -m jaxforge.cli ...`` with this checkout first on the path, from
its start to its exit; the figure is the median of ``--repeats`` runs (first a warm-up run of each, so that
every one reads its files from the page cache). The commands: ``--help``, ``scenes``, an unknown scene, a bad
``--set`` value, an out-of-range one, an unknown name (``kernel=gauss``) and an empty ``--out``. With ``--interrupt`` it also measures how long a
run takes to stop after SIGINT (Ctrl-C), while it compiles and while it steps.

    python experiments/perf/first_word.py [--repeats 5] [--interrupt]

writes ``experiments/results/first_word/default.json``.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/, for record.py
import record  # noqa: E402

COMMANDS = {
    "help": ["--help"],
    "scenes": ["scenes"],
    "unknown scene": ["run", "upseting-2d"],
    "bad --set value": ["run", "impression-die-2d", "--set", "dx=0,01"],
    "out-of-range --set": ["run", "impression-die-2d", "--set", "dx=10m"],
    "unknown --set name": ["run", "impression-die-2d", "--set", "kernel=gauss"],
    "empty --out": ["run", "impression-die-2d", "--out", ""],
}
TARGET_S = 2.0


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(record.REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def time_command(args: list[str]) -> tuple[float, int, str]:
    """Wall time of one ``python -m jaxforge.cli ARGS`` process, its exit status and first line of output."""
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "jaxforge.cli", *args], capture_output=True, text=True, env=_env())
    elapsed = time.perf_counter() - t0
    first = (p.stderr or p.stdout).strip().splitlines()[0]
    return elapsed, p.returncode, first


def time_interrupt(after: str, out: Path) -> dict:
    """Seconds from SIGINT to the exit of ``jaxforge run impression-die-2d``, sent once the output says
    ``after`` (``compiling`` or a progress bar's ``step/s``)."""
    cmd = [sys.executable, "-m", "jaxforge.cli", "run", "impression-die-2d", "--out", str(out), "--overwrite"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=_env())
    seen, text = threading.Event(), bytearray()

    def read():
        for chunk in iter(lambda: p.stdout.read1(256), b""):
            text.extend(chunk)
            if after.encode() in text:
                seen.set()

    threading.Thread(target=read, daemon=True).start()
    seen.wait(600)
    if after == "step/s":
        time.sleep(2.0)  # well into the stepping
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    p.wait()
    stopped = time.perf_counter() - sent
    last = text.decode(errors="replace").replace("\r", "\n").strip().splitlines()[-1]
    return {"after": after, "stop_s": stopped, "returncode": p.returncode, "last_line": last}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--interrupt", action="store_true", help="also time Ctrl-C during a run (3 runs each)")
    ap.add_argument("--tag", default="")
    a = ap.parse_args()
    rows = []
    for name, args in COMMANDS.items():
        time_command(args)
        runs = [time_command(args) for _ in range(a.repeats)]
        times = [t for t, _, _ in runs]
        row = {
            "command": name,
            "argv": args,
            "median_s": statistics.median(times),
            "times_s": times,
            "returncode": runs[0][1],
            "first_line": runs[0][2],
            "under_target": statistics.median(times) < TARGET_S,
        }
        rows.append(row)
        print(f"{name:20s} median {row['median_s']:.2f} s (exit {row['returncode']}): {row['first_line'][:90]}")
    results = {"target_s": TARGET_S, "repeats": a.repeats, "commands": rows}
    if a.interrupt:
        results["interrupt"] = []
        with tempfile.TemporaryDirectory() as tmp:
            for after in ("compiling", "step/s"):
                for i in range(3):
                    r = time_interrupt(after, Path(tmp) / f"run{i}")
                    results["interrupt"].append(r)
                    print(f"SIGINT after {after!r}: stopped in {r['stop_s']:.2f} s (exit {r['returncode']})")
    out = record.results_dir(__file__) / f"{record.tag(a.tag)}.json"
    record.write_json(out, results)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
