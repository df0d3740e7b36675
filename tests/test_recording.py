"""An agent episode's rows come from its record alone, and match what the engine did step by step."""

import numpy as np
import pytest

from server.core.live import new_engine
from server.services.episodes import start_episode
from server.services.players import play_agent
from server.services.recording import agent_episode_rows, replay_steps
from vsearch_core.envs.specs import make_spec
from vsearch_core.policies import make_policy
from vsearch_core.replay import Replay


@pytest.mark.parametrize("env,agent,level", [("gaussian", "exhaustive", 5), ("terrain", "greedy", 11), ("gaussian", "random", 2)])
def test_agent_rows_equal_a_step_by_step_replay_through_the_engine(env, agent, level):
    spec = make_spec(env, (6, 6)) if agent == "random" else make_spec(env)
    replay = play_agent(spec, make_policy(agent, spec, seed=0), level, 0)
    episode, steps, row = agent_episode_rows(spec, replay, agent)
    engine = new_engine(spec, level)
    assert (episode.start_row, episode.start_col) == tuple(engine.start[0])
    assert episode.target_cells == engine.targets[0].tolist()
    for s in steps:
        result = engine.step(np.array([s["action"]], dtype=np.int64))
        assert [s["row"], s["col"]] == result.position[0].tolist()
        assert s["reward"] == pytest.approx(float(result.reward[0]))
        assert s["found_now"] == int(result.found_now[0]) and s["found"] == int(engine.found[0].sum())
        assert (s["terminated"], s["truncated"]) == (bool(result.terminated[0]), bool(result.truncated[0]))
    assert engine.done[0] and len(steps) == episode.step == row.steps
    assert episode.success == row.success == replay.success
    fresh, _ = start_episode(spec, level, kind="agent")
    assert fresh.shortest == episode.shortest == replay.shortest


def test_a_record_without_rewards_cannot_become_step_rows():
    replay = Replay(env="gaussian", grid=(10, 10), level=1, player="human", agent="p", actions=[0],
                    positions=[(1, 1), (0, 1)], found_steps=[], target_cells=[(5, 5)] * 3)
    with pytest.raises(ValueError, match="reward"):
        replay_steps("e", replay, None)
