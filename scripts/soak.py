#!/usr/bin/env python3
"""A long run under a live view that is used hard, sampled as it goes (issue 45's soak).

    python3 scripts/soak.py --out DIR [--episodes 5000] [--kind true|critic] [--clients 10]
        [--edit-every 100] [--sample-every 100] [--hgb target/release/hgb]
        [--served-only | --replay-only]

Trains HGB-DDPG on hooks-far with presets/hgb-plus.toml (``--kind critic`` adds
``distance.kind = "critic"``) for ``--episodes`` training episodes, with ``--serve``, while
``--clients`` threads read its event stream and each drops and reopens it at random (1-20 s
connected, 0-5 s away), and one more removes a random edge of the latest picture from the
page's API every ``--edit-every`` episodes. Every ``--sample-every`` episodes it records
(``DIR/samples.csv``): the run's resident memory (``VmRSS``), the graph's nodes and edges,
the vetoes (removals kept, strikes) and the reservoir in the checkpoint written at that
episode (``run.checkpoint_every``), and the mean time per episode over the window. Then it
trains the same run again without the live view and its clients, replaying the edits the
first one recorded (``--edits DIR/served/edits.jsonl``), and says whether the two
``episodes.csv`` are the same, all but wall time. Each sample is added to ``samples.csv``
as it is taken, so a run cut short keeps what it measured, and the same command goes on
from the served run's last checkpoint in a new process (a critic soak's served half takes
more than a session's spare core here): each sample names the process that took it
(``process``), and resident memory is compared within one. ``--served-only`` stops after
the served run; ``--replay-only`` makes the replay of a finished served run, and resumes it
from its checkpoint when an earlier replay was cut short. ``DIR/samples.png`` plots the samples when
matplotlib is there (``--plot`` draws it again from ``samples.csv``). Standard library
otherwise.
"""

from __future__ import annotations

import argparse
import csv
import json
import pathlib
import random
import re
import struct
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench-suite/python"))
from finished import finished  # noqa: E402  (summary.json's episodes against the config's)
from vetoes_of import run_state  # noqa: E402  (the checkpoint's run state, read once)


def rss_kib(pid: int) -> int | str:
    """The process's resident memory, or "" when it has ended (a last window sampled late)."""
    try:
        status = pathlib.Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return ""
    for line in status.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return ""


def rows(path: pathlib.Path) -> list[dict]:
    try:
        with open(path) as f:
            return list(csv.DictReader(f))
    except FileNotFoundError:
        return []


def lines(path: pathlib.Path) -> list[str]:
    try:
        return path.read_text().splitlines()
    except FileNotFoundError:
        return []


class Page:
    """The live view as its clients see it: the latest picture and status, shared."""

    def __init__(self, url: str):
        self.url, self.stop = url, threading.Event()
        self.lock = threading.Lock()
        self.frame: dict | None = None
        self.episode = 0

    def api(self, path: str) -> str:
        return self.url.replace("/?token=", f"/{path}?token=")

    def read(self, seconds: float) -> None:
        """Reads the event stream for about `seconds`, keeping what it says."""
        until = time.time() + seconds
        try:
            with urllib.request.urlopen(self.api("events"), timeout=30) as stream:
                for line in stream:
                    if self.stop.is_set() or time.time() > until:
                        return
                    line = line.decode().strip()
                    if not line.startswith("data:"):
                        continue
                    update = json.loads(line[len("data:"):])
                    with self.lock:
                        self.episode = update["status"]["episode"]
                        if update.get("frame"):
                            self.frame = update["frame"]
        except (urllib.error.URLError, OSError, ValueError):
            time.sleep(0.5)

    def client(self, seed: int) -> None:
        rng = random.Random(seed)
        while not self.stop.is_set():
            self.read(rng.uniform(1, 20))
            self.stop.wait(rng.uniform(0, 5))

    def editor(self, every: int, seed: int, log: list, done: int) -> None:
        """Removes a random edge of the latest picture once in every `every` episodes,
        from episode `(done + 1) * every` on."""
        rng = random.Random(seed)
        while not self.stop.is_set():
            with self.lock:
                episode, frame = self.episode, self.frame
            if frame and episode // every > done:
                done = episode // every
                edges = frame["graph"]["edges"]
                if edges:
                    e = rng.choice(edges)
                    body = json.dumps({"frame": frame["version"], "edit": {
                        "op": "remove_edge", "from": e["from"], "to": e["to"]}}).encode()
                    request = urllib.request.Request(self.api("edit"), data=body, method="POST")
                    try:
                        with urllib.request.urlopen(request, timeout=30) as answer:
                            log.append((episode, answer.status))
                    except urllib.error.HTTPError as refused:
                        log.append((episode, refused.code))
                    except (urllib.error.URLError, OSError):
                        pass
            self.stop.wait(1.0)


