"""Why a learner-view discriminator on Atari RAM saturates, and what keeps its signal.

    python benchmarks/ram_discriminator.py --game Qbert [--episodes 6] [--steps 1000]
        [--penalties 10,0]

Records the RAM of three policies on the game: the zoo's pi_1, its expert and a
uniform random policy (``--episodes`` each, from fixed seeds). Then it trains
D_w2's own trainer (:class:`DiscriminatorTrainer`, D_w2's hidden sizes) on pi_1's
(RAM, action) pairs (label 1) against another policy's (label 0), with 80% of each
side for training, and reports D on the held-out 20%: its mean on both sides, its
median on the other side, the share there below 0.01 (saturated), and the gap
between the two sides' mean logits (the learned reward's signal: the absorbing
reward is the logit / 10). Each gradient-penalty weight of ``--penalties`` (D_w2's
default is 10) is trained under the two input normalisations a run can use:

- VecNormalize's statistics seeded from pi_1's data (``ppo.normalizer_from_pi1``),
  clipped at +-10 as VecNormalize clips;
- a fixed 1/255 (``ppo.observation_scale``, the Atari default).

It also counts the bytes pi_1 never changes and the other policies' samples that
have a byte at the clip under pi_1's statistics. This is an offline check of the
mechanism (the learner's own rollouts move between these policies), not a
training run. Writes ``benchmarks/results/ram-discriminator-<game>.md`` with the
command, revision, machine and date.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from hoil.algorithms.adversarial import AdversarialConfig
from hoil.algorithms.discriminator import DiscriminatorConfig, DiscriminatorTrainer, Samples
from hoil.algorithms.nets import ObsActDiscriminator
from hoil.io import atomic_write_text
from hoil.splits import load_split
from hoil.versions import machine_line, versions
from hoil.zoo.acting import make_acting_env
from hoil.zoo.policy import ZooPolicy
from hoil.zoo.shipped import policy_path

CLIP = 10.0
EPSILON = 1e-8  # VecNormalize's


def record(split: str, actor: Callable, episodes: int, seed: int, max_steps: int = 3000):
    """RAM ``(n, 128)`` float64 and actions ``(n,)`` of ``episodes`` episodes."""
    env = make_acting_env(split, "learner")
    rng = np.random.default_rng(seed)
    ram, actions = [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        for _ in range(max_steps):
            action = int(actor(np.asarray(obs)[None], rng)[0])
            ram.append(np.asarray(obs, dtype=np.float64))
            actions.append(action)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
    env.close()
    return np.array(ram), np.array(actions)


def held_out_d(
    data: dict[str, tuple[np.ndarray, np.ndarray]],
    other: str,
    normalise: Callable[[np.ndarray], np.ndarray],
    config: DiscriminatorConfig,
    steps: int,
    action_space,
    seed: int = 0,
) -> tuple[float, float, float, float]:
    """(mean D on pi_1, mean D on ``other``, median D on ``other``, share below 0.01,
    mean logit on pi_1 minus mean logit on ``other``), all on the held-out 20%."""
    rng = np.random.default_rng(seed)

    def halves(key: str) -> tuple[Samples, Samples]:
        ram, actions = data[key]
        order = rng.permutation(len(ram))
        cut = len(order) * 4 // 5

        def samples(idx: np.ndarray) -> Samples:
            obs = torch.as_tensor(normalise(ram[idx]), dtype=torch.float32)
            return Samples(obs, torch.as_tensor(actions[idx]), torch.ones(len(idx)))

        return samples(order[:cut]), samples(order[cut:])

    (pos_train, pos_test), (neg_train, neg_test) = halves("pi1"), halves(other)
    torch.manual_seed(seed)
    net = ObsActDiscriminator(pos_train.obs.shape[1], action_space, config.hidden)
    trainer = DiscriminatorTrainer(net, config, torch.Generator().manual_seed(seed))
    trainer.fit(pos_train, neg_train, steps=steps)
    with torch.no_grad():
        on_pi1 = trainer.prob(pos_test.obs, pos_test.actions).numpy()
        on_other = trainer.prob(neg_test.obs, neg_test.actions).numpy()
        gap = (trainer.logits(pos_test.obs, pos_test.actions).mean()
               - trainer.logits(neg_test.obs, neg_test.actions).mean())  # fmt: skip
    return (float(on_pi1.mean()), float(on_other.mean()), float(np.median(on_other)),
            float((on_other < 0.01).mean()), float(gap))  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--game", default="Qbert")
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--steps", type=int, default=1000, help="minibatches of training")
    parser.add_argument(
        "--penalties", default="10,0", help="D_w2's gradient-penalty weights, comma-separated"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    started = time.strftime("%Y-%m-%d %H:%M")
    split = load_split(args.game)
    pi1 = ZooPolicy.load(policy_path(split.name, "pi1"))
    expert = ZooPolicy.load(policy_path(split.name, "expert"))
    space = make_acting_env(split, "learner").action_space
    data = {
        "pi1": record(split.name, pi1.act, args.episodes, 0),
        "expert": record(split.name, expert.act, args.episodes, 100),
        "random": record(
            split.name, lambda o, r: r.integers(space.n, size=len(o)), args.episodes, 200
        ),
    }
    mean, var = data["pi1"][0].mean(0), data["pi1"][0].var(0)

    def pi1_statistics(ram: np.ndarray) -> np.ndarray:
        return np.clip((ram - mean) / np.sqrt(var + EPSILON), -CLIP, CLIP)

    def fixed_scale(ram: np.ndarray) -> np.ndarray:
        return ram / 255.0

    d2 = AdversarialConfig().discriminator  # D_w2's defaults (gradient penalty 10)
    settings = {
        (f"gradient penalty {weight:g}" + (" (D_w2's default)" if weight == d2.gradient_penalty
                                          else "")): replace(d2, gradient_penalty=weight)
        for weight in (float(w) for w in args.penalties.split(","))
    }  # fmt: skip
    lines = [
        f"# ram-discriminator-{split.name}",
        "",
        f"- command: `python benchmarks/ram_discriminator.py {' '.join(sys.argv[1:])}`",
        f"- revision: {versions().get('hoil_revision')}",
        f"- machine: {machine_line()}",
        f"- date: {started}",
        "",
        "Samples recorded: " + ", ".join(f"{k} {len(v[0])}" for k, v in data.items())
        + f" ({args.episodes} episodes each); bytes pi_1 never changes: "
        f"{int((var == 0).sum())} of {len(var)}.",
        "",
    ]  # fmt: skip
    for other in ("expert", "random"):
        share = (np.abs(pi1_statistics(data[other][0])) >= CLIP).any(1).mean()
        lines.append(f"- {other}: {share:.1%} of its samples have a byte at the +-10 clip "
                     "under pi_1's statistics")  # fmt: skip
    lines += ["", f"Held-out D after {args.steps} minibatches, pi_1 = 1:", "",
              "| pi_1 against | input | discriminator | D on pi_1 | D on the other | "
              "median on the other | share below 0.01 | logit gap |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for other in ("expert", "random"):
        for input_name, normalise in (("pi_1's statistics", pi1_statistics),
                                      ("fixed 1/255", fixed_scale)):  # fmt: skip
            for name, config in settings.items():
                d_pi1, d_other, median, saturated, gap = held_out_d(
                    data, other, normalise, config, args.steps, space
                )
                lines.append(f"| {other} | {input_name} | {name} | {d_pi1:.3f} | "
                             f"{d_other:.3f} | {median:.4f} | {saturated:.2f} | "
                             f"{gap:.2f} |")  # fmt: skip
                print(lines[-1], flush=True)
    out = Path(__file__).parent / "results" / f"ram-discriminator-{split.name}.md"
    atomic_write_text(out, "\n".join(lines) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
