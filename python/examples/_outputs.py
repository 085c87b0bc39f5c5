"""What every example writes: a CSV of rows, the summary as JSON (also its last line),
and a matplotlib figure when matplotlib is installed."""

import csv
import json
import sys
from pathlib import Path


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
