"""The budget under attack: what a learner holds, rollback, forgery, threads, parsing, sub-envs.

Each test plays an outsider who wants more expert views than the budget
releases, through a public path: the oracle handle a method gets, its
attributes, a checkpoint, concurrent calls, budget text, or env methods that
could carry the caller's code into a sub-env.
"""

from __future__ import annotations

import math
import sys
import threading

import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor

from hoil.envs import make_two_view_vec_env
from hoil.errors import BudgetError, BudgetExceededError, HoilError, OracleStateError
from hoil.oracle import Budget, OracleAccess, QueryOracle
from hoil.testing import CALLER_CODE_MARKER, MarkingWrapper, MarkOnUnpickle, counter_split


def _filled(
    ratio: float, n: int = 10, retention: int | None = None
) -> tuple[QueryOracle, np.ndarray]:
    oracle = QueryOracle(Budget(ratio), retention=retention)
    values = np.arange(n * 2, dtype=np.float64).reshape(n, 2)
    keys = np.concatenate([oracle._deposit(row[None]) for row in values])  # a 1-env stream
    oracle._record_steps(n)
    return oracle, keys


# ------------------------------------------------------ what a method holds


def test_the_learners_handles_can_only_reveal_and_count():
    oracle = QueryOracle(Budget(0.5))
    env = make_two_view_vec_env(counter_split(), 2, oracle, seed=0)
    env.reset()
    env.step(np.zeros((2, 1)))
    for handle in (env.oracle, oracle.access):
        assert isinstance(handle, OracleAccess)
        for name in ("state_dict", "load_state_dict", "save", "load", "_deposit", "_views"):
            assert not hasattr(handle, name), name
        with pytest.raises(AttributeError):
            handle.used = 0  # type: ignore[misc]
        with pytest.raises(AttributeError):
            handle.anything = 1  # type: ignore[attr-defined]
        with pytest.raises(TypeError):
            __import__("copy").deepcopy(handle)
    revealed = env.oracle.reveal(env.obs_keys[:1])
    original = revealed.copy()
    revealed[:] = -1  # the caller's copy: the oracle's views stay as they were
    np.testing.assert_array_equal(env.oracle.reveal(env.obs_keys[:1]), original)
    assert oracle.used == 1 and env.oracle.remaining == 0


def test_build_learner_gives_the_method_only_the_access():
    from hoil.algorithms.core import PPOConfig, build_learner
    from hoil.algorithms.registry import make_method
    from hoil.data.containers import Demonstrations, EvolvingData

    split = counter_split()
    n = 8
    demos = Demonstrations(
        split=split.name,
        observations=np.zeros((n, 2), np.float32),
        actions=np.zeros((n, 1), np.float32),
        episode_starts=np.array([0, n]),
        returns=np.zeros(1),
    )
    evolving = EvolvingData(
        split=split.name,
        expert_observations=np.zeros((n, 2), np.float32),
        learner_observations=np.zeros((n, 2), np.float32),
        actions=np.zeros((n, 1), np.float32),
        episode_starts=np.array([0, n]),
        returns=np.zeros(1),
    )
    oracle = QueryOracle(Budget(0.25))
    ppo = PPOConfig(n_envs=1, n_steps=8, batch_size=8, n_epochs=1)
    _, context = build_learner(
        split, make_method("gail", {}), demos, evolving, Budget(0.25), ppo, 0, oracle=oracle
    )
    assert isinstance(context.oracle, OracleAccess)
    assert not hasattr(context.oracle, "state_dict")
    with pytest.raises(HoilError, match="budget"):
        build_learner(
            split, make_method("gail", {}), demos, evolving, Budget(0.5), ppo, 0, oracle=oracle
        )


def test_counters_and_budget_are_not_writable():
    oracle, keys = _filled(0.1)  # 1 released
    for name, value in (("used", 0), ("steps", 10**6), ("budget", Budget(math.inf))):
        with pytest.raises(AttributeError):
            setattr(oracle, name, value)
    # The budget handed out is a copy: forcing a field of it changes nothing here.
    object.__setattr__(oracle.budget, "ratio", math.inf)
    object.__setattr__(oracle.access.budget, "max_queries", 10**6)
    given = Budget(0.1)
    other = QueryOracle(given)
    object.__setattr__(given, "ratio", math.inf)  # the caller's object, after the fact
    assert other.budget.ratio == 0.1
    oracle.reveal(keys[:1])
    with pytest.raises(BudgetExceededError):
        oracle.reveal(keys[1:2])
    assert oracle.used == 1


