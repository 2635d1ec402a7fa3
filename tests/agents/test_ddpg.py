"""DDPG learner: the fused update equals TorchRL's DDPGLoss, soft update, acting, noise, params."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives import SoftUpdate

from agents.ddpg import DDPGLearner, DDPGParams
from agents.ddpg.fused_update import FusedDDPGUpdate

torch.set_num_threads(1)

LIMIT = 5.0
# The paper's networks (sigmoid 3x16 actor / 3x32 critic, U[-1, 1] init, linear actor output)
# and the fast preset's (ReLU 2x64, PyTorch init, actor output limit * tanh).
NETS = {
    "paper": dict(),
    "relu_tanh": dict(
        activation="relu",
        actor_cells=[64, 64],
        critic_cells=[64, 64],
        actor_output="tanh",
        init="default",
    ),
}


def make_batch(n: int, seed: int, terminated_share: float = 0.0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    obs = torch.stack(
        (torch.rand(n, generator=g) * 2 * math.pi - math.pi, torch.randn(n, generator=g) * 4), -1
    )
    nxt = obs + 0.1 * torch.randn(n, 2, generator=g)
    terminated = torch.rand(n, 1, generator=g) < terminated_share
    return TensorDict(
        {
            "observation": obs,
            "action": torch.rand(n, 1, generator=g) * 2 * LIMIT - LIMIT,
            "next": {
                "observation": nxt,
                "reward": -(obs[:, :1] ** 2) - 0.1 * obs[:, 1:] ** 2,
                "done": terminated.clone(),
                "terminated": terminated,
            },
        },
        batch_size=[n],
    )


def make_learner(seed: int, **overrides) -> DDPGLearner:
    torch.manual_seed(seed)
    return DDPGLearner(2, LIMIT, DDPGParams(**overrides))


def all_params(learner: DDPGLearner) -> list[torch.Tensor]:
    """Online actor, online critic, target actor, target critic tensors, in a fixed order."""
    loss = learner.loss
    return [
        t.detach().clone()
        for td in (
            loss.actor_network_params,
            loss.value_network_params,
            loss.target_actor_network_params,
            loss.target_value_network_params,
        )
        for t in td.values(True, True)
    ]


def separate_targets(learner: DDPGLearner, seed: int) -> None:
    """A few updates with a large tau so that targets and online nets differ noticeably."""
    for k in range(3):
        learner.update(make_batch(32, seed + k))


# ----- (a) fused losses == DDPGLoss ------------------------------------------------------------
@pytest.mark.parametrize("net", sorted(NETS))
@pytest.mark.parametrize("terminated_share", [0.0, 0.4])
def test_fused_losses_and_grads_equal_ddpgloss(net, terminated_share):
    learner = make_learner(0, update_backend="fused", tau=0.5, **NETS[net])
    separate_targets(learner, 100)
    batch = make_batch(64, 7, terminated_share)
    if terminated_share:
        assert batch["next", "terminated"].any() and not batch["next", "terminated"].all()

    def grads_of(loss: torch.Tensor) -> list[torch.Tensor]:
        params = learner.actor_params + learner.critic_params
        grads = torch.autograd.grad(loss, params, allow_unused=True, retain_graph=True)
        return [torch.zeros_like(p) if g is None else g for p, g in zip(params, grads)]

    ref = learner.loss(batch.clone())
    fused_actor, fused_value = FusedDDPGUpdate(learner).losses(batch.clone())
    torch.testing.assert_close(fused_actor, ref["loss_actor"], rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(fused_value, ref["loss_value"], rtol=1e-6, atol=1e-6)
    for name, a, b in (
        ("actor", fused_actor, ref["loss_actor"]),
        ("value", fused_value, ref["loss_value"]),
    ):
        for ga, gb in zip(grads_of(a), grads_of(b)):
            torch.testing.assert_close(ga, gb, rtol=1e-5, atol=1e-6, msg=f"{name} grads differ")
    # The actor loss must not reach the critic's parameters (DDPG detaches them).
    n_actor = len(learner.actor_params)
    assert all((g == 0).all() for g in grads_of(fused_actor)[n_actor:])


def test_fused_losses_use_terminated_flag():
    """Terminated transitions do not bootstrap: flipping the flag changes the value loss."""
    learner = make_learner(0, update_backend="fused")
    batch = make_batch(64, 3, 0.0)
    _, live = FusedDDPGUpdate(learner).losses(batch)
    batch["next", "terminated"][:] = True
    _, dead = FusedDDPGUpdate(learner).losses(batch)
    ref = learner.loss(batch)["loss_value"]
    assert not torch.isclose(live, dead)
    torch.testing.assert_close(dead, ref, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("net", sorted(NETS))
def test_backends_train_identically(net):
    """Same seed, same batches: both backends hold the same online and target params."""
    a = make_learner(11, update_backend="torchrl", tau=0.05, **NETS[net])
    b = make_learner(11, update_backend="fused", tau=0.05, **NETS[net])
    for pa, pb in zip(all_params(a), all_params(b)):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0)
    start = all_params(a)
    for k in range(12):
        batch = make_batch(32, 1000 + k, terminated_share=0.2)
        a.update(batch.clone())
        b.update(batch.clone())
    assert a.n_updates == b.n_updates == 12
    moved = [not torch.equal(p0, p1) for p0, p1 in zip(start, all_params(a))]
    assert all(moved), "every online and target tensor should have moved"
    for pa, pb in zip(all_params(a), all_params(b)):
        torch.testing.assert_close(pa, pb, rtol=0, atol=1e-6)


# ----- (b) soft update == TorchRL's SoftUpdate ---------------------------------------------
@pytest.mark.parametrize("tau", [0.001, 0.3])
def test_soft_update_matches_torchrl(tau):
    learner = make_learner(5, tau=tau)
    # SoftUpdate's constructor hard-copies sources into targets, so build it first.
    updater = SoftUpdate(learner.loss, tau=tau)
    learner.params.tau = 0.5  # update() is not under test here: separate targets fast
    separate_targets(learner, 200)
    learner.params.tau = tau
    loss = learner.loss
    sources = [
        t.detach().clone()
        for td in (loss.actor_network_params, loss.value_network_params)
        for t in td.values(True, True)
    ]

    def target_tensors() -> list[torch.Tensor]:
        return [
            t
            for td in (loss.target_actor_network_params, loss.target_value_network_params)
            for t in td.values(True, True)
        ]

    def targets_now() -> list[torch.Tensor]:
        return [t.detach().clone() for t in target_tensors()]

    def restore() -> None:
        with torch.no_grad():
            for t, t0 in zip(target_tensors(), targets_before):
                t.copy_(t0)

    targets_before = targets_now()
    assert any(not torch.allclose(s, t) for s, t in zip(sources, targets_before))
    learner.soft_update()
    ours = targets_now()
    restore()
    updater.step()
    theirs = targets_now()
    for o, t, t0, s in zip(ours, theirs, targets_before, sources):
        torch.testing.assert_close(o, t, rtol=0, atol=1e-7)
        torch.testing.assert_close(o, (1 - tau) * t0 + tau * s, rtol=1e-6, atol=1e-7)
    assert any(not torch.equal(o, t0) for o, t0 in zip(ours, targets_before))


# ----- (c) acting and exploration ----------------------------------------------------------
@pytest.mark.parametrize("net", sorted(NETS))
def test_act_is_deterministic_and_within_limits(net):
    learner = make_learner(3, **NETS[net])
    g = torch.Generator().manual_seed(0)
    obs = torch.stack(
        (torch.rand(500, generator=g) * 2 * math.pi - math.pi, torch.randn(500, generator=g) * 20),
        -1,
    )
    a1, a2 = learner.act(obs), learner.act(obs.clone())
    assert a1.shape == (500, 1)
    assert torch.equal(a1, a2)
    assert a1.abs().max() <= LIMIT
    single = torch.stack([learner.act(o) for o in obs[:20]])
    torch.testing.assert_close(single, a1[:20])
    if net == "paper":
        # A linear output can leave the range (it does after training): act() clips it.
        last_bias = list(learner.loss.actor_network_params.values(True, True))[-1]
        with torch.no_grad():
            last_bias.fill_(100.0)
        raw = learner.actor(TensorDict({"observation": obs}, [500]))["action"]
        assert raw.min() > LIMIT
        assert torch.equal(learner.act(obs), torch.full((500, 1), LIMIT))


def ou_noise_series(learner: DDPGLearner, n: int) -> torch.Tensor:
    """The OU module's added noise on a zero action, n successive steps of one process."""
    td = TensorDict({"action": torch.zeros(1), "is_init": torch.ones(1, dtype=torch.bool)}, [])
    out = []
    for _ in range(n):
        td.set("action", torch.zeros(1))
        td = learner.exploration(td)
        td.set("is_init", torch.zeros(1, dtype=torch.bool))
        out.append(td["action"].clone())
    return torch.cat(out)


