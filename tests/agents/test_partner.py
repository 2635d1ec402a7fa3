"""Partner identification: learning a scripted partner, CER/PER samplers, law switches, span.

Figures measured on this machine (2 CPU cores, 1 torch thread), paper dynamics,
agent_0 applying U(-5, 5) random controls, agent_1 the scripted law, identifier
with the paper's settings except a 20 s buffer (the authors' swing-up setting:
10 % of 400 samples, 2 minibatches x 4 epochs = 8 gradient steps per real step):

- fixed ``tanh_feedback`` partner: ``recent_error()`` (MSE over the last 10 s)
  after 60 s of reality (1200 steps) was 0.0003-0.007 over 8 seeds (spikes up to
  0.03 on the way), starting from 1.5-22; the partner's control variance is about 3.
- switching partner (``tanh_feedback`` gain_phi 2 -> -2 at 30 s): the error of
  predicting the *current* law on the last 10 s of states jumps from < 0.03 to
  5-9 at the switch and is 0.20-0.47 (4 seeds) 20 s after it. Full recovery is
  slow: it reaches about 0.002 only 70-90 s after the switch, whereas a fresh
  model learns the second law in about 25 s (the sigmoid net trained on the first
  law adapts slower than a fresh one).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from agents.partner import (
    CERSampler,
    ErrorPrioritizedSampler,
    PartnerIdentifier,
    PartnerParams,
    make_partner_model,
)
from agents.scripted import ScriptedParams, make_law
from pal_zoo import shared_pendulum_v0

torch.set_num_threads(1)

DT = 0.05
LIMIT = 5.0


def identify_in_reality(identifier, law, n_steps, seed, probe=None, probe_every=20):
    """Run the real env: agent_0 random controls, agent_1 ``law``; agent_0's identifier learns.

    ``probe(identifier, t, law)`` is called every ``probe_every`` steps; its results are returned.
    """
    env = shared_pendulum_v0.parallel_env(n_agents=2, dynamics="paper", control_limit=LIMIT)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    probes, states = [], []
    for k in range(n_steps):
        own = obs["agent_0"]
        partner_obs = obs["agent_1"]
        u1 = law(k * DT, float(partner_obs[0]), float(partner_obs[1]))
        actions = {"agent_0": np.array([rng.uniform(-LIMIT, LIMIT)]), "agent_1": np.array([u1])}
        obs, _, _, _, infos = env.step(actions)
        applied_partner = float(infos["agent_0"]["applied_controls"][1])
        identifier.add(torch.as_tensor(own), applied_partner)
        states.append(own)
        if probe is not None and (k + 1) % probe_every == 0:
            probes.append(probe(identifier, (k + 1) * DT, law))
    return probes, np.array(states)


def law_error(identifier, states, law, t) -> float:
    """MSE of the model against ``law`` at time ``t`` on ``states`` ``[M, 2]``."""
    states = torch.as_tensor(states, dtype=torch.float32)
    truth = torch.tensor([[law(t, float(p), float(w))] for p, w in states])
    return float((identifier.predict(states) - truth).pow(2).mean())


def test_learns_fixed_scripted_partner():
    """tanh_feedback partner: recent_error() < 0.05 after 60 s (1200 steps) of reality.

    Measured 0.0003-0.007 over 8 seeds (see the module docstring). Held-out check:
    MSE against the true law on states of an independent rollout, after its first
    10 s, < 0.05 (measured 0.0001-0.006 over 5 seeds). The first seconds of a fresh
    rollout (fast swings the 20 s buffer no longer holds) are not part of the check.
    """
    torch.manual_seed(0)
    identifier = PartnerIdentifier(2, DT, PartnerParams(span_s=20.0))
    law = make_law(
        ScriptedParams(law="tanh_feedback"), LIMIT, shared_pendulum_v0.parallel_env().dynamics
    )
    probes, _ = identify_in_reality(
        identifier, law, 1200, seed=0, probe=lambda idf, t, _: idf.recent_error(), probe_every=100
    )
    assert probes[0] > 0.3, "the untrained model should be far off (else the test proves nothing)"
    assert probes[-1] < 0.05, f"recent_error after 60 s: {probes[-1]:.4f}"
    # Held out: states of another rollout with the same laws, not trained on.
    frozen = PartnerIdentifier(2, DT, PartnerParams(enabled=False, span_s=100.0))
    _, held_out = identify_in_reality(frozen, law, 400, seed=123)
    assert law_error(identifier, held_out[200:], law, 0.0) < 0.05
    assert identifier.n_updates > 0


def test_recovers_after_partner_switches_law():
    """Switch at 30 s: current-law error rises above 2 and is below 1 again 20 s later.

    Error of predicting the current law on the last 10 s of real states; measured 5-9
    right after the switch and 0.20-0.47 after 20 s (4 seeds). The logged recent_error()
    rises too (above 0.5 within 10 s of the switch; measured maximum 1.4-2.4).
    """
    torch.manual_seed(0)
    dynamics = shared_pendulum_v0.parallel_env().dynamics
    law = make_law(
        ScriptedParams(
            law="switching",
            first="tanh_feedback",
            second="tanh_feedback",
            second_gain_phi=-2.0,
            switch_time_s=30.0,
        ),
        LIMIT,
        dynamics,
    )
    identifier = PartnerIdentifier(2, DT, PartnerParams(span_s=20.0))
    window = identifier.error_window

    def probe(idf, t, law):
        states = idf.recent(window)["observation"]
        return t, law_error(idf, states, law, t), idf.recent_error()

    probes, _ = identify_in_reality(identifier, law, 1000, seed=0, probe=probe, probe_every=20)
    by_time = {round(t, 2): (cur, logged) for t, cur, logged in probes}
    before = by_time[29.0][0]
    at_switch = by_time[30.0][0]  # the law at t = 30 s is the second one already
    after_20s = by_time[50.0][0]
    logged_peak = max(logged for t, _, logged in probes if 30.0 < t <= 40.0)
    assert before < 0.05, f"error before the switch {before:.4f}"
    assert at_switch > 2.0, f"error just after the switch {at_switch:.3f}"
    assert logged_peak > 0.5, f"recent_error() peak after the switch {logged_peak:.3f}"
    assert after_20s < 1.0, f"error 20 s after the switch {after_20s:.3f}"


# ----- CER -----------------------------------------------------------------------------------
def marked_identifier(span_s: float, sampler: str, n: int) -> PartnerIdentifier:
    """A disabled identifier (no training) holding n samples whose partner_action is its index."""
    identifier = PartnerIdentifier(
        2, DT, PartnerParams(enabled=False, span_s=span_s, sampler=sampler)
    )
    for i in range(n):
        identifier.add(torch.tensor([0.01 * i, 0.0]), float(i))
    return identifier


@pytest.mark.parametrize("n_added", [7, 20, 57])  # partly filled, exactly full, wrapped twice
def test_cer_batches_always_hold_the_newest(n_added):
    torch.manual_seed(0)
    identifier = marked_identifier(1.0, "cer", n_added)  # capacity 20
    assert isinstance(identifier.buffer.sampler, CERSampler)
    newest = float(n_added - 1)
    oldest_kept = float(max(0, n_added - identifier.capacity))
    seen = set()
    for _ in range(300):
        batch = identifier.buffer.sample(4)["partner_action"].flatten()
        assert newest in batch.tolist()
        assert batch.min() >= oldest_kept  # overwritten samples never come back
        seen.update(batch.tolist())
    assert len(seen) == min(n_added, identifier.capacity)  # the rest is still sampled
    # Adding one more moves the guarantee to the new sample.
    identifier.add(torch.zeros(2), 1000.0)
    for _ in range(50):
        assert 1000.0 in identifier.buffer.sample(3)["partner_action"].flatten().tolist()


def test_uniform_sampler_misses_the_newest_sometimes():
    """The control for the CER test: without CER, small batches often miss the newest."""
    torch.manual_seed(0)
    identifier = marked_identifier(1.0, "uniform", 57)
    hits = sum(
        56.0 in identifier.buffer.sample(4)["partner_action"].flatten().tolist() for _ in range(300)
    )
    assert hits < 150


# ----- PER -----------------------------------------------------------------------------------
def test_per_prefers_high_priority_and_weights_in_unit_interval():
    torch.manual_seed(0)
    identifier = marked_identifier(5.0, "per", 100)
    sampler = identifier.buffer.sampler
    assert isinstance(sampler, ErrorPrioritizedSampler)
    high = torch.arange(0, 100, 10)  # 10 % of the samples
    priority = torch.full((100,), 0.01)
    priority[high] = 1.0
    identifier.buffer.update_priority(torch.arange(100), priority)
    drawn, info = identifier.buffer.sample(4000, return_info=True)
    marks = drawn["partner_action"].flatten().long()
    share_high = float(torch.isin(marks, high).float().mean())
    # p_i ~ priority^alpha: share 10 * 1 / (10 * 1 + 90 * 0.01^0.6) = 0.66.
    expected = 10 / (10 + 90 * 0.01**0.6)
    assert abs(share_high - expected) < 0.05
    weight = info["_weight"]
    assert weight.shape == (4000,)
    assert (weight > 0).all() and (weight <= 1).all()
    assert math.isclose(float(weight.max()), 1.0)
    # Rare (low-priority) samples get the large weights.
    is_high = torch.isin(marks, high)
    assert weight[~is_high].min() > weight[is_high].max()


def test_per_training_prioritises_poorly_predicted_samples():
    """train() sets priorities from the model's errors: outliers get drawn more often."""
    torch.manual_seed(0)
    params = PartnerParams(span_s=5.0, sampler="per", fraction=1.0, epochs=1, interval_steps=1000)
    identifier = PartnerIdentifier(2, DT, params)
    outliers = set(range(0, 100, 10))
    for i in range(100):
        identifier.add(torch.tensor([0.03 * i - 1.5, 0.0]), 4.0 if i in outliers else 0.0)
    for _ in range(3):
        identifier.train()
    drawn = identifier.buffer.sample(4000)
    is_outlier = drawn["partner_action"].flatten() > 2.0
    assert float(is_outlier.float().mean()) > 0.3  # 0.1 under uniform sampling


