#!/usr/bin/env python3
"""Whether runs trained every episode they were asked for: exits 0 when each RUN_DIR's
``summary.json`` counts the episodes of its ``config.toml`` (an out-of-distribution run:
of its ``ood.json``), 1 otherwise. A run stopped by a signal writes ``summary.json`` too,
with the episodes it had trained, so the file's existence does not say that a run finished;
the sweep scripts use this to skip only the runs that did.

    python3 bench-suite/python/finished.py RUN_DIR...
"""

import json
import pathlib
import sys
import tomllib


def finished(run) -> bool:
    run = pathlib.Path(run)
    try:
        trained = json.loads((run / "summary.json").read_text())["episodes"]
        if (run / "ood.json").is_file():
            asked = json.loads((run / "ood.json").read_text())["episodes"]
        else:
            asked = tomllib.loads((run / "config.toml").read_text())["experiment"]["episodes"]
    except (OSError, ValueError, KeyError):
        return False
    return trained == asked


if __name__ == "__main__":
    runs = sys.argv[1:]
    sys.exit(0 if runs and all(map(finished, runs)) else 1)
