"""The DDPG update of hgb (SPEC section 2) in PyTorch on the CPU, for the speed suite.

Same shapes and arithmetic as hgb's: actor 4 -> 256 -> 256 -> 2 (ReLU, ReLU, tanh),
critic 6 -> 256 -> 256 -> 1 (ReLU, ReLU), PyTorch's default (Kaiming-uniform) init, AdamW
(lr 3e-4, betas 0.9/0.999, eps 1e-8, weight decay 0.01), gamma 0.99, tau 0.005; the critic
step on the TD error, then the actor step on -Q through the updated critic (its weight
gradients not computed), then soft updates of both targets. One thread, flush-to-zero on.

Three settings (``--mode``):

- ``plain``: the loop as most code writes it: AdamW as it comes (its ``foreach`` path) and
  the soft updates parameter by parameter;
- ``best``: what a PyTorch user who cares about speed writes: ``AdamW(..., fused=True)`` and
  one ``torch._foreach_lerp_`` per network for the soft updates;
- ``compile``: ``best`` with ``torch.compile`` over the networks, the optimiser steps and the
  soft updates (inductor's C++ code for the CPU; needs a C++ compiler). Its compilation runs
  in the warm-up and is reported apart (``compile_seconds``).

Alone, it times the settings named by ``--mode`` (one or more) with their repeats
interleaved (one repeat of each per round) and prints one JSON line: {"batch": B, "torch":
version, "modes": {M: {"updates_per_second": [...one per repeat...], "compile_seconds": s}}}.
With ``--serve`` (the speed suite, which interleaves the repeats of every implementation
itself), it takes one mode, first prints {"torch": version}, then reads one command per line
from stdin, ``B N``: N updates at batch B, answered by one line {"seconds": s,
"compile_seconds": c}; the first command at a batch first builds its networks (seeded) and
warms up with ``--warmup`` updates, whose time is ``compile_seconds``'s.

Usage: python ddpg_update.py [--mode best [compile ...]] [--batch 64] [--updates 500]
       [--repeats 5] [--warmup 200] [--serve]
"""

import argparse
import copy
import json
import sys
import time

import torch
from torch import nn

MODES = ["plain", "best", "compile"]


def mlp(sizes, out_act=None):
    layers = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i + 2 < len(sizes):
            layers.append(nn.ReLU())
    if out_act is not None:
        layers.append(out_act)
    return nn.Sequential(*layers)


class Update:
    """The networks, optimisers and replay data of one batch size, and one update."""

    def __init__(self, batch, mode):
        torch.manual_seed(0)
        self.batch = batch
        self.actor = mlp([4, 256, 256, 2], nn.Tanh())
        self.critic = mlp([6, 256, 256, 1])
        self.actor_target = copy.deepcopy(self.actor)
        self.critic_target = copy.deepcopy(self.critic)
        for p in list(self.actor_target.parameters()) + list(self.critic_target.parameters()):
            p.requires_grad_(False)
        adam = dict(lr=3e-4, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.01)
        if mode != "plain":
            adam["fused"] = True
        self.actor_opt = torch.optim.AdamW(self.actor.parameters(), **adam)
        self.critic_opt = torch.optim.AdamW(self.critic.parameters(), **adam)
        self.gamma, self.tau = 0.99, 0.005
        self.pairs = [
            (list(self.actor_target.parameters()), list(self.actor.parameters())),
            (list(self.critic_target.parameters()), list(self.critic.parameters())),
        ]
        # the four networks as the update calls them, the optimiser steps, the soft updates
        self.nets = [self.actor, self.critic, self.actor_target, self.critic_target]
        self.steps = [self.critic_opt.step, self.actor_opt.step]
        self.soft = self.soft_plain if mode == "plain" else self.soft_foreach
        if mode == "compile":
            self.nets = [torch.compile(n) for n in self.nets]
            self.steps = [torch.compile(s) for s in self.steps]
            self.soft = torch.compile(self.soft)

        n = 10_000
        self.n = n
        self.states = torch.rand(n, 2) * 10
        self.goals = torch.rand(n, 2) * 10
        self.actions = torch.rand(n, 2) * 2 - 1
        self.next_states = (self.states + 0.7 * self.actions).clamp(0, 10)
        self.done = (torch.rand(n, 1) < 0.1).float()
        self.rewards = self.done - 1.0

    @torch.no_grad()
    def soft_plain(self):
        for target, source in self.pairs:
            for t, p in zip(target, source):
                t.mul_(1 - self.tau).add_(p, alpha=self.tau)

    @torch.no_grad()
    def soft_foreach(self):
        for target, source in self.pairs:
            torch._foreach_lerp_(target, source, self.tau)

    def __call__(self):
        actor, critic, actor_target, critic_target = self.nets
        critic_step, actor_step = self.steps
        idx = torch.randint(0, self.n, (self.batch,))
        s = torch.cat([self.states[idx], self.goals[idx]], 1)
        s2 = torch.cat([self.next_states[idx], self.goals[idx]], 1)
        a, r, d = self.actions[idx], self.rewards[idx], self.done[idx]
        with torch.no_grad():
            q2 = critic_target(torch.cat([s2, actor_target(s2)], 1))
            y = r + self.gamma * (1 - d) * q2
        critic_loss = ((critic(torch.cat([s, a], 1)) - y) ** 2).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        critic_step()
        for p in self.critic.parameters():
            p.requires_grad_(False)
        actor_loss = -critic(torch.cat([s, actor(s)], 1)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        actor_step()
        for p in self.critic.parameters():
            p.requires_grad_(True)
        self.soft()


def timed(update, n):
    start = time.perf_counter()
    for _ in range(n):
        update()
    return time.perf_counter() - start


def serve(mode, warmup):
    """The speed suite's side: `B N` per line, answered by the seconds of N updates."""
    updates, compile_seconds = {}, {}
    print(json.dumps({"torch": torch.__version__}), flush=True)
    for line in sys.stdin:
        batch, n = (int(x) for x in line.split())
        if batch not in updates:
            updates[batch] = Update(batch, mode)
            compile_seconds[batch] = timed(updates[batch], warmup)
        seconds = timed(updates[batch], n)
        print(json.dumps({"seconds": seconds, "compile_seconds": compile_seconds[batch]}),
              flush=True)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--mode", choices=MODES, nargs="+", default=["best"])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--updates", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--serve", action="store_true")
    args = parser.parse_args()

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    if args.serve:
        if len(args.mode) != 1:
            parser.error("--serve takes one --mode")
        serve(args.mode[0], args.warmup)
        return
    updates = {m: Update(args.batch, m) for m in args.mode}
    result = {m: {"updates_per_second": [], "compile_seconds": timed(u, args.warmup)}
              for m, u in updates.items()}
    for _ in range(args.repeats):
        for m, u in updates.items():
            result[m]["updates_per_second"].append(args.updates / timed(u, args.updates))
    print(json.dumps({"batch": args.batch, "torch": torch.__version__, "modes": result}))


if __name__ == "__main__":
    main()
