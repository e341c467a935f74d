"""n-step returns (dqn.n_steps): the transitions stored for learning, and the discount of DQN's target."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Categorical

from agents.learner.config import DQNConfig
from agents.learner.dqn import NStepReturns, make_actor, make_loss
from agents.registry import train_config
from mjdrive.tasks.base import ObservationSpec

N, GAMMA, WORLDS = 3, 0.5, 2


def episodes(steps: int, terminated_at: dict, truncated_at: dict) -> TensorDict:
    """Collected data (WORLDS x steps) with observation 100 w + t, the final observation of step t
    100 w + t + 0.5, reward 1 + t + 10 w, and each world's episodes ending where given."""
    t = torch.arange(steps, dtype=torch.float32)
    w = torch.arange(WORLDS, dtype=torch.float32)[:, None]
    terminated = torch.zeros(WORLDS, steps, 1, dtype=torch.bool)
    truncated = torch.zeros(WORLDS, steps, 1, dtype=torch.bool)
    for world, at in terminated_at.items():
        terminated[world, at] = True
    for world, at in truncated_at.items():
        truncated[world, at] = True
    return TensorDict({
        "obs": (100 * w + t)[..., None], "action": torch.zeros(WORLDS, steps, dtype=torch.int64),
        "next": {"obs": (100 * w + t + 0.5)[..., None], "reward": (1 + t + 10 * w)[..., None],
                 "terminated": terminated, "truncated": truncated, "done": terminated | truncated},
    }, [WORLDS, steps])


def n_step_reference(data: TensorDict, w: int, t: int) -> dict:
    """Transition (w, t) by the textbook: rewards summed over up to N steps, stopping at the episode's end."""
    total, k = 0.0, 0
    while k < N:
        total += GAMMA**k * float(data["next", "reward"][w, t + k])
        k += 1
        if bool(data["next", "done"][w, t + k - 1]):
            break
    last = t + k - 1
    return {"obs": float(data["obs"][w, t]), "reward": total, "steps": k,
            "next_obs": float(data["next", "obs"][w, last]),
            "terminated": bool(data["next", "terminated"][w, last]), "done": bool(data["next", "done"][w, last])}


def as_rows(transitions: TensorDict) -> list[dict]:
    return [{"obs": float(x["obs"]), "reward": pytest.approx(float(x["next", "reward"])),
             "steps": int(x["steps_to_next_obs"]), "next_obs": float(x["next", "obs"]),
             "terminated": bool(x["next", "terminated"]), "done": bool(x["next", "done"])} for x in transitions]


def test_n_step_transitions_sum_the_rewards_up_to_an_episodes_end_and_carry_its_end_across_batches():
    """Batches of 2 steps, as the pixel runs collect: world 0 crashes at step 3 (then a new episode),
    world 1 is cut by the time limit at step 2. A transition whose window reaches the crash is
    terminal and looks at the crash's final observation, none looks past an episode's end, and the
    last N steps of a batch wait for the next one."""
    data = episodes(10, terminated_at={0: 3}, truncated_at={1: 2})
    returns = NStepReturns(N, GAMMA)
    stored = [returns(data[:, start:start + 2]) for start in range(0, 10, 2)]
    assert stored[0] is None  # 2 steps: none has its N steps yet
    got = [row for batch in stored[1:] for row in as_rows(batch)]
    ready = 10 - N  # steps 0-6 of each world
    expected = [n_step_reference(data, w, t) for start in range(0, ready, 2) for w in range(WORLDS)
                for t in range(start, min(start + 2, ready)) if t + N <= 10]
    assert sorted(got, key=lambda r: r["obs"]) == sorted(expected, key=lambda r: r["obs"])
    assert len(got) == WORLDS * ready
    by_obs = {row["obs"]: row for row in got}
    assert by_obs[1.0]["terminated"] and by_obs[1.0]["next_obs"] == 3.5 and by_obs[1.0]["steps"] == 3
    assert not by_obs[0.0]["terminated"] and by_obs[0.0]["next_obs"] == 2.5
    assert by_obs[101.0]["done"] and not by_obs[101.0]["terminated"] and by_obs[101.0]["steps"] == 2


def test_dqn_target_discounts_by_gamma_to_the_number_of_steps_taken():
    spec = ObservationSpec(("x",), (0.0,), (10.0,))
    config = DQNConfig(hidden=(8,), gamma=GAMMA)
    actor = make_actor([spec], ("obs",), Categorical(3), config)
    loss = make_loss(actor, Categorical(3), config, "dqn")
    batch = TensorDict({"obs": torch.tensor([[1.0], [2.0], [3.0]]), "action": torch.tensor([0, 1, 2]),
                        "steps_to_next_obs": torch.tensor([[3], [2], [1]]),
                        "next": {"obs": torch.tensor([[4.0], [5.0], [6.0]]), "reward": torch.tensor([[1.0], [2.0], [3.0]]),
                                 "terminated": torch.tensor([[False], [True], [False]]),
                                 "done": torch.tensor([[False], [True], [False]])}}, [3])
    target = loss.value_estimator.value_estimate(batch.clone(), target_params=loss.target_value_network_params)
    with torch.no_grad():
        best_next = actor(batch["next"].clone())["action_value"].max(-1).values
    expected = torch.tensor([1.0 + GAMMA**3 * best_next[0], 2.0, 3.0 + GAMMA * best_next[2]])
    assert torch.allclose(target.reshape(-1), expected, atol=1e-6)


def test_n_steps_is_checked_and_needs_one_collector_in_order():
    with pytest.raises(ValueError, match="dqn.n_steps"):
        train_config("pixels", {"dqn.n_steps": "0"})
    with pytest.raises(ValueError, match=r"dqn.n_steps \(3\) > 1 needs one collector"):
        train_config("pixels", {"dqn.n_steps": "3", "run.workers": "2"})
