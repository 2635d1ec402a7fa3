"""Controllers: the information boundary, acting, learning schedules, checkpoints.

Each controller is built from its own plain parameters. The boundary check
walks every object a controller can reach (instance dicts, containers,
nn.Module internals, closures) and asserts that no other controller, no
real env, and no tensor or module of another controller is among them.
"""

from __future__ import annotations

import collections
import enum
import math
import types

import numpy as np
import pytest
import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import ReplayBuffer

from agents.controllers import (
    BaselineController,
    BaselineParams,
    PALController,
    RealStep,
    ScriptedController,
)
from agents.ddpg import DDPGParams
from agents.imagination import ImaginationParams
from agents.partner import PartnerParams
from agents.scripted import ScriptedParams, make_law
from pal_zoo import shared_pendulum_v0
from pal_zoo.dynamics import PendulumDynamics
from pal_zoo.rewards import make_reward

torch.set_num_threads(1)

DT = 0.05
LIMIT = 5.0


# ----- builders from plain params --------------------------------------------------------------
def small_imagination(**kw) -> ImaginationParams:
    base = dict(
        n_envs=4, episode_steps=20, round_interval_s=0.1, steps_per_round=10, updates_per_round=5
    )
    return ImaginationParams(**{**base, **kw})


def make_pal(seed=0, enabled=True, ddpg=None, imagination=None, partner=None) -> PALController:
    torch.manual_seed(seed)
    return PALController(
        DT,
        PendulumDynamics(preset="paper"),
        make_reward("cooperative"),
        LIMIT,
        LIMIT,
        ddpg or DDPGParams(warmup=100, batch_size=16),
        partner or PartnerParams(enabled=enabled, span_s=5.0),
        imagination or small_imagination(),
        seed=seed,
    )


def make_baseline(seed=0, **ddpg) -> BaselineController:
    torch.manual_seed(seed)
    params = DDPGParams(**{"warmup": 10, "batch_size": 8, **ddpg})
    return BaselineController(
        3, DT, LIMIT, params, BaselineParams(update_interval_s=0.1, updates_per_round=3)
    )


def make_scripted(**kw) -> ScriptedController:
    return ScriptedController(DT, LIMIT, PendulumDynamics(preset="paper"), ScriptedParams(**kw))


def real_steps(n: int, seed: int = 0, obs_dim: int = 2):
    """RealSteps of a real rollout: agent_0 random controls, agent_1 tanh_feedback."""
    env = shared_pendulum_v0.parallel_env(n_agents=2, observe_partner_action=obs_dim == 3)
    law = make_law(ScriptedParams(law="tanh_feedback"), LIMIT, env.dynamics)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        p = obs["agent_1"]
        actions = {
            "agent_0": np.array([rng.uniform(-LIMIT, LIMIT)]),
            "agent_1": np.array([law(k * DT, float(p[0]), float(p[1]))]),
        }
        nxt, rew, _, _, infos = env.step(actions)
        applied = infos["agent_0"]["applied_controls"]
        out.append(
            RealStep(
                observation=obs["agent_0"],
                action=float(applied[0]),
                partner_action=float(applied[1]),
                reward=float(rew["agent_0"]),
                next_observation=nxt["agent_0"],
                time_s=(k + 1) * DT,
            )
        )
        obs = nxt
    return out


def probe_observations(n=64, seed=0, dim=2) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    obs = np.stack((rng.uniform(-math.pi, math.pi, n), rng.uniform(-15, 15, n)), -1)
    if dim == 3:
        obs = np.concatenate((obs, rng.uniform(-LIMIT, LIMIT, (n, 1))), -1)
    return list(obs.astype(np.float32))


# ----- the information boundary ----------------------------------------------------------------
ATOMS = (
    int,
    float,
    complex,
    str,
    bytes,
    bool,
    type(None),
    torch.dtype,
    torch.device,
    enum.Enum,
    np.generic,
    range,
    slice,
    type(Ellipsis),
    type,
    types.ModuleType,
    types.BuiltinFunctionType,
)