# ---------------------------------------------------- rollback and forgery


def test_a_restore_cannot_roll_back_what_was_spent(tmp_path):
    oracle, keys = _filled(1.0)
    oracle.save(tmp_path / "before.npz")
    oracle.reveal(keys)  # all 10 released: spent
    with pytest.raises(OracleStateError, match="only before its first use"):
        oracle.load(tmp_path / "before.npz")
    with pytest.raises(OracleStateError, match="only before its first use"):
        oracle.load_state_dict(oracle.state_dict())
    assert oracle.used == 10
    fresh = QueryOracle(Budget(1.0))
    fresh.load(tmp_path / "before.npz")  # a resume: into a fresh oracle, once
    with pytest.raises(OracleStateError, match="only before its first use"):
        fresh.load(tmp_path / "before.npz")


def _forged(state: dict[str, np.ndarray], **changes) -> dict[str, np.ndarray]:
    state = {k: v.copy() for k, v in state.items()}
    for name, value in changes.items():
        state[name] = value
    return state


def test_forged_or_damaged_checkpoints_are_refused(tmp_path):
    oracle, keys = _filled(0.5, retention=8)
    oracle.reveal(keys[-3:])
    state = oracle.state_dict()  # counters: next_key 10, steps 10, used 3, ...
    counters = state["counters"]
    forgeries = {
        "used lowered below the samples marked revealed": _forged(
            state, counters=counters * np.array([1, 1, 0, 1, 1])
        ),
        "used above what the steps release": _forged(
            state, counters=counters + np.array([0, 0, 9, 0, 0])
        ),
        "negative counters": _forged(state, counters=counters - np.array([0, 0, 0, 1, 0])),
        "too few counters": _forged(state, counters=counters[:3]),
        "float counters": _forged(state, counters=counters.astype(np.float64)),
        "revealed flags on empty slots": _forged(state, slot_key=np.full(8, -1, np.int64)),
        "keys in the wrong slots": _forged(state, slot_key=np.roll(state["slot_key"], 1)),
        "a short views buffer": _forged(state, views=state["views"][:4]),
        "an object views buffer": _forged(state, views=state["views"].astype(object)),
        "a missing field": {k: v for k, v in state.items() if k != "slot_revealed"},
        "an extra field": _forged(state, extra=np.zeros(1)),
    }
    for what, forged in forgeries.items():
        with pytest.raises(OracleStateError):
            QueryOracle(Budget(0.5)).load_state_dict(forged)
            pytest.fail(f"accepted: {what}")
    restored = QueryOracle(Budget(0.5))
    restored.load_state_dict(state)  # the genuine one loads
    assert restored.metrics() == oracle.metrics()
    # A damaged file is one clean error, whatever the damage.
    oracle.save(tmp_path / "o.npz")
    data = bytearray((tmp_path / "o.npz").read_bytes())
    for at in (10, len(data) // 2, len(data) - 30):
        damaged = data.copy()
        damaged[at] ^= 0xFF
        (tmp_path / "bad.npz").write_bytes(bytes(damaged))
        try:
            QueryOracle(Budget(0.5)).load(tmp_path / "bad.npz")
        except OracleStateError as err:
            assert "\n" not in str(err) and "bad.npz" in str(err)
        # (a flip inside stored array bytes can leave a valid file: then it must be consistent)
    (tmp_path / "short.npz").write_bytes(bytes(data[: len(data) // 3]))
    with pytest.raises(OracleStateError, match="unreadable oracle checkpoint"):
        QueryOracle(Budget(0.5)).load(tmp_path / "short.npz")


# ------------------------------------------------------------------ threads


def _reveal_one_by_one(
    oracle: QueryOracle, keys: np.ndarray, barrier: threading.Barrier, handed: list[int]
) -> None:
    barrier.wait()
    for key in keys:
        try:
            oracle.reveal(np.array([key]))
        except BudgetExceededError:
            continue
        handed.append(int(key))


@pytest.mark.slow
def test_concurrent_reveals_never_overspend_nor_lose_charges():
    """Four threads reveal 800 samples one by one against a budget of 400: the count
    is exactly the distinct samples handed out, and never above 400, trial after
    trial. (Without the lock about 1 trial in 10 overspent or lost a charge.)"""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter allows
    try:
        for _ in range(150):
            oracle, keys = _filled(0.5, n=800)  # 400 released
            handed: list[list[int]] = [[] for _ in range(4)]
            barrier = threading.Barrier(4)
            threads = [
                threading.Thread(
                    target=_reveal_one_by_one, args=(oracle, keys[i::4], barrier, handed[i])
                )
                for i in range(4)
            ]
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join()
            distinct = {key for part in handed for key in part}
            assert oracle.used == len(distinct) == 400
    finally:
        sys.setswitchinterval(interval)


# ------------------------------------------------------------ budget parsing


@pytest.mark.parametrize(
    "text", ["1e309", "1_0", "0x10", "nan", "-nan", "+inf0", " ", "1e", "\u0661"]
)
def test_budget_text_is_parsed_strictly(text):
    with pytest.raises(BudgetError):
        Budget.parse(text)


@pytest.mark.parametrize("cap", ["1_0", "+3", "3.0", "-1", "1e3"])
def test_cap_text_is_parsed_strictly(cap):
    with pytest.raises(BudgetError, match="max_queries"):
        Budget.parse("0.1", cap)


@pytest.mark.parametrize(
    ("suffix", "text"),
    [
        (".json", '{"budget_ratios": [1e309]}'),
        (".json", '{"budget_ratios": [Infinity]}'),
        (".json", '{"budget_ratios": [NaN]}'),
        (".toml", "budget_ratios = [1e309]"),
        (".json", '{"seeds": ["1_0"]}'),
    ],
)
def test_a_sweep_config_cannot_spell_unlimited_by_overflow(tmp_path, suffix, text):
    """JSON reads 1e309 as inf and Python's int() reads "1_0" as 10: a config file is
    parsed strictly, so neither turns a finite budget into an unlimited one."""
    from hoil.experiments.sweeps.grid import SweepGrid

    path = tmp_path / f"grid{suffix}"
    path.write_text(text)
    with pytest.raises(HoilError) as err:
        SweepGrid.from_file(path)
    assert "\n" not in str(err.value)
    path.write_text('{"budget_ratios": ["inf", 0.25]}' if suffix == ".json" else "seeds = [1]")
    SweepGrid.from_file(path)  # what a config should say is still accepted


def test_numpy_numbers_are_budgets():
    assert Budget(np.float32(0.1)).allowed(100) == 10
    assert Budget(np.float64(0.25), np.int64(3)) == Budget(0.25, 3)
    assert Budget.parse("inf").unlimited and Budget.parse(" 0.25 ") == Budget(0.25)
    assert Budget.parse("1e-1") == Budget(0.1)
    with pytest.raises(BudgetError):
        Budget(np.bool_(True))


# --------------------------------------------- caller code into the sub-envs


@pytest.mark.parametrize("subprocess", [False, True])
def test_no_caller_code_reaches_a_sub_env(subprocess):
    """env_is_wrapped, step and set_options never hand a caller's object to a sub-env."""
    CALLER_CODE_MARKER.unlink(missing_ok=True)
    oracle = QueryOracle(Budget(0.5))
    env = make_two_view_vec_env(counter_split(), 2, oracle, seed=0, subprocess=subprocess)
    try:
        env.reset()
        assert env.env_is_wrapped(Monitor) == [True, True]
        assert env.env_is_wrapped(MarkingWrapper) == [False, False]
        assert not CALLER_CODE_MARKER.exists(), "isinstance ran the caller's metaclass"
        actions = np.array([MarkOnUnpickle(), MarkOnUnpickle()], dtype=object)
        env.step(actions)  # converted to numbers here; nothing of the caller's is pickled
        assert not CALLER_CODE_MARKER.exists(), "an action object was unpickled in a sub-env"
        with pytest.raises(HoilError, match="plain data"):
            env.set_options({"x": MarkOnUnpickle()})
        with pytest.raises(HoilError, match="seed"):
            env.seed("3")  # type: ignore[arg-type]
        env.set_options({"x": [1, 2.5, "a", None]})  # plain data passes
        assert not CALLER_CODE_MARKER.exists()
    finally:
        env.close()
        CALLER_CODE_MARKER.unlink(missing_ok=True)
