"""Session-scoped datasets for the data-layer tests (each is written once per test session)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from lfd_torch.data import Demonstration, DemonstrationSet, synthetic_set

NATIVE_FPS = 20
NATIVE_LENGTHS = (12, 7, 9)
NATIVE_TASKS = ("pick the cube", "place the cube", "pick the cube")


@pytest.fixture(scope="session")
def demo_set() -> DemonstrationSet:
    """Synthetic episodes of different lengths with every field, two tasks and an extra feature."""
    base = synthetic_set(4, (20, 40), fps=50, seed=3, tasks=("insert the peg", "insert the gear"))
    demos = []
    for i, d in enumerate(base):
        g = torch.Generator().manual_seed(i)
        extras = {
            "observation.gripper": torch.rand(len(d), 2, generator=g),
            "contact_count": torch.randint(0, 4, (len(d),), generator=g),
        }
        demos.append(d.replace(extras=extras))
    return DemonstrationSet(demos, fps=base.fps, robot_type="panda")


@pytest.fixture(scope="session")
def exported_root(demo_set, tmp_path_factory):
    """``demo_set`` written by our exporter."""
    root = tmp_path_factory.mktemp("exported") / "peg"
    demo_set.to_lerobot(root, repo_id="local/peg")
    return root


def native_values(episode: int, frame: int) -> dict[str, np.ndarray]:
    """The values the lerobot-native dataset stores at (episode, frame)."""
    rng = np.random.default_rng(1000 * episode + frame)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    q *= np.sign(q[0])  # w > 0 on every frame: hemisphere-consistent for smooth data, fine here
    return {
        "observation.state": rng.normal(size=6).astype(np.float32),
        "observation.pose": np.concatenate([rng.normal(size=3), q]).astype(np.float32),
        "action": rng.normal(size=6).astype(np.float32),
        "next.reward": np.array([rng.normal()], dtype=np.float32),
        "next.done": np.array([frame == NATIVE_LENGTHS[episode] - 1]),
        "observation.images.cam": rng.integers(0, 255, size=(8, 8, 3), dtype=np.uint8),
    }


@pytest.fixture(scope="session")
def native_root(tmp_path_factory):
    """A dataset written by lerobot itself (``LeRobotDataset.create``), not by our exporter, with an
    image feature. (1,)-shaped features are handed to lerobot as it stores them (scalars)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path_factory.mktemp("native") / "cube"
    features = {
        "observation.state": {"dtype": "float32", "shape": (6,), "names": [f"j{i}" for i in range(6)]},
        "observation.pose": {"dtype": "float32", "shape": (7,), "names": None},
        "action": {"dtype": "float32", "shape": (6,), "names": None},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "observation.images.cam": {
            "dtype": "image",
            "shape": (8, 8, 3),
            "names": ["height", "width", "channel"],
        },
    }
    ds = LeRobotDataset.create("local/cube", fps=NATIVE_FPS, features=features, root=root, use_videos=False)
    try:
        warnings.filterwarnings("ignore", "Converting input from bool", RuntimeWarning)  # lerobot's histogram
        for e, n in enumerate(NATIVE_LENGTHS):
            for t in range(n):
                ds.add_frame({**native_values(e, t), "task": NATIVE_TASKS[e]})
            for key in ("next.reward", "next.done"):  # numpy 2 + datasets need scalars for (1,) columns
                ds.episode_buffer[key] = [v.reshape(()) for v in ds.episode_buffer[key]]
            ds.save_episode()
    finally:
        ds.finalize()
    return root


def make_demo(n: int = 5, **fields) -> Demonstration:
    """A small valid demonstration; ``fields`` override or add fields."""
    base = {
        "timestamps": torch.arange(n, dtype=torch.float32) / 10,
        "ee_position": torch.zeros(n, 3),
        "ee_quaternion": torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(n, 1),
    }
    base.update(fields)
    return Demonstration(**base)