def reachable(root) -> dict[int, tuple[object, str]]:
    """Every object reachable from ``root``: id -> (object, a path to it). Tensors are leaves."""
    seen: dict[int, tuple[object, str]] = {}
    stack = [(root, "root")]
    while stack:
        obj, path = stack.pop()
        if isinstance(obj, ATOMS) or id(obj) in seen:
            continue
        seen[id(obj)] = (obj, path)
        if isinstance(obj, (torch.Tensor, np.ndarray)):
            continue  # not into tensors (their storage is compared separately)
        kids: list[tuple[object, str]] = []
        if isinstance(obj, dict):
            kids += [(k, f"{path}<key>") for k in obj]
            kids += [(v, f"{path}[{k!r}]") for k, v in obj.items()]
        elif isinstance(obj, (list, tuple, set, frozenset, collections.deque)):
            kids += [(v, f"{path}[{i}]") for i, v in enumerate(obj)]
        elif isinstance(obj, types.FunctionType):
            cells = obj.__closure__ or ()
            kids += [(c.cell_contents, f"{path}<closure {i}>") for i, c in enumerate(cells)]
            kids += [(obj.__defaults__, f"{path}<defaults>")]
        elif isinstance(obj, types.MethodType):
            kids += [(obj.__self__, f"{path}.__self__"), (obj.__func__, f"{path}.__func__")]
        d = getattr(obj, "__dict__", None)
        if isinstance(d, dict):  # nn.Module: _parameters, _buffers, _modules, hooks live here
            kids += [(v, f"{path}.{k}") for k, v in d.items()]
        for cls in type(obj).__mro__:
            slots = getattr(cls, "__slots__", ())
            for s in (slots,) if isinstance(slots, str) else slots:
                if s not in ("__dict__", "__weakref__") and hasattr(obj, s):
                    kids.append((getattr(obj, s), f"{path}.{s}"))
        stack.extend(kids)
    return seen


def storages(objs) -> set[int]:
    return {
        o.untyped_storage().data_ptr()
        for o, _ in objs
        if isinstance(o, torch.Tensor) and o.numel() > 0
    }


PRIVATE = (torch.Tensor, nn.Module, TensorDictBase, ReplayBuffer, torch.optim.Optimizer)


def test_walker_finds_hidden_references():
    """The walk is not blind: references in closures, dicts and module internals are found."""
    target = make_scripted()
    pal = make_pal()
    hidden = {"a": [lambda: target]}
    assert id(target) in reachable(hidden)
    assert id(pal.learner.actor.module) in reachable(pal)  # through nn.Module internals
    some_param = next(pal.identifier.model.parameters())
    assert id(some_param) in reachable(pal)
    pal.learner.actor.module.leak = target  # an nn.Module attribute
    assert id(target) in reachable(pal)


def test_controllers_hold_no_reference_to_each_other_or_the_env():
    env = shared_pendulum_v0.parallel_env(n_agents=2)
    env.reset(seed=0)
    controllers = {
        "pal_0": make_pal(0),
        "pal_1": make_pal(1),
        "oblivious": make_pal(2, enabled=False),
        "baseline_0": make_baseline(3),
        "baseline_1": make_baseline(4),
        "scripted_0": make_scripted(law="tanh_feedback"),
        "scripted_1": make_scripted(law="switching", switch_time_s=1.0),
    }
    # Use them a little first: acting and learning must not create links either.
    steps = real_steps(30)
    for name, c in controllers.items():
        for s in steps:
            obs = s.observation if not name.startswith("baseline") else np.append(s.observation, 0)
            c.act(obs)
            c.observe(s if not name.startswith("baseline") else _with_obs3(s))
    forbidden = {id(c): name for name, c in controllers.items()}
    forbidden[id(env)] = "env"
    forbidden[id(env.dynamics)] = "env.dynamics"
    graphs = {name: reachable(c) for name, c in controllers.items()}
    for name, graph in graphs.items():
        assert len(graph) >= (4 if name.startswith("scripted") else 200), "walk too shallow"
        for oid, other in forbidden.items():
            if other == name:
                continue
            assert oid not in graph, f"{name} reaches {other} via {graph[oid][1]}"
    names = list(graphs)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            shared = [
                graphs[a][k]
                for k in set(graphs[a]) & set(graphs[b])
                if isinstance(graphs[a][k][0], PRIVATE)
            ]
            assert not shared, f"{a} and {b} share {[p for _, p in shared][:5]}"
            common = storages(graphs[a].values()) & storages(graphs[b].values())
            assert not common, f"{a} and {b} share tensor storage"