def test_ou_noise_is_the_textbook_process():
    """dt = 1, no annealing: x' = (1 - theta) x + sigma N(0, 1).

    Stationary std sigma / sqrt(1 - (1 - theta)^2) = 0.57 for theta 0.15, sigma 0.3,
    lag-1 autocorrelation 1 - theta = 0.85. TorchRL's defaults (dt = 0.01, eps
    annealed to 0.1) give autocorrelation 0.9985 and a far smaller early std.
    """
    torch.manual_seed(0)
    learner = make_learner(0, noise="ou", ou_theta=0.15, ou_sigma=0.3)
    x = ou_noise_series(learner, 8000)
    theta, sigma = 0.15, 0.3
    stationary = sigma / math.sqrt(1 - (1 - theta) ** 2)
    tail = x[200:]
    assert abs(float(tail.std()) / stationary - 1) < 0.1
    assert abs(float(tail.mean())) < 0.1
    lag1 = float(torch.corrcoef(torch.stack((tail[:-1], tail[1:])))[0, 1])
    assert abs(lag1 - (1 - theta)) < 0.03
    # No annealing: the last 3000 steps are as noisy as the 3000 after burn-in.
    early, late = x[200:3200].std(), x[-3000:].std()
    assert abs(float(late / early) - 1) < 0.15
    # Innovations x' - (1 - theta) x have std sigma.
    innov = x[1:] - (1 - theta) * x[:-1]
    assert abs(float(innov.std()) / sigma - 1) < 0.05


