"""The numpy point GMR (``lfd_torch.mixtures.gmr_np``, the controller's per-command query) agrees with
the torch GMR (:func:`~lfd_torch.mixtures.gmr.condition_prepared` / ``GMM.predict``) to 1e-12 relative,
for both covariance forms, near and far from the components; it rejects batched conditioners and bad
covariance names by name; and it is the only numpy GMR in the package (an AST scan)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
import torch

import lfd_torch
from lfd_torch import GMM
from lfd_torch.mixtures.gmr import condition_prepared, prepare_conditioning
from lfd_torch.mixtures.gmr_np import PointConditioner, condition_point

TOL = 1e-12


def _rel(a: np.ndarray, b: torch.Tensor) -> float:
    ref = b.numpy()
    assert a.shape == ref.shape
    return float(np.abs(a - ref).max() / max(np.abs(ref).max(), 1e-300))


@pytest.mark.parametrize("covariance", ["exact", "sum_h2"])
@pytest.mark.parametrize(("in_dims", "out_dims"), [([0], [1, 2, 3]), ([1, 2, 3], [0]), ([0, 2], [3, 1])])
def test_numpy_point_gmr_agrees_with_torch_to_1e_12(
    demo_points: torch.Tensor, covariance: str, in_dims: list[int], out_dims: list[int]
) -> None:
    gmm = GMM(7, seed=0).fit(demo_points)
    cond = gmm.conditioner(in_dims, out_dims)
    pc = PointConditioner.from_conditioner(cond)
    assert pc.n_components == 7 and pc.n_out == len(out_dims)
    g = np.random.default_rng(3)
    lo, hi = demo_points[:, in_dims].min(0).values.numpy(), demo_points[:, in_dims].max(0).values.numpy()
    queries = [g.uniform(lo, hi) for _ in range(40)] + [hi + 2.0 * (hi - lo), lo - 0.5]  # and far away
    for x in queries:
        mean, cov = condition_point(pc, x, covariance)  # type: ignore[arg-type]
        t_mean, t_cov, _ = condition_prepared(cond, torch.from_numpy(x)[None], covariance)  # type: ignore[arg-type]
        assert _rel(mean, t_mean[0]) <= TOL
        assert _rel(cov, t_cov[0]) <= TOL
        p_mean, p_cov = gmm.predict(torch.from_numpy(x)[None], in_dims, out_dims, covariance=covariance)  # type: ignore[arg-type,misc]
        assert _rel(mean, p_mean[0]) <= TOL and _rel(cov, p_cov[0]) <= TOL


def test_point_conditioner_rejects_batched_models_and_unknown_covariance_forms(
    demo_points: torch.Tensor,
) -> None:
    gmm = GMM(3, seed=0).fit(demo_points)
    w, m, c = gmm.weights, gmm.means, gmm.covariances
    batched = prepare_conditioning(
        w.log().expand(2, -1), m.expand(2, -1, -1), c.expand(2, -1, -1, -1), [0], [1]
    )
    with pytest.raises(ValueError, match="unbatched Conditioner"):
        PointConditioner.from_conditioner(batched)
    pc = PointConditioner.from_conditioner(gmm.conditioner([0], [1, 2]))
    with pytest.raises(ValueError, match="covariance must be 'exact' or 'sum_h2'"):
        condition_point(pc, np.array([0.5]), "full")  # type: ignore[arg-type]


def test_gmr_np_is_the_only_numpy_gmr_in_the_package() -> None:
    root = Path(lfd_torch.__file__).resolve().parent
    names = {"condition_point", "PointConditioner"}
    found = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.FunctionDef | ast.ClassDef) and node.name in names:
                found.append(path.relative_to(root).as_posix())
    assert found == ["mixtures/gmr_np.py", "mixtures/gmr_np.py"]
