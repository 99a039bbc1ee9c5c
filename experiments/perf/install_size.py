"""Size and time of ``pip install .`` into a fresh virtual environment, and its largest packages.

    python experiments/perf/install_size.py [--keep DIR]

Creates a virtual environment in a temporary folder (or ``--keep DIR``), times ``pip install`` of this
repository into it, and prints the number of installed distributions, the environment's size and the ten
largest folders of its ``site-packages``. Pip's own cache and wheel sources (e.g. ``PIP_FIND_LINKS``) are used
as configured, so the time depends on what the machine has cached.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def folder_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", type=Path, default=None, help="build the environment here and keep it")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = a.keep or Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(env)], check=True)
        pip = env / "bin" / "pip"
        t0 = time.perf_counter()
        subprocess.run([str(pip), "install", "-q", str(REPO)], check=True)
        seconds = time.perf_counter() - t0
        listed = subprocess.run([str(pip), "list", "--format=freeze"], capture_output=True, text=True, check=True)
        n = len(listed.stdout.split())
        site = next(env.glob("lib/python*/site-packages"))
        sizes = sorted(((folder_bytes(d), d.name) for d in site.iterdir() if d.is_dir()), reverse=True)
        print(f"pip install: {seconds:.0f} s, {n} distributions, {folder_bytes(env) / 2**30:.2f} GiB in all")
        for size, name in sizes[:10]:
            print(f"  {name:30s} {size / 2**20:7.0f} MiB")


if __name__ == "__main__":
    main()
