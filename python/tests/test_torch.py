"""A run's actor is usable by PyTorch as it is: its safetensors file loads, strictly, into
the ``nn.Sequential`` of docs/guide/python.md, and acts as ``hgb.load(run).act`` does."""

import numpy as np
import torch
from safetensors.torch import load_file

import hgb


def torch_actor(run_dir, action_bound):
    """docs/guide/python.md: ``actor.fc{i}.weight`` / ``.bias`` are layer ``2 i`` of ``Linear, ReLU, ...,
    Linear, Tanh``; the output is scaled by the action bound."""
    weights = load_file(str(run_dir / "actor.safetensors"))
    layers = sorted({int(k.split(".")[1][2:]) for k in weights})
    modules = []
    for i in layers:
        out_dim, in_dim = weights[f"actor.fc{i}.weight"].shape
        modules += [torch.nn.Linear(in_dim, out_dim), torch.nn.ReLU()]
    modules[-1] = torch.nn.Tanh()
    net = torch.nn.Sequential(*modules)
    state = {f"{2 * int(k.split('.')[1][2:])}.{k.split('.')[2]}": v for k, v in weights.items()}
    net.load_state_dict(state, strict=True)
    return lambda x: action_bound * net(x)


def test_the_actor_in_pytorch_acts_as_hgb_does(hgb_run):
    agent = hgb.load(hgb_run.path)
    env = hgb.PointEnv(agent.env)
    actor = torch_actor(hgb_run.path, float(env.action_space.high[0]))
    rng = np.random.default_rng(1)
    obs = rng.uniform(0, 10, (64, 2)).astype(np.float32)
    goals = rng.uniform(0, 10, (64, 2)).astype(np.float32)
    with torch.no_grad():
        theirs = actor(torch.from_numpy(np.concatenate([obs, goals], axis=1))).numpy()
    np.testing.assert_allclose(agent.act(obs, goals), theirs, atol=1e-5)