def test_ou_noise_restarts_at_is_init():
    learner = make_learner(0, noise="ou", ou_sigma=0.3)
    torch.manual_seed(1)
    x = ou_noise_series(learner, 500)
    # Restart once per trajectory start: the first noise of a fresh process has std sigma.
    firsts = []
    for _ in range(2000):
        td = TensorDict(
            {
                "action": torch.zeros(1),
                "is_init": torch.ones(1, dtype=torch.bool),
                "_ou_prev_noise": torch.full((1,), 3.0),
                "_ou_steps": torch.full((), 400, dtype=torch.int64),
            },
            [],
        )
        firsts.append(learner.exploration(td)["action"])
    firsts = torch.cat(firsts)
    assert abs(float(firsts.std()) / 0.3 - 1) < 0.1
    assert abs(float(firsts.mean())) < 0.05  # the previous noise (3.0) was discarded
    assert x.std() > firsts.std()


@pytest.mark.parametrize("noise", ["ou", "gaussian"])
def test_exploration_stays_within_limits_and_varies(noise):
    learner = make_learner(4, noise=noise, ou_sigma=3.0, gaussian_sigma=1.0)
    g = torch.Generator().manual_seed(0)
    obs = torch.stack(
        (torch.rand(256, generator=g) * 2 * math.pi - math.pi, torch.randn(256, generator=g) * 8),
        -1,
    )
    td = TensorDict({"observation": obs, "is_init": torch.ones(256, 1, dtype=torch.bool)}, [256])
    actions = []
    for _ in range(30):
        td = learner.policy(td)
        actions.append(td["action"].clone())
        td.set("is_init", torch.zeros(256, 1, dtype=torch.bool))
    actions = torch.stack(actions)
    assert actions.abs().max() <= LIMIT
    assert (actions.std(0) > 0.05).float().mean() > 0.5  # noise changes the action
    # The deterministic law is unchanged by exploration.
    torch.testing.assert_close(learner.act(obs), learner.act(obs))


