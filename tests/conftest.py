import pytest

from palop.sim.gl import choose_backend

choose_backend()  # before anything imports MuJoCo


@pytest.fixture(scope="session")
def learned_run(tmp_path_factory):
    """A short agent run that trains two pairs, and a ground-truth set of the same scene."""
    pytest.importorskip("mujoco")
    pytest.importorskip("torch")
    from palop.agent import AgentConfig, run_agent
    from palop.agent.run import load_pairs
    from palop.evaluate.groundtruth import collect_gt

    root = tmp_path_factory.mktemp("learned")
    run = root / "run"
    summary = run_agent(AgentConfig(scene="bathroom_25", iterations=500), run,
                        load_pairs("faucet:toggled,toilet:is_open"), classifier="efficientnet-lite0-linear")
    gt = root / "gt"
    collect_gt("bathroom_25", gt, poses=300, seed=11)
    return run, gt, summary
