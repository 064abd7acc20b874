#!/usr/bin/env python3
"""How much a run's graph vetoes hold at its checkpoint: the hand edits' removed nodes and
edges, cleanup's removals kept for good (``kept``), added edges and cleanup's strikes.

    python bench-suite/python/vetoes_of.py RUN_DIR...

Reads ``checkpoint.safetensors``'s run state (plain JSON in its ``hgb.run_state`` tensor)
with the standard library alone; prints one JSON line per run.
"""

import json
import pathlib
import struct
import sys


def run_state(path: pathlib.Path) -> dict:
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n))
        start, end = header["hgb.run_state"]["data_offsets"]
        f.seek(8 + n + start)
        return json.loads(f.read(end - start))


def main() -> None:
    for run in sys.argv[1:]:
        vetoes = run_state(pathlib.Path(run) / "checkpoint.safetensors")["agent"].get("vetoes") or {}
        counts = {k: len(vetoes.get(k, [])) for k in ("nodes", "edges", "kept", "added", "strikes")}
        print(json.dumps({"run": run, **counts}))


if __name__ == "__main__":
    main()
