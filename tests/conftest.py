import pytest

from palop.sim.gl import choose_backend

choose_backend()  # before anything imports MuJoCo


@pytest.fixture(scope="session")
def learned_run(tmp_path_factory):
    """A short agent run that trains two pairs, and a ground-truth set of the same scene."""
    pytest.importorskip("mujoco")
    pytest.importorskip("torch")
    from helpers import run_config
    from palop.agent import run_agent
    from palop.evaluate.groundtruth import collect_gt

    root = tmp_path_factory.mktemp("learned")
    run = root / "run"
    summary = run_agent(run_config("bathroom_25", 500, "faucet:toggled,toilet:is_open",
                                   classifier="efficientnet-lite0-linear"), run)
    gt = root / "gt"
    collect_gt("bathroom_25", gt, poses=300, seed=11)
    return run, gt, summary
