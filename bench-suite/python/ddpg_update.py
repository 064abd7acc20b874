"""The DDPG update of hgb (SPEC section 2) in PyTorch on the CPU, for the speed suite.

Same shapes and arithmetic as hgb's: actor 4 -> 256 -> 256 -> 2 (ReLU, ReLU, tanh),
critic 6 -> 256 -> 256 -> 1 (ReLU, ReLU), PyTorch's default (Kaiming-uniform) init, AdamW
(lr 3e-4, betas 0.9/0.999, eps 1e-8, weight decay 0.01), gamma 0.99, tau 0.005; the critic
step on the TD error, then the actor step on -Q through the updated critic (its weight
gradients not computed), then soft updates of both targets. One thread, flush-to-zero on.

Prints one JSON line: {"batch": B, "updates_per_second": [...one per repeat...]}.
Usage: python ddpg_update.py [--batch 64] [--updates 500] [--repeats 5] [--warmup 200]
"""

import argparse
import copy
import json
import time

import torch
from torch import nn


def mlp(sizes, out_act=None):
    layers = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i + 2 < len(sizes):
            layers.append(nn.ReLU())
    if out_act is not None:
        layers.append(out_act)
    return nn.Sequential(*layers)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--updates", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--warmup", type=int, default=200)
    args = parser.parse_args()

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    torch.manual_seed(0)
    actor = mlp([4, 256, 256, 2], nn.Tanh())
    critic = mlp([6, 256, 256, 1])
    actor_target, critic_target = copy.deepcopy(actor), copy.deepcopy(critic)
    for p in list(actor_target.parameters()) + list(critic_target.parameters()):
        p.requires_grad_(False)
    adam = dict(lr=3e-4, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.01)
    actor_opt = torch.optim.AdamW(actor.parameters(), **adam)
    critic_opt = torch.optim.AdamW(critic.parameters(), **adam)
    gamma, tau = 0.99, 0.005

    n = 10_000
    states = torch.rand(n, 2) * 10
    goals = torch.rand(n, 2) * 10
    actions = torch.rand(n, 2) * 2 - 1
    next_states = (states + 0.7 * actions).clamp(0, 10)
    done = (torch.rand(n, 1) < 0.1).float()
    rewards = done - 1.0

    def update():
        idx = torch.randint(0, n, (args.batch,))
        s = torch.cat([states[idx], goals[idx]], 1)
        s2 = torch.cat([next_states[idx], goals[idx]], 1)
        a, r, d = actions[idx], rewards[idx], done[idx]
        with torch.no_grad():
            q2 = critic_target(torch.cat([s2, actor_target(s2)], 1))
            y = r + gamma * (1 - d) * q2
        critic_loss = ((critic(torch.cat([s, a], 1)) - y) ** 2).mean()
        critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        critic_opt.step()
        for p in critic.parameters():
            p.requires_grad_(False)
        actor_loss = -critic(torch.cat([s, actor(s)], 1)).mean()
        actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        actor_opt.step()
        for p in critic.parameters():
            p.requires_grad_(True)
        with torch.no_grad():
            for net, target in ((actor, actor_target), (critic, critic_target)):
                for p, t in zip(net.parameters(), target.parameters()):
                    t.mul_(1 - tau).add_(p, alpha=tau)

    for _ in range(args.warmup):
        update()
    rates = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        for _ in range(args.updates):
            update()
        rates.append(args.updates / (time.perf_counter() - start))
    print(json.dumps({"batch": args.batch, "updates_per_second": rates, "torch": torch.__version__}))


if __name__ == "__main__":
    main()
