"""What every example shares: its command line over seeds, and what it writes (a CSV of
rows, the summary as JSON, also its last line, and a matplotlib figure when matplotlib is
installed)."""

import argparse
import csv
import json
import sys
from pathlib import Path


def seed_args(doc: str, out: str, seeds: int, episodes: int, extra=None) -> argparse.Namespace:
    """``--out`` (made), ``--seeds``, ``--first-seed`` and ``--episodes`` with these
    defaults; ``extra(parser)`` adds an example's own flags."""
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path(out))
    p.add_argument("--seeds", type=int, default=seeds)
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=episodes)
    if extra is not None:
        extra(p)
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    return args


def write_csv(path: Path, rows: list) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def pyplot():
    """matplotlib's pyplot on a file backend, or None (with a note) without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no picture", file=sys.stderr)
        return None
    return plt


def finish(out: Path, summary: dict) -> None:
    """Writes ``summary.json`` and prints the summary as the last line."""
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary))