def test_new_samples_get_top_priority():
    identifier = marked_identifier(5.0, "per", 10)
    sampler = identifier.buffer.sampler
    identifier.buffer.update_priority(torch.arange(10), torch.full((10,), 3.0))
    identifier.add(torch.zeros(2), 99.0)
    assert sampler.priorities[10] == pytest.approx(sampler.priorities[:10].max())


# ----- disabled identification, span, recent ----------------------------------------------
def test_disabled_identification_predicts_zero_and_never_trains():
    identifier = PartnerIdentifier(2, DT, PartnerParams(enabled=False))
    assert identifier.optim is None
    assert list(identifier.model.parameters()) == []
    for i in range(100):
        identifier.add(torch.tensor([0.1 * i, 1.0]), 3.0)
    assert identifier.train() is None
    assert identifier.n_updates == 0
    x = torch.randn(16, 2) * 4
    assert torch.equal(identifier.predict(x), torch.zeros(16, 1))
    out = make_partner_model(2, PartnerParams(enabled=False))(TensorDict({"observation": x}, [16]))
    assert torch.equal(out["partner_action"], torch.zeros(16, 1))
    assert identifier.recent_error() == pytest.approx(9.0)


def test_enabled_identification_trains_on_schedule():
    torch.manual_seed(0)
    params = PartnerParams(interval_steps=5, fraction=0.1, minibatch=20, epochs=4)
    identifier = PartnerIdentifier(2, DT, params)
    for i in range(4):
        identifier.add(torch.tensor([0.1 * i, 0.0]), 1.0)
    assert identifier.n_updates == 0
    identifier.add(torch.zeros(2), 1.0)
    # 5 samples, at least one minibatch drawn: min(5, max(20, 0.5)) = 5 -> 1 minibatch x 4 epochs.
    assert identifier.n_updates == 4