def _with_obs3(s: RealStep) -> RealStep:
    return RealStep(
        observation=np.append(s.observation, 0.0).astype(np.float32),
        action=s.action,
        partner_action=s.partner_action,
        reward=s.reward,
        next_observation=np.append(s.next_observation, s.partner_action).astype(np.float32),
        time_s=s.time_s,
    )


# ----- PAL -----------------------------------------------------------------------------------
def test_pal_act_is_deterministic_and_within_limits():
    pal = make_pal(0)
    for s in real_steps(40):  # learn a little first
        pal.observe(s)
    assert pal.learner.n_updates > 0
    for obs in probe_observations():
        a = pal.act(obs)
        assert isinstance(a, float)
        assert -LIMIT <= a <= LIMIT
        assert pal.act(obs.copy()) == a  # no exploration noise in reality
        assert a == float(pal.learner.act(torch.as_tensor(obs)))
    # A linear actor output far outside the range is clipped, not passed on.
    last_bias = list(pal.learner.loss.actor_network_params.values(True, True))[-1]
    with torch.no_grad():
        last_bias.fill_(-50.0)
    assert pal.act(np.array([0.3, 1.0], np.float32)) == -LIMIT


def test_pal_rounds_follow_the_schedule():
    """Every round_interval (2 real steps): steps_per_round x n_envs imagined transitions,
    updates_per_round updates once the buffer holds warmup transitions."""
    pal = make_pal(0)
    p = pal.imagination
    per_round = p.steps_per_round * p.n_envs  # 40
    assert pal.round_interval == 2
    steps = iter(real_steps(20))
    history = []
    for r in range(1, 7):
        pal.observe(next(steps))
        assert len(pal.learner.replay_buffer) == (r - 1) * per_round  # not a round step
        pal.observe(next(steps))
        history.append((len(pal.learner.replay_buffer), pal.learner.n_updates))
        assert pal.imagined_steps == r * per_round
    sizes, updates = zip(*history)
    assert list(sizes) == [per_round * r for r in range(1, 7)]
    # Warm-up 100: rounds 1-2 (40, 80 transitions) learn nothing; round 3 starts mid-round.
    assert updates[0] == updates[1] == 0
    assert 0 < updates[2] < p.updates_per_round
    assert [b - a for a, b in zip(updates[2:], updates[3:])] == [p.updates_per_round] * 3
    assert len(pal.identifier.buffer) == 12  # one identification sample per real step
    assert pal.identifier.n_updates > 0
    metrics = pal.log_metrics()
    assert set(metrics) == set(pal.metric_names)
    assert metrics["updates"] == updates[-1]


def test_pal_buffer_holds_the_imagination_span():
    imagination = small_imagination(buffer_span_s=0.2, steps_per_round=5, updates_per_round=0)
    pal = make_pal(0, imagination=imagination)
    assert pal.learner.replay_buffer.storage.max_size == 2 * 5 * 4  # 0.2 s / 0.1 s rounds
    for s in real_steps(12):
        pal.observe(s)
    assert len(pal.learner.replay_buffer) == 40
    assert pal.learner.n_updates == 0


def test_pal_imagines_with_its_current_partner_model():
    pal = make_pal(0)
    for s in real_steps(60):
        pal.observe(s)
    states = torch.tensor([[0.5, 1.0], [-2.0, 3.0], [3.0, -1.0]])
    td = pal.imagined_env.start_from(torch.cat((states, states[:1])))
    td["action"] = torch.zeros(4, 1)
    nxt = pal.imagined_env.step(td)["next", "observation"][:3]
    partner = pal.identifier.predict(states).clamp(-LIMIT, LIMIT)
    assert partner.abs().max() > 1e-3  # the identified model is not the zero init any more
    expect = PendulumDynamics().step(states, torch.cat((torch.zeros(3, 1), partner), -1))
    torch.testing.assert_close(nxt[:, 1], expect[:, 1])


