"""The numpy quaternion module of the simulation (``lfd_torch.geometry.quat_np``) agrees with the torch
module to 1e-12 on random input, matches MuJoCo's ``mju_`` functions bitwise where it reproduces
them, validates its input by name, and is the only numpy place these helpers are defined (issue 9
item 14): an AST scan of the package finds no other definition of them."""

from __future__ import annotations

import ast
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

import lfd_torch
from lfd_torch.geometry import quat_np
from lfd_torch.geometry import quaternion as qt

TOL = 1e-12
RNG = np.random.default_rng(12)


def _unit(*shape: int) -> np.ndarray:
    q = RNG.normal(size=(*shape, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _t(x: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(x, dtype=torch.float64)


def _close(a: np.ndarray, b: torch.Tensor) -> None:
    assert a.shape == tuple(b.shape)
    assert np.abs(a - b.numpy()).max() <= TOL


@pytest.mark.parametrize("shape", [(), (7,), (3, 5)])
def test_numpy_and_torch_quaternion_helpers_agree_to_1e_12(shape: tuple[int, ...]) -> None:
    p, q = _unit(*shape), _unit(*shape)
    _close(quat_np.quat_mul(p, q), qt.quat_mul(_t(p), _t(q)))
    _close(quat_np.quat_conj(q), qt.quat_conj(_t(q)))
    axis, angle = RNG.normal(size=(*shape, 3)), RNG.uniform(-4, 4, size=shape)
    _close(quat_np.axis_angle_to_quat(axis, angle), qt.axis_angle_to_quat(_t(axis), _t(np.asarray(angle))))
    rv = RNG.normal(size=(*shape, 3))
    _close(quat_np.rotvec_to_quat(rv), qt.rotvec_to_quat(_t(rv)))
    _close(quat_np.quat_to_matrix(q), qt.quat_to_matrix(_t(q)))
    rot = qt.quat_to_matrix(_t(q)).numpy()
    _close(quat_np.matrix_to_quat(rot), qt.matrix_to_quat(_t(rot)))
    for full in (True, False):
        _close(quat_np.rotation_error(p, q, full), qt.rotation_error(_t(p), _t(q), full))
    s = RNG.uniform(0, 1, size=shape)
    _close(quat_np.quat_slerp(p, q, s), qt.quat_slerp(_t(p), _t(q), _t(np.asarray(s))))


def test_agreement_holds_at_the_edge_cases() -> None:
    """Identity, opposite hemispheres, tiny rotations (series / small-angle branches), near-equal slerp."""
    e = np.array([1.0, 0.0, 0.0, 0.0])
    tiny = quat_np.rotvec_to_quat(np.array([1e-13, -2e-13, 5e-14]))
    small = quat_np.rotvec_to_quat(np.array([1e-5, 2e-5, -1e-5]))
    q = _unit()
    for a, b in [(e, e), (q, -q), (e, tiny), (small, e), (q, quat_np.quat_mul(small, q))]:
        for full in (True, False):
            _close(quat_np.rotation_error(a, b, full), qt.rotation_error(_t(a), _t(b), full))
        _close(quat_np.quat_slerp(a, b, 0.3), qt.quat_slerp(_t(a), _t(b), _t(np.asarray(0.3))))
    for rv in (np.zeros(3), np.array([1e-13, 0, 0]), np.array([1e-4, 0, 0]), np.array([np.pi, 0, 0])):
        _close(quat_np.rotvec_to_quat(rv), qt.rotvec_to_quat(_t(rv)))
    flips = (np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0]))
    for rot in (np.eye(3), *flips):
        _close(quat_np.matrix_to_quat(rot), qt.matrix_to_quat(_t(rot)))


def test_product_and_matrix_equal_mujoco_bitwise() -> None:
    """The sim relied on ``mju_mulQuat`` / ``mju_quat2Mat``: the numpy versions give the same bits."""
    out, mat = np.zeros(4), np.zeros(9)
    for _ in range(200):
        a, b = _unit(), RNG.normal(size=4)
        mujoco.mju_mulQuat(out, a, b)
        assert np.array_equal(quat_np.quat_mul(a, b), out)
        mujoco.mju_quat2Mat(mat, a)
        assert np.array_equal(quat_np.quat_to_matrix(a).ravel(), mat)


def test_one_quaternion_paths_equal_the_batched_expressions_bitwise() -> None:
    """``quat_to_matrix`` / ``rotvec_to_quat`` of one input (scalar math, for the 125 Hz loop) give
    the bits of the batched version, also for unnormalised, tiny and identity input."""
    q = np.concatenate([_unit(300), RNG.normal(size=(50, 4)), 1e-200 * _unit(5), [[1.0, 0, 0, 0]]])
    batched = quat_np.quat_to_matrix(q)
    assert np.array_equal(np.stack([quat_np.quat_to_matrix(x) for x in q]), batched)
    r = np.concatenate([RNG.normal(size=(300, 3)), 1e-13 * RNG.normal(size=(5, 3)), np.zeros((1, 3))])
    assert np.array_equal(np.stack([quat_np.rotvec_to_quat(x) for x in r]), quat_np.rotvec_to_quat(r))


def test_matrix_to_quat_round_trip_and_hemisphere() -> None:
    q = _unit(50)
    back = quat_np.matrix_to_quat(quat_np.quat_to_matrix(q))
    assert np.all(back[:, 0] >= 0)
    assert np.abs(np.abs((back * q).sum(-1)) - 1).max() < 1e-12


def test_validators_and_bad_shapes_name_the_argument() -> None:
    assert np.array_equal(quat_np.as_vector([1, 2, 3], 3, "pos"), [1.0, 2.0, 3.0])
    assert np.allclose(quat_np.as_quat([2.0, 0, 0, 0], "quat"), [1, 0, 0, 0])
    with pytest.raises(ValueError, match="pos must be a finite \\(3,\\)"):
        quat_np.as_vector([1.0, np.nan, 0.0], 3, "pos")
    with pytest.raises(ValueError, match="pos must be a finite \\(3,\\)"):
        quat_np.as_vector([1.0, 0.0], 3, "pos")
    with pytest.raises(ValueError, match="goal quat must be a finite non-zero"):
        quat_np.as_quat(np.zeros(4), "goal quat")
    with pytest.raises(ValueError, match="q must be a finite non-zero"):
        quat_np.as_quat([1.0, np.inf, 0, 0], "q")
    with pytest.raises(ValueError, match=r"p must have shape \(\.\.\., 4\)"):
        quat_np.quat_mul(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="axis must be non-zero"):
        quat_np.axis_angle_to_quat(np.zeros(3), 1.0)
    with pytest.raises(ValueError, match=r"rot must have shape \(\.\.\., 3, 3\)"):
        quat_np.matrix_to_quat(np.eye(4))


#: the helpers of issue 9 item 14, under the names they had as copies and the names they have now
HELPER_NAMES = {
    "quat_mul",
    "quat_conj",
    "quat_to_mat",
    "quat_to_matrix",
    "mat_to_quat",
    "matrix_to_quat",
    "quat_from_axis_angle",
    "axis_angle_to_quat",
    "_axis_angle_quat",
    "quat_z",
    "_rotx_quat",
    "quat_exp_rotvec",
    "rotvec_to_quat",
    "quat_log_error",
    "quat_error",
    "quat_error_batch",
    "rotation_error",
    "slerp",
    "_slerp",
    "quat_slerp",
    "as_quat",
    "as_vector",
}
#: the two modules that define them: the torch one and the numpy one
HOMES = {"geometry/quaternion.py", "geometry/quat_np.py"}


def test_no_other_module_defines_the_quaternion_helpers() -> None:
    root = Path(lfd_torch.__file__).resolve().parent
    found = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel in HOMES:
            continue
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.name in HELPER_NAMES:
                found.append(f"{rel}:{node.lineno} {node.name}")
    assert not found, "quaternion helpers defined outside lfd_torch/geometry: " + ", ".join(found)
    defined = set()
    for home in HOMES:
        tree = ast.parse((root / home).read_text())
        defined |= {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert {"quat_mul", "axis_angle_to_quat", "matrix_to_quat", "rotation_error", "quat_slerp"} <= defined