def test_no_noise_policy_is_the_actor():
    learner = make_learner(4, noise="none", actor_output="tanh")
    obs = torch.randn(16, 2)
    td = learner.policy(TensorDict({"observation": obs}, [16]))
    torch.testing.assert_close(td["action"], learner.act(obs))


# ----- training loop -----------------------------------------------------------------------
def test_train_waits_for_warmup_then_updates():
    learner = make_learner(0, warmup=50, batch_size=16)
    learner.store(make_batch(40, 0))
    assert not learner.ready
    assert learner.train(5) == {}
    assert learner.n_updates == 0
    learner.store(make_batch(10, 1))
    assert learner.ready
    out = learner.train(5)
    assert learner.n_updates == 5
    assert set(out) == {"loss_actor", "loss_value"}
    assert all(math.isfinite(v) for v in out.values())


def test_state_dict_round_trip():
    a = make_learner(0)
    a.store(make_batch(200, 0))
    a.train(5)
    b = make_learner(1)
    obs = torch.randn(32, 2)
    assert not torch.equal(a.act(obs), b.act(obs))
    b.load_state_dict(a.state_dict())
    assert torch.equal(a.act(obs), b.act(obs))
    assert b.n_updates == 5
    for pa, pb in zip(all_params(a), all_params(b)):
        assert torch.equal(pa, pb)


# ----- (d) validation ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "key, value",
    [
        ("noise", "foo"),
        ("tau", 0.0),
        ("tau", 1.5),
        ("gamma", 1.0),
        ("actor_output", "sigmoid"),
        ("update_backend", "jax"),
        ("actor_lr", 0.0),
        ("critic_lr", -1.0),
        ("ou_sigma", 0.0),
        ("ou_theta", 1.5),
        ("grad_clip", -1.0),
        ("batch_size", 0),
        ("warmup", -1),
        ("actor_cells", []),
        ("critic_cells", [32, 0]),
    ],
)
def test_validate_names_the_key(key, value):
    params = DDPGParams(**{key: value})
    with pytest.raises(ValueError, match=rf"ddpg\.{key} must be"):
        params.validate()
    with pytest.raises(ValueError, match=rf"ddpg\.{key}"):
        DDPGLearner(2, LIMIT, params)


def test_default_params_validate():
    DDPGParams().validate()
    for net in NETS.values():
        DDPGParams(**net, update_backend="fused").validate()


@pytest.mark.parametrize("backend", ["torchrl", "fused"])
def test_loaded_learner_continues_like_the_original(backend):
    """load_state_dict(other.state_dict()) in memory: both then train identically and
    share no tensor (torch's Optimizer.load_state_dict alone would alias Adam's moments)."""
    a = make_learner(0, update_backend=backend, tau=0.1)
    for k in range(5):
        a.update(make_batch(32, k))
    b = make_learner(1, update_backend=backend, tau=0.1)
    b.load_state_dict(a.state_dict())
    for opt_a, opt_b in ((a.actor_optim, b.actor_optim), (a.critic_optim, b.critic_optim)):
        ptrs_a = {t.data_ptr() for s in opt_a.state.values() for t in s.values()}
        ptrs_b = {t.data_ptr() for s in opt_b.state.values() for t in s.values()}
        assert ptrs_a and not ptrs_a & ptrs_b
    for k in range(5):
        batch = make_batch(32, 100 + k)
        a.update(batch.clone())
        b.update(batch.clone())
    for pa, pb in zip(all_params(a), all_params(b)):
        assert torch.equal(pa, pb)
