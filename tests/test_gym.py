"""Both Gymnasium ids pass Gymnasium's own environment checker."""

import pytest

gymnasium = pytest.importorskip("gymnasium")

import palop.envs  # noqa: E402,F401  (registers the ids)
from gymnasium.utils.env_checker import check_env  # noqa: E402


def test_grid_id_passes_gymnasiums_checker():
    env = gymnasium.make("palop/Grid-v0", scene="grid_2")
    check_env(env.unwrapped, skip_render_check=False)
    obs, info = env.reset(seed=3)
    assert obs["rgb"].shape == (128, 128, 3) and "pose" in info
    names = env.unwrapped.action_names
    obs, r, term, trunc, info = env.step(names.index("MoveAhead"))
    assert r == 0.0 and not term and not trunc
    env.close()


def test_household_id_passes_gymnasiums_checker():
    pytest.importorskip("mujoco")
    from palop.sim.gl import choose_backend

    choose_backend()
    env = gymnasium.make("palop/Household-v0", scene="bathroom_25", width=96, height=96)
    check_env(env.unwrapped)
    assert "OpenObject" in env.unwrapped.action_names
    env.close()