def train(hgb: str, out: pathlib.Path, args, extra: list[str]) -> subprocess.Popen:
    flags = [hgb, "train", "--agent", "hgb", "--env", "hooks-far", "--config",
             str(ROOT / "presets/hgb-plus.toml"), "--episodes", str(args.episodes),
             "--out", str(out), "--force", "--quiet",
             "--set", f"run.checkpoint_every={args.sample_every}"]
    if args.kind == "critic":
        flags += ["--set", 'distance.kind="critic"']
    return subprocess.Popen(flags + extra, stdout=subprocess.PIPE, text=True)


def sample(run: pathlib.Path, pid: int, episode: int, window: list[dict],
           process: int) -> dict:
    row = window[-1]
    walls = [float(r["wall_seconds"]) for r in window]
    per_episode = (walls[-1] - walls[0]) / max(len(walls) - 1, 1)
    vetoes, reservoir = {}, 0
    try:
        agent = run_state(run / "checkpoint.safetensors")["agent"]
        vetoes = agent.get("vetoes") or {}
        reservoir = len((agent.get("visited") or {}).get("kept", []))
    except (OSError, KeyError, ValueError, struct.error):
        pass
    return {"episode": episode, "rss_kib": rss_kib(pid), "nodes": row["graph_nodes"],
            "edges": row["graph_edges"], "kept": len(vetoes.get("kept", [])),
            "strikes": len(vetoes.get("strikes", [])),
            "hand_edits": len(vetoes.get("edges", [])) + len(vetoes.get("nodes", [])),
            "reservoir": reservoir, "seconds_per_episode": round(per_episode, 4),
            "process": process}