@pytest.mark.parametrize("span_s", [1.0, 2.5])
def test_buffer_holds_only_the_last_span(span_s):
    identifier = marked_identifier(span_s, "uniform", 3 * round(span_s / DT) + 7)
    capacity = round(span_s / DT)
    assert identifier.capacity == capacity
    assert len(identifier.buffer) == capacity
    n = 3 * capacity + 7
    held = sorted(
        identifier.buffer.storage[torch.arange(capacity)]["partner_action"].flatten().tolist()
    )
    assert held == [float(i) for i in range(n - capacity, n)]
    recent = identifier.recent(5)["partner_action"].flatten().tolist()
    assert recent == [float(i) for i in range(n - 5, n)]  # oldest first
    assert identifier.recent(10 * capacity)["partner_action"].shape == (capacity, 1)


def test_recent_error_covers_the_error_window():
    params = PartnerParams(enabled=False, span_s=20.0, error_window_s=1.0)
    identifier = PartnerIdentifier(2, DT, params)
    assert identifier.error_window == 20
    for i in range(100):  # older samples have large targets, the last 20 are 1.0
        identifier.add(torch.zeros(2), 1.0 if i >= 80 else 10.0)
    assert identifier.recent_error() == pytest.approx(1.0)


@pytest.mark.parametrize(
    "key, value",
    [
        ("sampler", "prioritized"),
        ("lr", 0.0),
        ("span_s", 0.0),
        ("fraction", 0.0),
        ("fraction", 1.5),
        ("epochs", 0),
        ("minibatch", 0),
        ("interval_steps", 0),
        ("error_window_s", -1.0),
        ("per_alpha", -0.1),
    ],
)
def test_validate_names_the_key(key, value):
    with pytest.raises(ValueError, match=rf"partner\.{key} must be"):
        PartnerIdentifier(2, DT, PartnerParams(**{key: value}))


def test_loaded_identifier_continues_like_the_original():
    torch.manual_seed(0)
    a = PartnerIdentifier(2, DT, PartnerParams(sampler="uniform", interval_steps=1000))
    for i in range(40):
        a.add(torch.tensor([0.05 * i, 0.1]), math.sin(0.05 * i))
    a.train()
    b = PartnerIdentifier(2, DT, PartnerParams(sampler="uniform", interval_steps=1000))
    b.load_state_dict(a.state_dict())
    ptrs_a = {t.data_ptr() for s in a.optim.state.values() for t in s.values()}
    ptrs_b = {t.data_ptr() for s in b.optim.state.values() for t in s.values()}
    assert ptrs_a and not ptrs_a & ptrs_b  # no shared Adam moments
    for i in range(40):
        b.add(torch.tensor([0.05 * i, 0.1]), math.sin(0.05 * i))
    x = torch.randn(8, 2)
    torch.manual_seed(1)
    a.train()
    torch.manual_seed(1)
    b.train()
    assert torch.equal(a.predict(x), b.predict(x))
