"""What GMM and TP-GMM share: hyper-parameters, fitted-parameter storage (with or without a leading
batch of models), indexing into a batch, the convergence warning and persistence."""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from os import PathLike
from typing import Any, ClassVar, TypeVar

import torch

from lfd_torch.mixtures._fitting import RegScale, fit_sweep, information_criteria, n_free_parameters
from lfd_torch.mixtures.em import FlatParams
from lfd_torch.mixtures.gaussian import component_log_prob, safe_cholesky

M = TypeVar("M", bound="MixtureModel")


def save_state(state: dict[str, Any], path: str | PathLike[str]) -> None:
    """``torch.save`` a dict of tensors and plain values (loadable with ``weights_only=True``)."""
    torch.save(state, path)


def load_state(
    path: str | PathLike[str], fmt: str, map_location: str | torch.device | None = None
) -> dict[str, Any]:
    """Load a file written by :func:`save_state` without arbitrary unpickling and check its format tag."""
    state = torch.load(path, map_location=map_location, weights_only=True)
    if not isinstance(state, dict) or state.get("format") != fmt:
        raise ValueError(f"{path} is not an lfd_torch {fmt.split('/')[0].split('.')[-1]} file (format {fmt})")
    return state


class MixtureModel(ABC):
    """Base of :class:`~lfd_torch.mixtures.GMM` and :class:`~lfd_torch.mixtures.TPGMM`.

    Parameters are stored with a leading batch dimension (of 1 for a single model); the public
    ``weights`` / ``means`` / ``covariances`` drop it unless the model was fitted on a batch.
    """

    FORMAT: ClassVar[str] = ""

    def __init__(
        self,
        n_components: int = 1,
        reg_covar: float = 1e-6,
        max_iter: int = 100,
        tol: float = 1e-3,
        n_init: int = 1,
        seed: int = 0,
        reg_scale: RegScale = "variance",
    ) -> None:
        if int(n_components) < 1:
            raise ValueError(f"n_components must be >= 1, got {n_components}")
        if reg_scale not in ("variance", "absolute"):
            raise ValueError(f"reg_scale must be 'variance' or 'absolute', got {reg_scale!r}")
        self.n_components = int(n_components)
        self.reg_covar = float(reg_covar)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.n_init = int(n_init)
        self.seed = int(seed)
        self.reg_scale: RegScale = reg_scale
        self._weights: torch.Tensor | None = None
        self._means: torch.Tensor | None = None
        self._covs: torch.Tensor | None = None
        self._batched = False
        self.converged_: torch.Tensor | None = None
        self.n_iter_: torch.Tensor | None = None
        self.lower_bound_: torch.Tensor | None = None

    # ------------------------------------------------------------------ configuration
    def config(self) -> dict[str, Any]:
        """Hyper-parameters as plain values (``type(self)(**model.config())`` rebuilds an unfitted copy)."""
        return {
            "n_components": self.n_components,
            "reg_covar": self.reg_covar,
            "max_iter": self.max_iter,
            "tol": self.tol,
            "n_init": self.n_init,
            "seed": self.seed,
            "reg_scale": self.reg_scale,
        }

    def fit_config(self) -> dict[str, Any]:
        """:meth:`config` without ``n_components``: what a derived model with other components keeps."""
        return {k: v for k, v in self.config().items() if k != "n_components"}

    def _set(self, w: torch.Tensor, m: torch.Tensor, c: torch.Tensor, batched: bool) -> None:
        self._weights, self._means, self._covs, self._batched = w, m, c, batched
        self.n_components = int(w.shape[-1])

    def _fit_frames(
        self,
        x: torch.Tensor,
        batched: bool,
        frames: bool,
        init: FlatParams | None = None,
        progress: bool = False,
    ) -> None:
        """Run EM on ``x`` (B, J, N, D) with this model's hyper-parameters and store the result."""
        res = fit_sweep(x, [self.n_components], init_params=init, progress=progress, **self.fit_config())
        means = res.means[:, 0] if frames else res.means[:, 0, 0]
        covs = res.covariances[:, 0] if frames else res.covariances[:, 0, 0]
        self._set(res.weights[:, 0], means, covs, batched)
        sel = (slice(None), 0) if batched else (0, 0)
        self.converged_, self.n_iter_, self.lower_bound_ = (
            res.converged[sel],
            res.n_iter[sel],
            res.log_likelihood[sel],
        )
        if not bool(res.converged.all()):
            warnings.warn(
                f"{type(self).__name__} EM did not converge in {self.max_iter} iterations for "
                f"{int((~res.converged).sum())} of {res.converged.numel()} model(s); raise max_iter or tol",
                RuntimeWarning,
                stacklevel=3,
            )

    def _require_fitted(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        if self._weights is None or self._means is None or self._covs is None:
            name = type(self).__name__
            raise RuntimeError(f"this {name} is not fitted yet; call fit or build it with {name}.from_params")
        return self._weights, self._means, self._covs

    def _unbatch(self, t: torch.Tensor) -> torch.Tensor:
        return t if self._batched else t[0]

    # ------------------------------------------------------------------ parameters
    @property
    def weights(self) -> torch.Tensor:
        """Mixing weights (K,), or (B, K) for a batch of models."""
        return self._unbatch(self._require_fitted()[0])

    @property
    def means(self) -> torch.Tensor:
        """Component means; shape in the subclass docstring."""
        return self._unbatch(self._require_fitted()[1])

    @property
    def covariances(self) -> torch.Tensor:
        """Component covariances; shape in the subclass docstring."""
        return self._unbatch(self._require_fitted()[2])

    @property
    def n_features(self) -> int:
        return self._require_fitted()[1].shape[-1]

    @property
    def batch_size(self) -> int | None:
        """B for a batched model, None otherwise."""
        return self._require_fitted()[0].shape[0] if self._batched else None

    def __getitem__(self: M, i: int) -> M:
        """The i-th model of a batch, as an unbatched model."""
        w, m, c = self._require_fitted()
        if not self._batched:
            raise TypeError(f"indexing needs a batched {type(self).__name__}")
        out = type(self)(**self.config())
        out._set(w[i : i + 1], m[i : i + 1], c[i : i + 1], False)
        return out

    @staticmethod
    def _log_weights(w: torch.Tensor) -> torch.Tensor:
        return torch.where(w > 0, w.log(), float("-inf"))

    # ------------------------------------------------------------------ densities
    @abstractmethod
    def _frame_params(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Parameters in the frame layout: weights (B, K), means (B, J, K, D), covariances (B, J, K, D, D)."""

    @abstractmethod
    def _frame_points(self, X: Any) -> torch.Tensor:
        """Validated points in the frame layout (B, J, N, D)."""

    def _weighted_log_prob(self, X: Any) -> torch.Tensor:
        """``log pi_k + sum_j log N(X[j, n]; mu_k^(j), Sigma_k^(j))``: (B, K, N)."""
        w, m, c = self._frame_params()
        x = self._frame_points(X)
        chol = safe_cholesky(c, "component covariance")
        return component_log_prob(x, m, chol).sum(1) + self._log_weights(w).unsqueeze(-1)

    def log_prob(self, X: Any) -> torch.Tensor:
        """log-likelihood per point (joint over frames for a TP-GMM): (N,), or (B, N). Differentiable."""
        return self._unbatch(torch.logsumexp(self._weighted_log_prob(X), dim=-2))

    def responsibilities(self, X: Any) -> torch.Tensor:
        """Posterior p(k | x): (N, K), or (B, N, K)."""
        return self._unbatch(torch.softmax(self._weighted_log_prob(X), dim=-2).transpose(-1, -2))

    def score(self, X: Any) -> torch.Tensor:
        """Mean log-likelihood per point: scalar, or (B,) for a batched model."""
        return self.log_prob(X).mean(-1)

    def n_parameters(self) -> int:
        """Free parameters ``K - 1 + K J (D + D (D + 1) / 2)`` (J = 1 for a GMM)."""
        _, m, _ = self._frame_params()
        return n_free_parameters(self.n_components, m.shape[-1], m.shape[1])

    def bic(self, X: Any) -> torch.Tensor:
        """Bayesian information criterion ``-2 N score + n_p log N`` (lower is better)."""
        n = self._frame_points(X).shape[-2]
        return information_criteria(self.score(X), n, self.n_parameters())[0]

    def aic(self, X: Any) -> torch.Tensor:
        """Akaike information criterion ``-2 N score + 2 n_p`` (lower is better)."""
        n = self._frame_points(X).shape[-2]
        return information_criteria(self.score(X), n, self.n_parameters())[1]

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, Any]:
        """Tensors (with the leading batch of 1 for single models) and plain configuration."""
        w, m, c = self._require_fitted()
        return {
            "format": self.FORMAT,
            "batched": self._batched,
            "config": self.config(),
            "weights": w.detach().cpu(),
            "means": m.detach().cpu(),
            "covariances": c.detach().cpu(),
        }

    @classmethod
    def from_state_dict(cls: type[M], state: dict[str, Any]) -> M:
        """Rebuild a model from :meth:`state_dict` (checks the format tag and the parameters)."""
        if state.get("format") != cls.FORMAT:
            raise ValueError(f"not an lfd_torch {cls.__name__} state (format {cls.FORMAT})")
        w, m, c = state["weights"], state["means"], state["covariances"]
        batched = bool(state["batched"])
        model = cls.from_params(
            w if batched else w[0],
            m if batched else m[0],
            c if batched else c[0],
            **{k: v for k, v in state["config"].items() if k != "n_components"},
        )
        return model

    @classmethod
    @abstractmethod
    def from_params(cls: type[M], weights: Any, means: Any, covariances: Any, **kwargs: Any) -> M:
        """Build a model from parameters (kept as given, so gradients flow to them)."""

    def save(self, path: str | PathLike[str]) -> None:
        """Write the model with ``torch.save`` (tensors + plain config; loads with ``weights_only``)."""
        save_state(self.state_dict(), path)

    @classmethod
    def load(cls: type[M], path: str | PathLike[str], map_location: str | torch.device | None = None) -> M:
        """Load a model saved by :meth:`save` without arbitrary unpickling (``weights_only=True``)."""
        return cls.from_state_dict(load_state(path, cls.FORMAT, map_location))

    def __repr__(self) -> str:
        fitted = self._weights is not None
        extra = f", D={self.n_features}" if fitted else ""
        if fitted and self._batched:
            extra += f", batch={self.batch_size}"
        return f"{type(self).__name__}(n_components={self.n_components}{extra}, fitted={fitted})"
