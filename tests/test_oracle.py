"""The query oracle: budget release, charging, refusal, retention, save/restore."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hoil.errors import BudgetError, BudgetExceededError, UnknownSampleError
from hoil.oracle import Budget, QueryOracle


def _filled(budget: Budget, n: int = 10, steps: int | None = None, retention=None):
    oracle = QueryOracle(budget, retention=retention)
    values = np.arange(n * 2, dtype=np.float64).reshape(n, 2)
    keys = np.concatenate([oracle._deposit(row[None]) for row in values])  # as a 1-env stream
    oracle._record_steps(n if steps is None else steps)
    return oracle, keys


# ------------------------------------------------------------------------ Budget


@pytest.mark.parametrize("ratio", [-0.1, -1, float("nan"), "0.1", None, True])
def test_bad_ratios_are_refused(ratio):
    with pytest.raises(BudgetError):
        Budget(ratio)


@pytest.mark.parametrize("cap", [-1, 1.5, True, "3"])
def test_bad_caps_are_refused(cap):
    with pytest.raises(BudgetError):
        Budget(0.1, cap)


@pytest.mark.parametrize("text", ["abc", "", "-0.5", "nan"])
def test_parse_rejects_bad_text(text):
    with pytest.raises(BudgetError):
        Budget.parse(text)


def test_parse_accepts_numbers_and_caps():
    assert Budget.parse("0.25", "7") == Budget(0.25, 7)
    assert Budget.parse("inf").unlimited
    with pytest.raises(BudgetError, match="max_queries"):
        Budget.parse("0.1", "x")


def test_release_is_gradual_exact_and_capped():
    assert [Budget(0.25).allowed(t) for t in (0, 3, 4, 100)] == [0, 0, 1, 25]
    assert Budget(0.29).allowed(100) == 29  # 0.29 * 100 is 28.999... in floats
    assert Budget(0.1).allowed(30) == 3
    assert Budget(0.5, max_queries=3).allowed(100) == 3
    assert Budget(0.0).allowed(10**9) == 0
    assert math.isinf(Budget(math.inf).allowed(0))


# ------------------------------------------------------------------------ Oracle


def test_reveal_returns_the_deposited_views_and_charges_once():
    oracle, keys = _filled(Budget(0.5))
    assert oracle.remaining == 5
    views = oracle.reveal(keys[[3, 1, 3]])
    np.testing.assert_array_equal(views, [[6, 7], [2, 3], [6, 7]])
    assert oracle.used == 2 and oracle.repeat_reveals == 1
    oracle.reveal(keys[[1]])
    assert oracle.used == 2 and oracle.repeat_reveals == 2
    assert oracle.is_revealed(keys[[1, 2]]).tolist() == [True, False]


def test_refusal_is_all_or_nothing():
    oracle, keys = _filled(Budget(0.3))  # 3 released
    oracle.reveal(keys[:2])
    with pytest.raises(BudgetExceededError, match="query of 2 new samples exceeds the budget: 1"):
        oracle.reveal(keys[2:4])
    assert oracle.used == 2 and oracle.refused == 1
    assert not oracle.is_revealed(keys[2:4]).any()
    oracle.reveal(keys[[0, 1, 2]])  # one new sample: fits
    assert oracle.used == 3


def test_zero_budget_reveals_nothing_but_empty_requests_work():
    oracle, keys = _filled(Budget(0.0))
    assert oracle.reveal(keys[:0]).shape == (0, 2)
    with pytest.raises(BudgetExceededError):
        oracle.reveal(keys[:1])


def test_unknown_and_expired_keys_are_refused():
    oracle, keys = _filled(Budget(1.0), n=10, retention=4)
    with pytest.raises(UnknownSampleError, match="never issued"):
        oracle.reveal(np.array([10]))
    with pytest.raises(UnknownSampleError, match="never issued"):
        oracle.reveal(np.array([-1]))
    with pytest.raises(UnknownSampleError, match="no longer retained"):
        oracle.reveal(keys[:1])
    np.testing.assert_array_equal(oracle.reveal(keys[-4:])[:, 0], [12, 14, 16, 18])
    with pytest.raises(UnknownSampleError, match="1-D integer"):
        oracle.reveal(np.array([1.0]))


def test_a_batch_larger_than_the_retention_is_refused():
    oracle = QueryOracle(Budget(0.1), retention=3)
    with pytest.raises(BudgetError, match="retention 3 is smaller than one batch"):
        oracle._deposit(np.zeros((4, 2)))


def test_default_retention_bounds_memory():
    small = QueryOracle(Budget(0.1))
    small._deposit(np.zeros((1, 11)))
    assert small.retention == 100_000
    frames = QueryOracle(Budget(0.1))
    frames._deposit(np.zeros((1, 4, 84, 84), dtype=np.uint8))
    assert frames.retention * 4 * 84 * 84 <= 256 * 2**20 and frames.retention > 9000


def test_unlimited_budget_never_refuses():
    oracle, keys = _filled(Budget(math.inf), steps=0)
    assert len(oracle.reveal(keys)) == 10 and oracle.used == 10


def test_state_dict_is_a_snapshot_not_a_view():
    oracle, keys = _filled(Budget(0.4))  # 4 released
    snapshot = oracle.state_dict()
    oracle.reveal(keys[:4])
    oracle._deposit(np.full((1, 2), 99.0))
    restored = QueryOracle(Budget(0.4))
    restored.load_state_dict(snapshot)
    assert restored.used == 0 and not restored.is_revealed(keys[:8]).any()
    with pytest.raises(BudgetExceededError):
        restored.reveal(keys[:8])  # 8 new samples, 4 allowed
    np.testing.assert_array_equal(restored.reveal(keys[:1]), [[0.0, 1.0]])


def test_restore_keeps_the_retention_of_an_empty_oracle(tmp_path):
    empty = QueryOracle(Budget(0.1), retention=4)
    empty.save(tmp_path / "o.npz")
    restored = QueryOracle(Budget(0.1))
    restored.load(tmp_path / "o.npz")
    restored._deposit(np.zeros((1, 3)))
    assert restored.retention == 4
    default = QueryOracle(Budget(0.1))  # retention chosen at the first deposit
    default.save(tmp_path / "d.npz")
    again = QueryOracle(Budget(0.1), retention=7)
    again.load(tmp_path / "d.npz")
    again._deposit(np.zeros((1, 3)))
    assert again.retention == 100_000


def test_odd_key_types_and_bad_retention():
    oracle, _ = _filled(Budget(1.0))
    assert oracle.reveal([]).shape == (0, 2)
    np.testing.assert_array_equal(oracle.reveal(np.array([3], dtype=np.int8)), [[6.0, 7.0]])
    with pytest.raises(BudgetError, match="retention"):
        QueryOracle(Budget(0.1), retention=2.5)
    with pytest.raises(BudgetError, match="too large"):
        Budget(10**400)


def test_checkpoint_with_another_budget_is_refused(tmp_path):
    oracle, _ = _filled(Budget(0.5))
    oracle.save(tmp_path / "oracle.npz")
    other = QueryOracle(Budget(0.25))
    with pytest.raises(BudgetError, match="checkpoint was made with budget"):
        other.load(tmp_path / "oracle.npz")


# ------------------------------------------------------------ property tests

# An operation: ("deposit", n) | ("steps", n) | ("reveal", picks) | ("save",)
operations = st.lists(
    st.one_of(
        st.tuples(st.just("deposit"), st.integers(1, 6)),
        st.tuples(st.just("steps"), st.integers(0, 8)),
        st.tuples(st.just("reveal"), st.lists(st.integers(0, 10**6), max_size=8)),
        st.tuples(st.just("save")),
    ),
    max_size=40,
)
budgets = st.builds(
    Budget,
    st.sampled_from([0.0, 0.1, 0.25, 0.4, 0.5, 1.0, 2.0]),
    st.one_of(st.none(), st.integers(0, 20)),
)


def _run(oracle: QueryOracle, ops, model: dict, tmp_path=None) -> list:
    """Apply ``ops``; check invariants against a plain-Python model after each one."""
    outcomes = []
    for op in ops:
        if op[0] == "deposit":
            base = oracle.next_key
            values = np.arange(base, base + op[1], dtype=np.float64)[:, None] * [1.0, -1.0]
            keys = oracle._deposit(values)
            assert keys.tolist() == list(range(base, base + op[1]))
        elif op[0] == "steps":
            oracle._record_steps(op[1])
        elif op[0] == "reveal":
            if oracle.next_key == 0:
                continue
            low = max(0, oracle.next_key - oracle.retention)
            keys = np.array([low + p % (oracle.next_key - low) for p in op[1]], dtype=np.int64)
            new = set(keys.tolist()) - model["revealed"]
            before = oracle.used
            try:
                views = oracle.reveal(keys)
            except BudgetExceededError:
                assert len(new) > oracle.allowed - before  # refused only when it must be
                assert oracle.used == before
                outcomes.append(("refused", keys.tolist()))
            else:
                assert len(new) <= oracle.allowed - before
                np.testing.assert_array_equal(views[:, 0], keys)  # the right views
                model["revealed"] |= new
                outcomes.append(("ok", keys.tolist()))
        elif op[0] == "save" and tmp_path is not None:
            oracle.save(tmp_path / "o.npz")
            restored = QueryOracle(oracle.budget, retention=oracle.retention)
            restored.load(tmp_path / "o.npz")
            assert restored.metrics() == oracle.metrics()
            oracle = restored  # carry on with the restored copy
        # The invariants, after every operation:
        assert oracle.used <= oracle.allowed
        assert oracle.used == len(model["revealed"])  # the count is exact
        assert oracle.allowed == oracle.budget.allowed(oracle.steps)
    return outcomes


@settings(max_examples=150, deadline=None)
@given(budget=budgets, ops=operations, retention=st.integers(6, 12))
def test_random_query_patterns_never_exceed_the_budget(budget, ops, retention, tmp_path_factory):
    oracle = QueryOracle(budget, retention=retention)
    _run(oracle, ops, {"revealed": set()}, tmp_path_factory.mktemp("o"))


@settings(max_examples=60, deadline=None)
@given(budget=budgets, ops=operations, split_at=st.integers(0, 40))
def test_state_survives_save_and_restore(budget, ops, split_at, tmp_path_factory):
    """Running ops[:k], saving, restoring and running ops[k:] gives the same outcomes
    and the same final state as running all ops on one oracle."""
    tmp = tmp_path_factory.mktemp("ckpt")
    plain = QueryOracle(budget, retention=8)
    expected = _run(plain, ops, {"revealed": set()})
    first = QueryOracle(budget, retention=8)
    model = {"revealed": set()}
    got = _run(first, ops[:split_at], model)
    first.save(tmp / "ckpt.npz")
    second = QueryOracle(budget, retention=8)
    second.load(tmp / "ckpt.npz")
    got += _run(second, ops[split_at:], model)
    assert got == expected
    assert second.metrics() == plain.metrics()
    for key, value in plain.state_dict().items():
        np.testing.assert_array_equal(second.state_dict()[key], value)