def served_run(args, hgb: str) -> list[dict]:
    run = args.out / "served"
    checkpoint = run / "checkpoint.safetensors"
    samples = rows(args.out / "samples.csv") if checkpoint.is_file() else []
    # a resumed run: no second edit in the windows whose edit the last process made (the
    # run applies again those edits.jsonl holds after its checkpoint); read before the run
    # rewrites the file
    made = [json.loads(line)["episode"] for line in lines(run / "edits.jsonl")]
    first = max(made) // args.edit_every if made and samples else 0
    if samples:
        # a served run cut short (a session's end) goes on from its checkpoint in a new
        # process; each sample says which process took it, so that memory is compared
        # within one, and those after the checkpoint are taken again
        for taken in samples:  # samples from before this column were one process's
            taken.setdefault("process", "1")
        process = int(samples[-1]["process"]) + 1
        at = run_state(checkpoint)["next_episode"]
        samples = samples[: at // args.sample_every]
        old = (run / "episodes.csv").stat().st_ino
        proc = subprocess.Popen([hgb, "train", "--resume", str(run), "--quiet",
                                 "--serve", "127.0.0.1:0"], stdout=subprocess.PIPE, text=True)
        print(f"resuming the served run at episode {at} (process {process})", flush=True)
        # until the run has replaced its episodes.csv with the checkpoint's, the file holds
        # the rows the last process wrote after it
        while (run / "episodes.csv").stat().st_ino == old and proc.poll() is None:
            time.sleep(0.2)
    else:
        process = 1
        proc = train(hgb, run, args, ["--serve", "127.0.0.1:0"])
    url = None
    for line in proc.stdout:
        found = re.search(r"live view: (\S+)", line)
        if found:
            url = found.group(1)
            break
    if url is None:
        sys.exit(f"the run printed no live view URL (exit {proc.wait()})")
    page = Page(url)
    threads = [threading.Thread(target=page.client, args=(i,), daemon=True)
               for i in range(args.clients)]
    edits: list = []
    threads.append(threading.Thread(target=page.editor,
                                    args=(args.edit_every, 99 + process - 1, edits, first),
                                    daemon=True))
    for t in threads:
        t.start()
    taken = len(samples)
    while True:
        running = proc.poll() is None
        done = rows(run / "episodes.csv")
        # after the run's end, the windows it finished since the last poll (no memory then)
        if not running and len(done) < (taken + 1) * args.sample_every:
            break
        if len(done) >= (taken + 1) * args.sample_every:
            taken += 1
            window = done[(taken - 1) * args.sample_every: taken * args.sample_every]
            time.sleep(1.0)  # the checkpoint of that episode is written just after its row
            samples.append(sample(run, proc.pid, taken * args.sample_every, window, process))
            keep(args.out / "samples.csv", samples)
            print(json.dumps(samples[-1]), flush=True)
        time.sleep(1.0)
    page.stop.set()
    for line in proc.stdout:
        pass
    if proc.returncode != 0:
        sys.exit(f"the served run failed (exit {proc.returncode})")
    statuses = sorted({s for _, s in edits})
    print(f"edits sent: {len(edits)}, answered {statuses}", flush=True)
    return samples


def keep(path: pathlib.Path, samples: list[dict]) -> None:
    """Writes ``samples`` to ``path`` whole (a temporary file renamed over it)."""
    part = path.with_suffix(".csv.part")
    with open(part, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(samples[0]))
        w.writeheader()
        w.writerows(samples)
    part.replace(path)


def replay(args) -> None:
    """The served run again without the live view, its edits replayed; compared."""
    plain = args.out / "plain"
    if (plain / "checkpoint.safetensors").is_file() and not finished(plain):
        print("resuming the replay from its checkpoint", flush=True)
        proc = subprocess.Popen([args.hgb, "train", "--resume", str(plain), "--quiet"],
                                stdout=subprocess.PIPE, text=True)
    else:
        proc = train(args.hgb, plain, args, ["--edits", str(args.out / "served/edits.jsonl")])
    proc.communicate()
    if proc.returncode != 0:
        sys.exit(f"the replay failed (exit {proc.returncode})")
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]  # noqa: E731
    same = strip(rows(args.out / "served/episodes.csv")) == strip(rows(plain / "episodes.csv"))
    print(f"episodes.csv with the live view and without it: {'the same' if same else 'DIFFERENT'}")


def plot(out: pathlib.Path) -> None:
    """Draws ``out/samples.csv`` to ``out/samples.png`` when matplotlib is there."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    samples = rows(out / "samples.csv")
    keys = ["rss_kib", "nodes", "edges", "kept", "strikes", "seconds_per_episode"]
    fig, axes = plt.subplots(len(keys), 1, figsize=(6, 2 * len(keys)), sharex=True)
    for ax, key in zip(axes, keys):
        ax.plot([int(s["episode"]) for s in samples],
                [float(s[key]) if s[key] != "" else float("nan") for s in samples])
        ax.set_ylabel(key)
    axes[-1].set_xlabel("training episode")
    fig.tight_layout()
    fig.savefig(out / "samples.png", dpi=100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--episodes", type=int, default=5000)
    ap.add_argument("--kind", choices=["true", "critic"], default="true")
    ap.add_argument("--clients", type=int, default=10)
    ap.add_argument("--edit-every", type=int, default=100)
    ap.add_argument("--sample-every", type=int, default=100)
    ap.add_argument("--hgb", default=str(ROOT / "target/release/hgb"))
    ap.add_argument("--plot", action="store_true", help="only draw OUT/samples.csv again")
    half = ap.add_mutually_exclusive_group()
    half.add_argument("--served-only", action="store_true", help="no replay after the run")
    half.add_argument("--replay-only", action="store_true",
                      help="only the replay of OUT's finished served run (resumed if cut short)")
    args = ap.parse_args()
    if args.plot:
        plot(args.out)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    if args.replay_only:
        if not finished(args.out / "served"):
            sys.exit(f"{args.out}/served: no finished served run of {args.episodes} episodes")
        replay(args)
        return
    served_run(args, args.hgb)
    plot(args.out)
    if args.served_only:
        print("the replay is left for --replay-only", flush=True)
        return
    replay(args)


if __name__ == "__main__":
    main()