def test_pal_state_dict_round_trip():
    a = make_pal(0)
    for s in real_steps(30):
        a.observe(s)
    assert a.learner.n_updates > 0
    b = make_pal(1)
    probes = probe_observations(32, seed=1)
    assert [a.act(o) for o in probes] != [b.act(o) for o in probes]
    b.load_state_dict(a.state_dict())
    assert [a.act(o) for o in probes] == [b.act(o) for o in probes]
    x = torch.as_tensor(np.stack(probes)[:, :2])
    assert torch.equal(a.identifier.predict(x), b.identifier.predict(x))
    assert b.learner.n_updates == a.learner.n_updates
    # Loading copies: the two controllers share no tensor afterwards (optimiser state included).
    assert not storages(reachable(a).values()) & storages(reachable(b).values())


def test_oblivious_predicts_zero_and_imagines_without_partner():
    pal = make_pal(0, enabled=False)
    assert pal.kind == "oblivious" and make_pal(0).kind == "pal"
    for s in real_steps(20):
        pal.observe(s)
    assert pal.identifier.n_updates == 0
    x = torch.randn(16, 2) * 3
    assert torch.equal(pal.identifier.predict(x), torch.zeros(16, 1))
    td = pal.imagined_env.start_from(x[:4])
    td["action"] = torch.zeros(4, 1)
    nxt = pal.imagined_env.step(td)["next", "observation"]
    expect = PendulumDynamics().step(x[:4], torch.zeros(4, 2))
    torch.testing.assert_close(nxt[:, 1], expect[:, 1])
    assert math.isfinite(pal.log_metrics()["partner_error"])  # error of predicting zero


def test_pal_reality_starts_come_from_identification_buffer():
    pal = make_pal(0, imagination=small_imagination(reality_start_fraction=1.0))
    steps = real_steps(4)
    for s in steps:
        pal.observe(s)
    real = torch.as_tensor(np.stack([s.observation for s in steps]))
    starts = pal.imagined_env.sample_start_states(50)
    assert (starts.unsqueeze(1) == real.unsqueeze(0)).all(-1).any(1).all()


def test_pal_rejects_round_interval_not_a_multiple_of_dt():
    with pytest.raises(ValueError, match="round_interval_s"):
        make_pal(0, imagination=small_imagination(round_interval_s=0.07))


# ----- baseline ------------------------------------------------------------------------------
def test_baseline_explores_within_limits():
    c = make_baseline(0, ou_sigma=2.0)
    obs = np.array([0.5, -1.0, 2.0], np.float32)
    actions = [c.act(obs) for _ in range(200)]
    assert all(-LIMIT <= a <= LIMIT for a in actions)
    assert np.std(actions) > 0.5  # the same observation, different actions: exploration
    assert len(set(actions)) > 150
    # Without noise it would be the deterministic actor.
    quiet = make_baseline(0, noise="none")
    assert len({quiet.act(obs) for _ in range(20)}) == 1


def test_baseline_learns_on_its_update_interval():
    c = make_baseline(0)
    assert c.interval == 2
    steps = [_with_obs3(s) for s in real_steps(20)]
    updates = []
    for s in steps:
        c.act(s.observation)
        c.observe(s)
        updates.append(c.learner.n_updates)
    assert len(c.learner.replay_buffer) == 20
    # Warm-up 10: nothing before step 10; then 3 updates every second step.
    assert updates[:9] == [0] * 9
    assert updates[9:] == [3, 3, 6, 6, 9, 9, 12, 12, 15, 15, 18]
    stored = c.learner.replay_buffer.storage[torch.arange(20)]
    np.testing.assert_allclose(stored["observation"][4].numpy(), steps[4].observation)
    assert stored["action"][4].item() == pytest.approx(steps[4].action)
    assert stored["next", "reward"][4].item() == pytest.approx(steps[4].reward)
    assert not stored["next", "terminated"].any()
    assert set(c.log_metrics()) == set(c.metric_names)


def test_baseline_state_dict_round_trip():
    a = make_baseline(0, noise="none")
    for s in real_steps(20):
        a.observe(_with_obs3(s))
    b = make_baseline(1, noise="none")
    probes = probe_observations(16, dim=3)
    b.load_state_dict(a.state_dict())
    assert [a.act(o) for o in probes] == [b.act(o) for o in probes]


