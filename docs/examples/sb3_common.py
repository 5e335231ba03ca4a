"""What the two Stable-Baselines3 examples share (docs/rl.md): seeded evaluation episodes, the
learning curve (a callback over SB3's ``Monitor`` episodes), its PNG and the results JSON.

Nothing here imports torch or stable-baselines3 at module level: the test suite (no torch) runs
these helpers on the examples' envs (tests/envs/test_rl_examples.py).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from dynid_env.files import atomic_write

#: seeds of the evaluation episodes (PPO never trains on them: its envs are seeded 0..n_envs-1)
EVAL_SEEDS = tuple(range(1000, 1010))


def run_episode(env, policy, seed: int) -> dict:
    """One episode of ``policy(obs) -> action`` from ``env.reset(seed=seed)``.

    Returns its return, length, whether it terminated (and why) and, on the information task,
    the final ``log det F`` of the task.
    """
    obs, _ = env.reset(seed=seed)
    ret, steps, info, terminated = 0.0, 0, {}, False
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs))
        ret, steps = ret + float(r), steps + 1
        if terminated or truncated:
            break
    out = {"seed": int(seed), "return": ret, "length": steps, "terminated": bool(terminated)}
    if terminated:
        out["termination_reason"] = info.get("termination_reason")
    task = env.unwrapped.task
    if getattr(task, "kind", None) == "information":
        out["logdet_F"] = information_logdet(task)
    return out


def information_logdet(task) -> float:
    """``log det F`` of the information task now (``task.log_det``, from the Cholesky factor of
    ``F`` that the task keeps exactly: dynid_env/envs/information.py)."""
    return float(task.log_det)


def evaluate(env, policy, seeds=EVAL_SEEDS) -> dict:
    """Episodes of ``policy`` on ``seeds`` and their means (return, length, ``logdet_F`` if any)."""
    episodes = [run_episode(env, policy, s) for s in seeds]
    summary = {"episodes": episodes}
    for key in ("return", "length", "logdet_F"):
        if key in episodes[0]:
            values = np.array([e[key] for e in episodes], float)
            summary[f"mean_{key}"] = float(values.mean())
            summary[f"std_{key}"] = float(values.std())
    summary["terminated"] = int(sum(e["terminated"] for e in episodes))
    return summary


def zero_policy(env):
    zero = np.zeros(env.action_space.shape, env.action_space.dtype)
    return lambda obs: zero


def random_policy(env, seed: int = 0):
    """Uniform random actions over the action box, from its own seeded generator."""
    rng = np.random.default_rng(seed)
    low, high, dtype = env.action_space.low, env.action_space.high, env.action_space.dtype
    return lambda obs: rng.uniform(low, high).astype(dtype)


def learning_curve_callback():
    """An SB3 callback that records ``(timesteps, return, length)`` of every finished training
    episode, from the ``info["episode"]`` that SB3's ``Monitor`` wrapper adds (``make_vec_env``
    wraps each env in one). Imports stable-baselines3, so only call it where it is installed."""
    from stable_baselines3.common.callbacks import BaseCallback

    class LearningCurve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.points: list[tuple[int, float, int]] = []

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                ep = info.get("episode")
                if ep is not None:
                    self.points.append((int(self.num_timesteps), float(ep["r"]), int(ep["l"])))
            return True

    return LearningCurve()


def last_mean(points, n: int = 20):
    """Mean return of the last ``n`` training episodes (None before any)."""
    return float(np.mean([p[1] for p in points[-n:]])) if points else None


def smoothed(values, window: int) -> np.ndarray:
    """Trailing mean over up to ``window`` values (shorter at the start)."""
    values = np.asarray(values, float)
    c = np.concatenate([[0.0], np.cumsum(values)])
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def plot_learning_curve(points, path, *, title: str, baselines: dict | None = None, ylabel="episode return",
                        window: int = 20) -> Path:
    """Training episodes' returns against timesteps (dots, and a trailing mean over ``window``
    episodes), the deterministic evaluations as horizontal lines; PNG written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = np.asarray(points, float).reshape(-1, 3)
    fig, (ax, ax_len) = plt.subplots(2, 1, figsize=(7.0, 5.2), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    if len(points):
        ax.plot(points[:, 0], points[:, 1], ".", ms=2.5, color="0.65", label="training episode")
        ax.plot(points[:, 0], smoothed(points[:, 1], window), color="C0", lw=1.6,
                label=f"training, mean of last {window}")
        ax_len.plot(points[:, 0], smoothed(points[:, 2], window), color="C0", lw=1.2)
    for i, (name, value) in enumerate((baselines or {}).items()):
        ax.axhline(value, color=f"C{i + 1}", ls="--", lw=1.2, label=f"{name}: {value:.1f}")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    ax_len.set_ylabel("episode length")
    ax_len.set_xlabel("timesteps")
    ax_len.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, dpi=90, format="png")
    plt.close(fig)
    return path


