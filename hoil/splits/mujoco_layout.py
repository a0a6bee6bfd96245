"""What each index of a MuJoCo observation means, and the v4 -> v5 index mapping.

Gymnasium's v4 MuJoCo envs keep the observation layout of the Gym v2/v3 envs that
the IWRE paper used; the v5 envs change it in two places:

- ``Reacher-v5`` drops v4's index 10, the z component of ``fingertip - target``,
  which is constant 0 in the planar task.
- ``Humanoid-v5`` drops the world body's 10 ``cinert``, 6 ``cvel`` and 6
  ``cfrc_ext`` entries and the free joint's 6 ``qfrc_actuator`` entries (all
  constant 0: the world does not move and no actuator drives the free joint),
  376 -> 348 features.
- Hopper, Walker2d and Swimmer keep the v4 layout.

Rather than hard-coding offsets, :func:`feature_names` names every index of an
env's observation from its MuJoCo model (joint, dof and body names), and
:func:`map_indices` maps v4 indices to v5 ones *by name*: an index whose feature
v5 no longer has is dropped. ``python -m hoil.splits.mujoco_layout`` rewrites the
v5 split file from the v4 one; a test checks the committed file equals it, and
another puts one qpos/qvel into both versions and compares the selected values.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

from hoil.errors import SplitError
from hoil.splits.model import IndexSplit, SplitFile, read_split_file, write_split_file

_FREE_QPOS = ("x", "y", "z", "qw", "qx", "qy", "qz")
_FREE_QVEL = ("vx", "vy", "vz", "wx", "wy", "wz")
_CINERT = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz", "m*cx", "m*cy", "m*cz", "mass")
_SPATIAL_VEL = ("wx", "wy", "wz", "vx", "vy", "vz")
_SPATIAL_FRC = ("tx", "ty", "tz", "fx", "fy", "fz")
_SUPPORTED = ("Hopper", "Walker2d", "Swimmer", "Reacher", "Humanoid")


def _qpos_names(model: mujoco.MjModel) -> list[str]:
    names = [""] * model.nq
    for j in range(model.njnt):
        joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        adr = int(model.jnt_qposadr[j])
        kind = int(model.jnt_type[j])
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            for k, part in enumerate(_FREE_QPOS):
                names[adr + k] = f"{joint} {part}"
        elif kind == mujoco.mjtJoint.mjJNT_SLIDE:
            names[adr] = f"{joint} position"
        else:
            names[adr] = f"{joint} angle"
    return names


def _dof_names(model: mujoco.MjModel, what: str) -> list[str]:
    names = [""] * model.nv
    for j in range(model.njnt):
        joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        adr = int(model.jnt_dofadr[j])
        if int(model.jnt_type[j]) == mujoco.mjtJoint.mjJNT_FREE:
            for k, part in enumerate(_FREE_QVEL):
                names[adr + k] = f"{joint} {what} {part}"
        else:
            names[adr] = f"{joint} {what}"
    return names


def _body_block(
    model: mujoco.MjModel, field: str, parts: tuple[str, ...], first_body: int
) -> list[str]:
    bodies = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
        for b in range(first_body, model.nbody)
    ]
    return [f"{field}[{body}] {part}" for body in bodies for part in parts]


def feature_names(env_id: str) -> tuple[str, ...]:
    """Name every index of ``env_id``'s flat observation, in order.

    Args:
        env_id: a gymnasium MuJoCo id of a supported family and version 4 or 5.

    Returns:
        One unique string per observation index, e.g. ``"thigh_joint angle"``.
    """
    family, _, version = env_id.partition("-v")
    if family not in _SUPPORTED or version not in ("4", "5"):
        raise SplitError(
            f"{env_id}: no known observation layout (supported: "
            f"{', '.join(_SUPPORTED)} at v4 and v5)"
        )
    env = gym.make(env_id)
    try:
        model = env.unwrapped.model  # type: ignore[attr-defined]
        size = int(env.observation_space.shape[0])  # type: ignore[index]
    finally:
        env.close()
    qpos, qvel = _qpos_names(model), _dof_names(model, "velocity")
    if family in ("Hopper", "Walker2d"):
        names = qpos[1:] + qvel  # rootx excluded from the observation
    elif family == "Swimmer":
        names = qpos[2:] + qvel  # the x and y sliders excluded
    elif family == "Reacher":
        names = [
            "cos(joint0)",
            "cos(joint1)",
            "sin(joint0)",
            "sin(joint1)",
            "target_x position",
            "target_y position",
            "joint0 velocity",
            "joint1 velocity",
            "fingertip-target x",
            "fingertip-target y",
            "fingertip-target z",
        ]
        if version == "5":
            names = names[:-1]  # v5 drops the constant z component
    else:  # Humanoid: qpos[2:], qvel, cinert, cvel, qfrc_actuator, cfrc_ext
        first = 0 if version == "4" else 1  # v5 drops the world body (id 0)
        forces = _dof_names(model, "actuator force")
        names = (
            qpos[2:]
            + qvel
            + _body_block(model, "cinert", _CINERT, first)
            + _body_block(model, "cvel", _SPATIAL_VEL, first)
            + (forces if version == "4" else forces[6:])
            + _body_block(model, "cfrc_ext", _SPATIAL_FRC, first)
        )
    if len(names) != size or len(set(names)) != size:
        raise SplitError(
            f"{env_id}: layout names {len(names)} features, the env has {size}; "
            "the installed gymnasium changed the observation"
        )
    return tuple(names)


def map_indices(
    indices: tuple[int, ...], source_names: tuple[str, ...], target_names: tuple[str, ...]
) -> tuple[int, ...]:
    """Map observation indices between layouts by feature name.

    Indices whose feature the target layout lacks are dropped; the result is
    sorted. Shapes: ``indices`` index into ``source_names``.
    """
    position = {name: i for i, name in enumerate(target_names)}
    return tuple(sorted(position[source_names[i]] for i in indices if source_names[i] in position))


def derive_v5(split: IndexSplit) -> IndexSplit:
    """The v5 counterpart of a v4 index split (see the module docstring)."""
    family, _, version = split.env_id.partition("-v")
    if version != "4":
        raise SplitError(f"{split.origin}: {split.name}: can only derive v5 from a v4 split")
    v4, v5 = feature_names(split.env_id), feature_names(f"{family}-v5")
    return IndexSplit(
        name=f"{split.family}-v5",
        env_id=f"{family}-v5",
        observation_size=len(v5),
        expert_indices=map_indices(split.expert_indices, v4, v5),
        learner_indices=map_indices(split.learner_indices, v4, v5),
        feature_names=v5,
        source=f"derived from {split.name} by feature name (hoil.splits.mujoco_layout)",
        origin="<derived>",
    )


def derive_v5_file(v4_file: SplitFile) -> SplitFile:
    """The whole v5 suite file derived from the v4 suite file."""
    return SplitFile(
        path="<derived>",
        suite="mujoco-v5",
        description=(
            "The paper's MuJoCo splits mapped onto the Gymnasium v5 observation "
            "layouts by feature name. Generated by "
            "`python -m hoil.splits.mujoco_layout`; do not edit by hand."
        ),
        source=v4_file.source + "; mapped to v5 by hoil.splits.mujoco_layout",
        splits=tuple(derive_v5(s) for s in v4_file.splits if isinstance(s, IndexSplit)),
    )


def select(observation: np.ndarray, indices: tuple[int, ...]) -> np.ndarray:
    """``observation[..., indices]``: the view of a flat observation, shape ``(..., d)``."""
    return observation[..., np.asarray(indices, dtype=np.intp)]


def main(argv: list[str] | None = None) -> None:
    """Rewrite the v5 suite file (and the v4 feature names) from the v4 suite file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).resolve().parents[2] / "observation_splits"
    parser.add_argument("--v4", type=Path, default=here / "mujoco-v4.json")
    parser.add_argument("--v5", type=Path, default=here / "mujoco-v5.json")
    args = parser.parse_args(argv)
    v4_file = read_split_file(args.v4)
    named = tuple(
        IndexSplit(
            s.name,
            s.env_id,
            s.observation_size,
            s.expert_indices,
            s.learner_indices,
            feature_names(s.env_id),
            s.source,
        )
        for s in v4_file.splits
        if isinstance(s, IndexSplit)
    )
    v4_file = SplitFile(v4_file.path, v4_file.suite, v4_file.description, v4_file.source, named)
    write_split_file(v4_file, args.v4)
    write_split_file(derive_v5_file(v4_file), args.v5)
    print(json.dumps({"wrote": [str(args.v4), str(args.v5)]}))


if __name__ == "__main__":
    main()