# ----- scripted ------------------------------------------------------------------------------
def test_scripted_follows_its_law_in_real_time():
    c = make_scripted(
        law="switching",
        first="tanh_feedback",
        second="tanh_feedback",
        second_gain_phi=-2.0,
        switch_time_s=1.0,
    )
    obs = np.array([math.pi / 2, 0.0], np.float32)
    first, second = -5 * math.tanh(2.0), 5 * math.tanh(2.0)
    steps = real_steps(25)
    for k, s in enumerate(steps):
        expected = first if k < 20 else second  # t = k * dt; the switch at 1.0 s = step 20
        assert c.act(obs) == pytest.approx(expected, rel=1e-6), k
        c.observe(s)
    state = c.state_dict()
    fresh = make_scripted(law="switching", second="tanh_feedback", switch_time_s=1.0)
    assert fresh.act(obs) == pytest.approx(first, rel=1e-6)
    fresh.load_state_dict(state)
    assert fresh.act(obs) == pytest.approx(second, rel=1e-6)


def test_scripted_matches_make_law():
    params = ScriptedParams(law="blending", blend_period_s=2.0)
    c = ScriptedController(DT, LIMIT, PendulumDynamics(), params)
    f = make_law(params, LIMIT, PendulumDynamics())
    for k, s in enumerate(real_steps(40)):
        o = s.observation
        assert c.act(o) == f(k * DT, float(o[0]), float(o[1]))
        c.observe(s)


def test_controllers_in_a_real_loop():
    """A PAL beside a scripted partner for 2 s of reality, through the Controller interface."""
    env = shared_pendulum_v0.parallel_env(n_agents=2)
    ctrl = {"agent_0": make_pal(0), "agent_1": make_scripted(law="tanh_feedback")}
    obs, _ = env.reset(seed=0)
    for k in range(40):
        actions = {a: np.array([c.act(obs[a])], np.float32) for a, c in ctrl.items()}
        nxt, rew, _, _, infos = env.step(actions)
        applied = infos["agent_0"]["applied_controls"]
        for i, (a, c) in enumerate(ctrl.items()):
            c.observe(
                RealStep(
                    obs[a], float(applied[i]), float(applied[1 - i]), rew[a], nxt[a], (k + 1) * DT
                )
            )
        obs = nxt
    pal = ctrl["agent_0"]
    assert len(pal.identifier.buffer) == 40
    assert pal.learner.n_updates > 0
    assert math.isfinite(pal.log_metrics()["partner_error"])


def test_pal_imagined_exploration_is_one_ou_process_per_episode():
    """The OU state travels with the imagined envs: noise correlated step to step
    (lag-1 about 1 - theta = 0.85), restarted (zero previous noise) at episode starts."""
    imagination = small_imagination(
        n_envs=4, episode_steps=20, steps_per_round=10, updates_per_round=0
    )
    pal = make_pal(0, imagination=imagination)
    for s in real_steps(40):  # 20 rounds x 10 steps = 10 episodes of 20 steps per env
        pal.observe(s)
    data = pal.learner.replay_buffer.storage[torch.arange(len(pal.learner.replay_buffer))]
    steps, envs = 200, 4
    assert data.batch_size == (steps * envs,)
    action = data["action"].reshape(steps, envs)
    deterministic = pal.learner.act(data["observation"]).reshape(steps, envs)
    noise = (action - deterministic).numpy()
    assert np.abs(action.numpy()).max() <= LIMIT
    within = np.arange(steps - 1) % 20 != 19  # consecutive steps of one episode
    x, y = noise[:-1][within].ravel(), noise[1:][within].ravel()
    lag1 = float(np.corrcoef(x, y)[0, 1])
    assert 0.75 < lag1 < 0.92, lag1
    starts = noise[::20].ravel()  # first step of each episode: one innovation, std sigma
    late = noise.reshape(10, 20, envs)[:, 10:]  # steps 10-19: near the stationary std 0.57
    assert np.std(starts) < 0.4 < 0.45 < np.std(late)