def parse_args(description: str, argv, *, timesteps: int, output: str):
    """The examples' command line (``--timesteps --n-envs --seed --threads -o``), with the output
    folder checked writable before any training: ``(args, out)``."""
    from dynid_env.files import check_writable

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--timesteps", type=int, default=timesteps)
    parser.add_argument("--n-envs", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("-o", "--output", default=output)
    args = parser.parse_args(argv)
    return args, check_writable(Path(args.output), what="--output", folder=True)


def write_json(path, data) -> Path:
    path = Path(path)
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=2)
        fh.write("\n")
    return path


def write_outputs(out: Path, results: dict, trained: dict, points, *, title: str, baselines: dict) -> None:
    """``out/learning_curve.png`` (the curve with the baselines' returns) and ``out/results.json``."""
    plot_learning_curve(points, out / "learning_curve.png", title=title, baselines=baselines)
    write_json(out / "results.json", results)
    print(f"wall {results['total']['wall_s']:.0f} s (training {trained['wall_s']:.0f} s); "
          f"wrote {out}/learning_curve.png, results.json")


def versions() -> dict:
    out = {"python": platform.python_version()}
    for name in ("numpy", "gymnasium", "torch", "stable_baselines3"):
        try:
            out[name] = __import__(name).__version__
        except ImportError:
            pass
    return out


class Clock:
    """Wall and process CPU time since it was made."""

    def __init__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def elapsed(self) -> dict:
        return {"wall_s": round(time.perf_counter() - self.wall, 2),
                "cpu_s": round(time.process_time() - self.cpu, 2)}


def train_ppo(make_env, *, env_kwargs: dict, timesteps: int, n_envs: int, seed: int, ppo_kwargs: dict,
              threads: int = 1, verbose: int = 0):
    """PPO on ``n_envs`` copies of ``make_env(**env_kwargs)`` (seeded ``seed .. seed + n_envs - 1``,
    each in SB3's ``Monitor``), observations and rewards normalised by ``VecNormalize``.

    Returns ``(model, venv, curve)``: ``curve.points`` are the training episodes.  Imports torch
    and stable-baselines3.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(threads)
    venv = VecNormalize(make_vec_env(make_env, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs),
                        gamma=ppo_kwargs.get("gamma", 0.99))
    model = PPO("MlpPolicy", venv, seed=seed, verbose=verbose, device="cpu", **ppo_kwargs)
    curve = learning_curve_callback()
    model.learn(total_timesteps=timesteps, callback=curve)
    venv.training = False
    return model, venv, curve


def ppo_policy(model, venv, *, deterministic: bool = True, seed: int = 1000):
    """The PPO policy on raw observations (normalised with the training statistics): its mean
    action, or (``deterministic=False``) actions drawn from it, torch seeded with ``seed``."""
    if not deterministic:
        model.set_random_seed(seed)

    def policy(obs):
        return model.predict(venv.normalize_obs(obs[None]), deterministic=deterministic)[0][0]

    return policy


def sb3_check_env(env) -> list[str]:
    """Stable-Baselines3's own env checker on ``env``'s unwrapped env; its warnings are printed and returned."""
    import warnings

    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, warn=True)
    for w in caught:
        print(f"SB3 check_env: {w.category.__name__}: {w.message}")
    return [str(w.message) for w in caught]
