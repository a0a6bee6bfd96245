"""One override mechanism for every setting: run configs, sweep settings, method options."""

from __future__ import annotations

import json
import math

import pytest

from hoil.config import build_config, merged, parse_assignments
from hoil.errors import HoilError, OptionError
from hoil.experiments.run import RunConfig
from hoil.experiments.sweeps.grid import SweepGrid


def test_assignments_nest_and_read_json_values():
    parsed = parse_assignments(
        [
            "ppo.learning_rate=1e-4",
            "ppo.net_arch=[32, 32]",
            "evaluation.diagnostics=true",
            "env=Swimmer",
        ]
    )
    assert parsed == {
        "ppo": {"learning_rate": 1e-4, "net_arch": [32, 32]},
        "evaluation": {"diagnostics": True},
        "env": "Swimmer",
    }


@pytest.mark.parametrize(
    ("pairs", "match"),
    [
        (["a=1", "a=2"], "given twice"),
        (["a=1", "a.b=2"], "was given a value"),
        (["a.b=1", "a=2"], "already has sub-options"),
        (["novalue"], "expects KEY=VALUE"),
        (["a..b=1"], "expects KEY=VALUE"),
    ],
)
def test_bad_assignments_are_one_line_errors(pairs, match):
    with pytest.raises(OptionError, match=match):
        parse_assignments(pairs)


def test_a_run_config_takes_any_setting_by_its_key():
    base = RunConfig(method="iw")
    changed = base.overridden(
        parse_assignments(
            [
                "ppo.learning_rate=1e-4",
                "evaluation.max_steps=500",
                "data.evolving=3",
                "budget_ratio=inf",
                "method_options.update_every=1",
                "max_queries=none",
            ]
        )
    )
    assert changed.ppo.learning_rate == 1e-4 and changed.ppo.n_envs == base.ppo.n_envs
    assert changed.evaluation.max_steps == 500 and math.isinf(changed.budget_ratio)
    assert changed.data.evolving == 3 and changed.data.demos == base.data.demos
    assert changed.method_options == {"update_every": 1} and changed.max_queries is None
    again = RunConfig.from_dict(json.loads(json.dumps(changed.to_dict())))  # as config.json
    assert again.to_dict() == changed.to_dict()


@pytest.mark.parametrize(
    ("pairs", "match"),
    [
        (["ppo.learning_rate=abc"], "ppo.learning_rate: expected a number"),
        (["ppo.nope=1"], "unknown option 'nope'"),
        (["evaluation.max_steps=1e309"], "expected an integer"),
        (["evaluation.max_steps=0"], "evaluation.max_steps must be a positive integer"),
        (["data.demos=0"], "data.demos must be a positive integer"),
        (["data.expert="], "data.expert must be a name"),
        (["schedule.segment_steps=-5"], "schedule.segment_steps must be a positive integer"),
        (["evaluation.diagnostics=1"], "expected true or false"),
        (["eval_max_steps=5"], "unknown option 'eval_max_steps'"),
        (["budget_ratio=1e309"], "budget_ratio: expected a number"),
        (["ppo.n_envs=0"], "n_envs must be a positive integer"),
        (["ppo.observation_scale=-1"], "observation_scale must be a number > 0 or none"),
        (
            ["ppo.observation_scale=0.5", "ppo.normalize_observations=false"],
            "it needs ppo.normalize_observations = true",
        ),
        (["method_options.update_every=0"], "update_every"),
        (["ppo=3"], "is a group of options"),
        (["seed.x=1"], "takes a value, not sub-options"),
        (["data=3"], "is a group of options"),
    ],
)
def test_a_bad_setting_is_refused_by_its_field(pairs, match):
    with pytest.raises(HoilError, match=match) as err:
        RunConfig().overridden(parse_assignments(pairs))
    assert "\n" not in str(err.value)


