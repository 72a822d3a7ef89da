"""Bad input to the mixture models gives a ``ValueError`` that names the argument and the problem
(issue 9, item 9): singular task frames, mismatched batches, ragged batches, non-integer indices."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd_torch import GMM, TPGMM


def _data(*shape: int, seed: int = 0) -> torch.Tensor:
    return torch.randn(*shape, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


@pytest.fixture(scope="module")
def tp() -> TPGMM:
    return TPGMM(3, seed=0).fit(_data(2, 200, 3))


@pytest.fixture(scope="module")
def gmm_batch() -> GMM:
    return GMM(2, seed=0).fit(_data(3, 100, 2))


@pytest.fixture(scope="module")
def tp_batch() -> TPGMM:
    return TPGMM(2, seed=0).fit(_data(3, 2, 100, 2))


@pytest.fixture(scope="module")
def gmm() -> GMM:
    return GMM(2, seed=0).fit(_data(100, 3))


# ---------------------------------------------------------------- singular task frames
@pytest.mark.parametrize("fusion", ["outputs", "components"])
@pytest.mark.parametrize("row", [0, 1, 2])
def test_singular_frame_is_named(tp: TPGMM, fusion: str, row: int) -> None:
    """A frame whose A has a zero row (input or output block) cannot map points into the frame."""
    A = torch.eye(3, dtype=torch.float64).repeat(2, 1, 1)
    A[1, row, row] = 0.0
    b = torch.zeros(2, 3, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"A of frame 1 is singular"):
        tp.predict(torch.linspace(-1, 1, 5), A, b, [0], [1, 2], fusion=fusion)


def test_singular_per_query_frame_names_the_step(tp: TPGMM) -> None:
    A = torch.eye(3, dtype=torch.float64).repeat(2, 5, 1, 1)
    A[0, 3] = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 1.0, 1.0]], dtype=torch.float64)
    b = torch.zeros(2, 3, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"A of frame 0 is singular at query 3"):
        tp.predict(torch.linspace(-1, 1, 5), A, b, [0], [1, 2], fusion="outputs")


# ---------------------------------------------------------------- batch mismatch
@given(b_other=st.integers(1, 6).filter(lambda b: b != 3))
@settings(max_examples=10, deadline=None)
def test_batched_log_prob_with_other_batch_is_named(gmm_batch: GMM, tp_batch: TPGMM, b_other: int) -> None:
    with pytest.raises(ValueError, match=rf"X has a batch of {b_other} but the model has B=3"):
        gmm_batch.log_prob(_data(b_other, 10, 2))
    with pytest.raises(ValueError, match=rf"X_frames has a batch of {b_other} but the model has B=3"):
        tp_batch.log_prob(_data(b_other, 2, 10, 2))
    with pytest.raises(ValueError, match=rf"x_in has a batch of {b_other} but the model has B=3"):
        gmm_batch.predict(_data(b_other, 10, 1), [0], [1])


# ---------------------------------------------------------------- ragged batches
@given(lengths=st.lists(st.integers(3, 12), min_size=2, max_size=4).filter(lambda n: len(set(n)) > 1))
@settings(max_examples=15, deadline=None)
def test_ragged_batch_is_named(lengths: list[int]) -> None:
    ragged = [np.zeros((n, 2)) for n in lengths]
    with pytest.raises(ValueError, match=r"X is ragged: .*same shape"):
        GMM(1).fit(ragged)
    with pytest.raises(ValueError, match=r"X_frames is ragged"):
        TPGMM(1).fit([[np.zeros((n, 2)), np.zeros((n, 2))] for n in lengths])


def test_ragged_nested_lists_are_named() -> None:
    with pytest.raises(ValueError, match=r"X is ragged"):
        GMM(1).fit([[[0.0, 1.0], [1.0, 2.0]], [[0.0, 1.0]]])
    with pytest.raises(ValueError, match=r"X is ragged"):
        GMM(1).fit([[0.0, 1.0], [1.0]])


def test_non_numeric_input_is_named() -> None:
    with pytest.raises(ValueError, match=r"X must be numeric"):
        GMM(1).fit([["a", "b"], ["c", "d"]])


# ---------------------------------------------------------------- non-integer indices
@given(
    bad=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.booleans(),
        st.text(min_size=1, max_size=3),
        st.none(),
    ),
    which=st.sampled_from(["in_dims", "out_dims"]),
)
@settings(max_examples=40, deadline=None)
def test_non_integer_dims_are_rejected(gmm: GMM, tp: TPGMM, bad: object, which: str) -> None:
    dims = {"in_dims": [0], "out_dims": [1, 2]}
    dims[which] = [bad] if which == "in_dims" else [1, bad]
    with pytest.raises(ValueError, match=rf"{which} must hold integer indices"):
        gmm.predict(torch.zeros(4, 1, dtype=torch.float64), **dims)
    A, b = torch.eye(3, dtype=torch.float64).repeat(2, 1, 1), torch.zeros(2, 3, dtype=torch.float64)
    with pytest.raises(ValueError, match=rf"{which} must hold integer indices"):
        tp.predict(torch.zeros(4, 1, dtype=torch.float64), A, b, **dims)


def test_scalar_dims_are_named(gmm: GMM) -> None:
    with pytest.raises(ValueError, match=r"in_dims must be a sequence of integer indices"):
        gmm.predict(torch.zeros(4, 1, dtype=torch.float64), 0, [1])


def test_integer_like_dims_are_accepted(gmm: GMM) -> None:
    """numpy and 0-d torch integers are indices; an integer array works as the whole list."""
    x = torch.linspace(-1, 1, 4, dtype=torch.float64).unsqueeze(-1)
    ref = gmm.predict(x, [0], [1, 2])
    for i_dims, o_dims in (
        ([np.int64(0)], [np.int32(1), 2]),
        ([torch.tensor(0)], torch.tensor([1, 2])),
        (np.array([0]), range(1, 3)),
        ([-3], [-2, -1]),
    ):
        out = gmm.predict(x, i_dims, o_dims)
        torch.testing.assert_close(out[0], ref[0], rtol=0, atol=0)
        torch.testing.assert_close(out[1], ref[1], rtol=0, atol=0)