def test_a_sweeps_settings_reach_every_cell_and_old_grids_keep_their_record():
    grid = SweepGrid.from_dict(
        {"methods": ["gail", "lbc"], "steps": 1024, "settings": {"ppo": {"learning_rate": 1e-4}}}
    )
    cells = grid.cells()
    assert len(cells) == 2 and {c.config.ppo.learning_rate for c in cells} == {1e-4}
    assert "settings" in grid.to_dict()
    assert "settings" not in SweepGrid().to_dict()  # sweeps recorded before settings existed
    bad = SweepGrid.from_dict({"settings": {"ppo": {"gamma": 2}}})
    with pytest.raises(HoilError, match="gamma"):
        bad.cells()


def test_merged_merges_nested_tables():
    assert merged({"ppo": {"a": 1, "b": 2}, "x": 1}, {"ppo": {"b": 3}, "y": 2}) == {
        "ppo": {"a": 1, "b": 3},
        "x": 1,
        "y": 2,
    }


def test_presets_are_bases_not_defaults():
    from hoil.algorithms.adversarial import PRESETS, AdversarialConfig

    iw = build_config(AdversarialConfig, {"update_every": 1}, "iw", base=PRESETS["iw"])
    assert iw.update_every == 1 and iw.importance_weights and not iw.rejection
    assert iw.strategy == "none"  # the preset's, not the dataclass's rejection-guided


def test_the_paper_protocol_sets_the_papers_experts_pi1_and_reward() -> None:
    from hoil.experiments.run.protocols import protocol_settings
    from hoil.experiments.sweeps.presets import preset_grid

    assert protocol_settings("default", "iwre") == {}
    ram = {"observation_scale": 1 / 255}  # every method's learner on Atari RAM
    sampled = {"deterministic": False}  # and its evaluation samples, as the cards do
    standardized = {"discriminator": {"standardize_inputs": True}}  # D_w2 on that RAM
    assert protocol_settings("default", "gail", "Qbert") == {
        "ppo": ram, "evaluation": sampled, "method_options": standardized
    }  # fmt: skip
    assert "method_options" not in protocol_settings("default", "ppo-l", "Qbert")  # no D_w2
    assert "method_options" not in protocol_settings("default", "tpil", "Qbert")  # its own
    assert "method_options" not in protocol_settings("default", "gail", "Hopper")
    assert protocol_settings("paper", "ppo-l", "Kangaroo")["ppo"] == ram
    assert protocol_settings("paper", "ppo-l", "Kangaroo")["evaluation"] == sampled
    paper = protocol_settings("paper", "iwre")
    assert paper == {"data": {"expert": "paper", "pi1": "paper-pi1"},
                     "method_options": {"reward": {"form": "paper"}}}  # fmt: skip
    assert "method_options" not in protocol_settings("paper", "bc")  # BC learns no reward
    assert "data" not in protocol_settings("paper", "gail", "Qbert")  # no paper DQN experts
    # Swimmer's family discount, for every method and protocol, under the flags
    swimmer = {"ppo": {"gamma": 0.9999}}
    assert protocol_settings("default", "ppo-l", "Swimmer") == swimmer
    assert protocol_settings("paper", "iwre", "Swimmer")["ppo"] == swimmer["ppo"]
    assert "ppo" not in protocol_settings("default", "iwre", "Walker2d")
    with pytest.raises(HoilError, match="unknown protocol 'papers'"):
        protocol_settings("papers", "iwre")
    cells = {c.name: c.config for c in preset_grid("method-comparison", "paper").cells()}
    hopper = cells["Hopper-v5/iwre/b0.25/demos20/seed0"]
    assert (hopper.data.expert, hopper.data.pi1) == ("paper", "paper-pi1")
    assert hopper.method_options == {"reward": {"form": "paper"}}
    qbert = cells["Qbert-v5/gail/b0.25/demos20/seed0"]
    assert qbert.data.expert == "expert"
    assert qbert.method_options == {"reward": {"form": "paper"}, **standardized}
    # method options of the grid merge into the protocol's, key by key
    grid = SweepGrid.from_dict({"protocol": "paper", "steps": 1024,
                                "method_options": {"iwre": {"reward": {"clip": 5}}}})  # fmt: skip
    (cell,) = grid.cells()
    assert cell.config.method_options == {"reward": {"form": "paper", "clip": 5}}
