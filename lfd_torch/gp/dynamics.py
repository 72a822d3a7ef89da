"""Gaussian-process dynamics model (seed 003 sec. 4.1, eq. 23-27) on gpytorch 1.15.2.

:class:`DynamicsGP` learns ``x~ = (s, a) -> Delta s = s' - s`` (or any ``X (n, d_in) -> Y (n, d_out)``)
with one independent exact GP per output dimension, held as one gpytorch batch model
(``batch_shape = [d_out]``, not a Python loop over outputs):

* prior: zero mean (eq. 23 with ``m = 0``), kernel ``sigma_f^2 exp(-1/2 (x - x')^T Lambda^-1 (x - x'))``
  with ARD lengthscales (eq. 24; gpytorch ``ScaleKernel(RBFKernel(ard_num_dims=d_in))``), Gaussian
  noise ``sigma_eps^2`` per output (``GaussianLikelihood``, noise floor ``min_noise``);
* standardisation stored in the model (``standardize=True``): inputs and outputs are shifted and
  scaled by the training data's mean and standard deviation (a column with zero spread keeps scale
  1); hyper-parameters live in the standardised space, predictions come back in ``Y``'s units;
* fitting: maximise the exact marginal likelihood (gpytorch ``ExactMarginalLogLikelihood``, Cholesky
  at every size: ``max_cholesky_size`` is raised above ``n`` so gpytorch never switches to its
  iterative solvers) with L-BFGS (``torch.optim.LBFGS``, strong-Wolfe line search), ``iterations``
  iterations on the first fit and ``warm_iterations`` on every later fit, which starts from the
  previous hyper-parameters (warm start); optionally in float32 (``fit_dtype``) while the prediction
  cache stays in ``dtype`` (float64 by default);
* prediction (eq. 25-27): ``mean = k_*^T (K + sigma_eps^2 I)^-1 y`` and the latent variance
  ``var = k_** - k_*^T (K + sigma_eps^2 I)^-1 k_*`` (noise excluded, exact -- no ``fast_pred_var``
  -- clamped at 0). What does not change between fits is cached when the data are conditioned on:
  the Cholesky factor ``L`` of ``K + sigma_eps^2 I``, ``alpha = (K + sigma_eps^2 I)^-1 y`` and the
  training inputs divided by the lengthscales, so a prediction costs one cross-covariance
  (``d_out x m x n``), one mat-vec for the mean and, for the variance, one triangular solve. The
  cross-covariance is computed here in plain torch (``|z|^2 + |z'|^2 - 2 z.z'`` of the
  lengthscale-scaled inputs, as gpytorch's ``RBFKernel`` does): calling gpytorch's kernel per query
  costs more than the whole target of 2 ms. The tests check it against gpytorch's kernel and
  scikit-learn's ``GaussianProcessRegressor``. Gradients flow through :meth:`DynamicsGP.predict`
  with respect to the query inputs (the cache is constant).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gpytorch
import torch

__all__ = ["DynamicsGP"]

_FORMAT = "lfd_torch.gp.DynamicsGP/1"
_DTYPES = {"float64": torch.float64, "float32": torch.float32}


class _BatchExactGP(gpytorch.models.ExactGP):
    """``d_out`` independent exact GPs as one gpytorch batch model (zero mean, ARD RBF x scale)."""

    def __init__(
        self,
        train_x: torch.Tensor,
        train_y: torch.Tensor,
        likelihood: gpytorch.likelihoods.GaussianLikelihood,
        d_in: int,
        d_out: int,
    ) -> None:
        super().__init__(train_x, train_y, likelihood)
        batch = torch.Size([d_out])
        self.mean_module = gpytorch.means.ZeroMean(batch_shape=batch)
        self.covar_module = gpytorch.kernels.ScaleKernel(
            gpytorch.kernels.RBFKernel(ard_num_dims=d_in, batch_shape=batch), batch_shape=batch
        )

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def _as_matrix(name: str, a: Any, dtype: torch.dtype, device: torch.device | None) -> torch.Tensor:
    t = torch.as_tensor(a)
    if t.ndim != 2:
        raise ValueError(f"{name} must be a 2-d array (n, d), got shape {tuple(t.shape)}")
    if not t.is_floating_point():
        t = t.to(torch.float64)
    bad = ~torch.isfinite(t)
    if bad.any():
        rows = torch.nonzero(bad.any(dim=1)).flatten()[:5].tolist()
        raise ValueError(f"{name} contains NaN or inf ({int(bad.sum())} entries; rows {rows}...)")
    return t.to(dtype=dtype, device=device)


class DynamicsGP:
    """Independent exact GPs per output (see the module docstring).

    :param standardize: standardise inputs and outputs with the training data's statistics.
    :param dtype: dtype of the model and of the prediction cache (float64 by default).
    :param fit_dtype: dtype of the marginal-likelihood optimisation (default ``dtype``); float32 is
        about twice as fast, the cache is rebuilt in ``dtype`` from the fitted hyper-parameters.
    :param iterations: L-BFGS iterations of the first fit (``max_iter`` of one ``LBFGS.step``).
    :param warm_iterations: L-BFGS iterations of each later fit (warm-started from the last one).
    :param min_noise: lower bound of the noise variance (standardised units when ``standardize``).
    :param device: torch device (default: CPU).

    Attributes after a fit: :attr:`fit_info` (``iterations``, ``evaluations``, ``loss`` -- the negative
    marginal log likelihood per point summed over outputs, in the standardised space -- ``seconds``,
    ``warm``), :attr:`n_fits`.
    """

    def __init__(
        self,
        *,
        standardize: bool = True,
        dtype: torch.dtype = torch.float64,
        fit_dtype: torch.dtype | None = None,
        iterations: int = 50,
        warm_iterations: int = 10,
        min_noise: float = 1e-6,
        device: str | torch.device | None = None,
    ) -> None:
        if dtype not in _DTYPES.values() or (fit_dtype is not None and fit_dtype not in _DTYPES.values()):
            raise ValueError(
                f"dtype and fit_dtype must be torch.float32 or torch.float64, got {dtype}, {fit_dtype}"
            )
        if int(iterations) < 0 or int(warm_iterations) < 0:
            raise ValueError(f"iterations must be >= 0, got {iterations}, {warm_iterations}")
        if not (min_noise > 0 and math.isfinite(min_noise)):
            raise ValueError(f"min_noise must be a positive number, got {min_noise}")
        self.standardize = bool(standardize)
        self.dtype = dtype
        self.fit_dtype = fit_dtype or dtype
        self.iterations = int(iterations)
        self.warm_iterations = int(warm_iterations)
        self.min_noise = float(min_noise)
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.d_in: int | None = None
        self.d_out: int | None = None
        self.n_fits = 0
        self.fit_info: dict[str, Any] = {}
        self._gp: _BatchExactGP | None = None
        self._lik: gpytorch.likelihoods.GaussianLikelihood | None = None
        self._cache: dict[str, torch.Tensor] | None = None

    # ------------------------------------------------------------------ data and model
    @property
    def is_fitted(self) -> bool:
        """Whether the model is conditioned on data (fitted, built from hyper-parameters or loaded)."""
        return self._cache is not None

    @property
    def n_train(self) -> int:
        """Number of training points (0 before any data)."""
        return 0 if self._cache is None else int(self._cache["x"].shape[0])

    def _validate(self, X: Any, Y: Any) -> tuple[torch.Tensor, torch.Tensor]:
        X = _as_matrix("X", X, self.dtype, self.device)
        Y = _as_matrix("Y", Y, self.dtype, self.device)
        if X.shape[0] != Y.shape[0]:
            raise ValueError(
                f"X and Y must have the same number of rows, got X {tuple(X.shape)}, Y {tuple(Y.shape)}"
            )
        if X.shape[0] < 2:
            raise ValueError(f"DynamicsGP needs at least 2 training points, got {X.shape[0]}")
        if X.shape[1] < 1 or Y.shape[1] < 1:
            raise ValueError(f"X and Y need at least one column, got X {tuple(X.shape)}, Y {tuple(Y.shape)}")
        if self.d_in is not None and (X.shape[1], Y.shape[1]) != (self.d_in, self.d_out):
            raise ValueError(
                f"this DynamicsGP maps {self.d_in} -> {self.d_out} dims, "
                f"got X {tuple(X.shape)}, Y {tuple(Y.shape)}"
            )
        return X, Y

    def _set_stats(self, X: torch.Tensor, Y: torch.Tensor) -> None:
        if self.standardize:
            xs, ys = X.std(dim=0), Y.std(dim=0)
            self._stats = {
                "x_mean": X.mean(dim=0),
                "x_std": torch.where(xs > 0, xs, torch.ones_like(xs)),
                "y_mean": Y.mean(dim=0),
                "y_std": torch.where(ys > 0, ys, torch.ones_like(ys)),
            }
        else:
            self._stats = {
                "x_mean": X.new_zeros(X.shape[1]),
                "x_std": X.new_ones(X.shape[1]),
                "y_mean": Y.new_zeros(Y.shape[1]),
                "y_std": Y.new_ones(Y.shape[1]),
            }

    def _train_tensors(
        self, X: torch.Tensor, Y: torch.Tensor, dtype: torch.dtype
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Standardised training data in gpytorch's batch layout: x (d_out, n, d_in), y (d_out, n)."""
        s = self._stats
        xs = ((X - s["x_mean"]) / s["x_std"]).to(dtype)
        ys = ((Y - s["y_mean"]) / s["y_std"]).to(dtype)
        assert self.d_out is not None
        return xs.expand(self.d_out, *xs.shape), ys.T.contiguous()

    def _new_model(self, X: torch.Tensor, Y: torch.Tensor) -> None:
        self.d_in, self.d_out = int(X.shape[1]), int(Y.shape[1])
        batch = torch.Size([self.d_out])
        self._lik = gpytorch.likelihoods.GaussianLikelihood(
            batch_shape=batch, noise_constraint=gpytorch.constraints.GreaterThan(self.min_noise)
        )
        xb, yb = self._train_tensors(X, Y, self.dtype)
        self._gp = _BatchExactGP(xb, yb, self._lik, self.d_in, self.d_out)
        self._gp.to(device=self.device, dtype=self.dtype)
        self._lik.to(device=self.device, dtype=self.dtype)

    # ------------------------------------------------------------------ fitting
    def fit(self, X: Any, Y: Any, iterations: int | None = None) -> DynamicsGP:
        """Fit the hyper-parameters by the exact marginal likelihood and condition on ``(X, Y)``.

        :param X: inputs (n, d_in), e.g. ``(s, a)`` in env units; :param Y: targets (n, d_out),
            e.g. ``s' - s``. ``n >= 2``, finite values.
        :param iterations: L-BFGS iterations (default :attr:`iterations` on the first fit,
            :attr:`warm_iterations` afterwards; 0 conditions on the data with the current
            hyper-parameters).
        :returns: self. A fit whose loss is not finite (a failed Cholesky) is undone: the previous
            hyper-parameters are kept, with a warning, and ``fit_info["failed"]`` is True.
        """
        X, Y = self._validate(X, Y)
        t0 = time.perf_counter()
        warm = self._gp is not None
        self._set_stats(X, Y)
        if not warm:
            self._new_model(X, Y)
        assert self._gp is not None and self._lik is not None
        n_iter = (
            (self.warm_iterations if warm else self.iterations) if iterations is None else int(iterations)
        )
        before = {k: v.clone() for k, v in self._gp.state_dict().items()}  # includes the likelihood
        evaluations, loss_value, failed = 0, float("nan"), False
        if n_iter > 0:
            fd = self.fit_dtype
            self._gp.to(fd)
            self._lik.to(fd)
            xb, yb = self._train_tensors(X, Y, fd)
            self._gp.set_train_data(xb, yb, strict=False)
            self._gp.train()
            self._lik.train()
            mll = gpytorch.mlls.ExactMarginalLogLikelihood(self._lik, self._gp)
            opt = torch.optim.LBFGS(
                list(self._gp.parameters()), lr=1.0, max_iter=n_iter, line_search_fn="strong_wolfe"
            )

            def closure() -> torch.Tensor:
                nonlocal evaluations
                evaluations += 1
                opt.zero_grad()
                loss = -mll(self._gp(xb), yb).sum()
                loss.backward()
                return loss

            with gpytorch.settings.max_cholesky_size(10**9), warnings.catch_warnings():
                warnings.simplefilter("ignore", gpytorch.utils.warnings.NumericalWarning)
                try:
                    opt.step(closure)
                    with torch.no_grad():
                        loss_value = float(-mll(self._gp(xb), yb).sum())
                except (RuntimeError, ValueError) as e:  # NotPSDError is a RuntimeError
                    failed, loss_value = True, float("nan")
                    warnings.warn(
                        f"DynamicsGP.fit: optimisation failed ({e}); keeping the previous hyper-parameters",
                        stacklevel=2,
                    )
            failed = failed or not math.isfinite(loss_value)
            self._gp.to(self.dtype)
            self._lik.to(self.dtype)
            if failed:
                self._gp.load_state_dict(before)
                if not warm:
                    warnings.warn(
                        "DynamicsGP.fit: first fit failed; using gpytorch's initial hyper-parameters",
                        stacklevel=2,
                    )
        self._condition(X, Y)
        self.n_fits += 1
        self.fit_info = {
            "iterations": n_iter,
            "evaluations": evaluations,
            "loss": loss_value,
            "seconds": time.perf_counter() - t0,
            "warm": warm,
            "failed": failed,
        }
        return self

    # ------------------------------------------------------------------ conditioning and the cache
    def _condition(self, X: torch.Tensor, Y: torch.Tensor) -> None:
        """Set ``(X, Y)`` as the training data and build the prediction cache (in :attr:`dtype`)."""
        assert self._gp is not None and self._lik is not None
        xb, yb = self._train_tensors(X, Y, self.dtype)
        self._gp.set_train_data(xb, yb, strict=False)
        self._gp.eval()
        self._lik.eval()
        with torch.no_grad():
            ls = self._gp.covar_module.base_kernel.lengthscale.detach().reshape(self.d_out, 1, self.d_in)
            os_ = self._gp.covar_module.outputscale.detach().reshape(self.d_out)
            noise = self._lik.noise.detach().reshape(self.d_out)
            with gpytorch.settings.lazily_evaluate_kernels(False):
                K = self._gp.covar_module(xb).to_dense()
            n = X.shape[0]
            K = K + noise[:, None, None] * torch.eye(n, dtype=self.dtype, device=self.device)
            L, info = torch.linalg.cholesky_ex(K)
            if bool((info > 0).any()):
                bad = torch.nonzero(info > 0).flatten().tolist()
                raise RuntimeError(
                    f"DynamicsGP: K + noise I is not positive definite for output(s) {bad} "
                    f"(noise {noise[bad].tolist()}); duplicate inputs need a larger noise"
                )
            alpha = torch.cholesky_solve(yb.unsqueeze(-1), L).squeeze(-1)
            z = xb[0] / ls  # (d_out, n, d_in)
        st = self._stats
        # query side: z_q = (x - x_mean) / (x_std * l) = x * w - b per output; augmented with
        # [-|z_q|^2 / 2, 1], train side with [1, log sigma_f^2 - |z|^2 / 2], one bmm gives log k_*
        w = 1.0 / (st["x_std"] * ls)  # (d_out, 1, d_in)
        zt_aug = torch.cat(
            [z, torch.ones_like(z[..., :1]), (os_.log()[:, None] - 0.5 * (z * z).sum(-1)).unsqueeze(-1)], -1
        )
        self._cache = {
            "x": X.detach().clone(),
            "y": Y.detach().clone(),
            "w": w,
            "b": st["x_mean"] * w,  # (d_out, 1, d_in)
            "zt_aug": zt_aug.transpose(-1, -2).contiguous(),  # (d_out, d_in + 2, n)
            "os": os_,
            "log_os": os_.log()[:, None, None],  # (d_out, 1, 1)
            "L": L,
            "alpha": alpha.unsqueeze(-1),  # (d_out, n, 1), standardised
            "alpha_y": (alpha * st["y_std"][:, None]).unsqueeze(-1),  # (d_out, n, 1), in Y units
            "y_train_std": yb,  # (d_out, n), standardised targets
        }

    @classmethod
    def from_hyperparameters(
        cls,
        X: Any,
        Y: Any,
        lengthscale: Any,
        outputscale: Any,
        noise: Any,
        standardize: bool = False,
        **kwargs: Any,
    ) -> DynamicsGP:
        """A model conditioned on ``(X, Y)`` with exactly these hyper-parameters (no fitting).

        :param X: (n, d_in); :param Y: (n, d_out).
        :param lengthscale: ARD lengthscales ``l`` (d_out, d_in) (eq. 24's ``Lambda = diag(l^2)``).
        :param outputscale: signal variances ``sigma_f^2`` (d_out,).
        :param noise: noise variances ``sigma_eps^2`` (d_out,), each ``>= min_noise``.
        :param standardize: apply the model's standardisation first (the hyper-parameters are then
            in the standardised space).
        :param kwargs: the other constructor arguments (``dtype``, ``min_noise``, ...).
        """
        gp = cls(standardize=standardize, **kwargs)
        X, Y = gp._validate(X, Y)
        d_in, d_out = X.shape[1], Y.shape[1]
        ls = torch.as_tensor(lengthscale, dtype=gp.dtype, device=gp.device)
        os_ = torch.as_tensor(outputscale, dtype=gp.dtype, device=gp.device)
        nz = torch.as_tensor(noise, dtype=gp.dtype, device=gp.device)
        for name, t, shape in (
            ("lengthscale", ls, (d_out, d_in)),
            ("outputscale", os_, (d_out,)),
            ("noise", nz, (d_out,)),
        ):
            if tuple(t.shape) != shape:
                raise ValueError(
                    f"{name} must have shape {shape} for X (n, {d_in}) and Y (n, {d_out}), "
                    f"got {tuple(t.shape)}"
                )
            if not bool(torch.isfinite(t).all()) or not bool((t > 0).all()):
                raise ValueError(f"{name} must be finite and > 0, got {t.tolist()}")
        if bool((nz < gp.min_noise).any()):
            raise ValueError(f"noise must be >= min_noise = {gp.min_noise}, got {nz.tolist()}")
        gp._set_stats(X, Y)
        gp._new_model(X, Y)
        assert gp._gp is not None and gp._lik is not None
        gp._gp.covar_module.base_kernel.lengthscale = ls.reshape(d_out, 1, d_in)
        gp._gp.covar_module.outputscale = os_
        gp._lik.noise = nz.reshape(d_out, 1)
        gp._condition(X, Y)
        return gp

    # ------------------------------------------------------------------ hyper-parameters
    def _need(self) -> dict[str, torch.Tensor]:
        if self._cache is None:
            raise RuntimeError("DynamicsGP: no data yet (call fit() or from_hyperparameters() first)")
        return self._cache

    @property
    def lengthscale(self) -> torch.Tensor:
        """ARD lengthscales (d_out, d_in) (standardised input units when :attr:`standardize`)."""
        self._need()
        assert self._gp is not None
        return self._gp.covar_module.base_kernel.lengthscale.detach().reshape(self.d_out, self.d_in).clone()

    @property
    def outputscale(self) -> torch.Tensor:
        """Signal variances sigma_f^2 (d_out,)."""
        return self._need()["os"].clone()

    @property
    def noise(self) -> torch.Tensor:
        """Noise variances sigma_eps^2 (d_out,)."""
        self._need()
        assert self._lik is not None
        return self._lik.noise.detach().reshape(self.d_out).clone()

    # ------------------------------------------------------------------ prediction
    def predict(self, X: torch.Tensor, return_var: bool = True) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Predictive mean and latent variance (eq. 25-27) at query points.

        :param X: queries (..., m, d_in) (any leading batch dims), same units as the training ``X``;
            a torch tensor (gradients flow to it) or an array.
        :returns: ``mean`` (..., m, d_out) and ``var`` (..., m, d_out) (the latent function's variance,
            noise excluded, clamped at 0; None when ``return_var`` is False), in ``Y``'s units and in
            the dtype / device of ``X`` (computed in :attr:`dtype`).
        """
        c = self._need()
        Xq = torch.as_tensor(X)
        if not Xq.is_floating_point():
            Xq = Xq.to(torch.float64)
        if Xq.ndim < 1 or Xq.shape[-1] != self.d_in:
            raise ValueError(f"X must have shape (..., m, {self.d_in}), got {tuple(Xq.shape)}")
        if not bool(torch.isfinite(Xq).all()):
            raise ValueError("DynamicsGP.predict: X contains NaN or inf")
        out_dtype, out_device = Xq.dtype, Xq.device
        lead = Xq.shape[:-1]
        q = Xq.reshape(-1, self.d_in).to(device=self.device, dtype=self.dtype)
        ks = self._cross_covariance(q, c)  # (d_out, m, n)
        mean = torch.bmm(ks, c["alpha_y"]).squeeze(-1).T + self._stats["y_mean"]  # (m, d_out)
        var = None
        if return_var:
            w = torch.linalg.solve_triangular(c["L"], ks.transpose(-1, -2), upper=False)  # (d_out, n, m)
            v = (c["os"].unsqueeze(-1) - (w * w).sum(-2)).clamp_min(0.0)  # (d_out, m)
            var = (
                (v.T * self._stats["y_std"] ** 2)
                .to(device=out_device, dtype=out_dtype)
                .reshape(*lead, self.d_out)
            )
        return mean.to(device=out_device, dtype=out_dtype).reshape(*lead, self.d_out), var

    @staticmethod
    def _cross_covariance(q: torch.Tensor, c: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """``k(x_q, X) = sigma_f^2 exp(-|z_q - z|^2 / 2)`` (d_out, m, n) for raw queries ``q`` (m, d_in):
        ``log k = [z_q, -|z_q|^2/2, 1] . [z, 1, log sigma_f^2 - |z|^2/2]`` in one batched product."""
        zq = q.unsqueeze(0) * c["w"] - c["b"]  # (d_out, m, d_in)
        zq_aug = torch.cat([zq, -0.5 * (zq * zq).sum(-1, keepdim=True), torch.ones_like(zq[..., :1])], -1)
        log_k = torch.bmm(zq_aug, c["zt_aug"])
        # (rounding can put log k a hair above log sigma_f^2; the variance is clamped at 0 anyway)
        return log_k.exp_() if not log_k.requires_grad else torch.exp(log_k)

    def predict_mean(self, X: torch.Tensor) -> torch.Tensor:
        """Predictive mean only (..., m, d_out) (the cheap path of :meth:`predict`)."""
        return self.predict(X, return_var=False)[0]

    def log_marginal_likelihood(self) -> float:
        """``log p(Y | X)`` of the training data under the current hyper-parameters, summed over the
        outputs, in ``Y``'s units (with standardisation the change of variables adds
        ``-n sum_j log std_j``)."""
        c = self._need()
        n = c["x"].shape[0]
        y = c["y_train_std"]  # (d_out, n) standardised
        quad = (y * c["alpha"].squeeze(-1)).sum(-1)
        logdet = torch.log(torch.diagonal(c["L"], dim1=-2, dim2=-1)).sum(-1)
        lml = -0.5 * quad - logdet - 0.5 * n * math.log(2 * math.pi)
        return float(lml.sum() - n * torch.log(self._stats["y_std"]).sum())

    # ------------------------------------------------------------------ save / load
    def state(self) -> dict[str, Any]:
        """The model as tensors and plain values (what :meth:`save` writes)."""
        c = self._need()
        assert self._gp is not None
        return {
            "format": _FORMAT,
            "standardize": self.standardize,
            "dtype": str(self.dtype).removeprefix("torch."),
            "fit_dtype": str(self.fit_dtype).removeprefix("torch."),
            "iterations": self.iterations,
            "warm_iterations": self.warm_iterations,
            "min_noise": self.min_noise,
            "n_fits": self.n_fits,
            "x": c["x"].cpu(),
            "y": c["y"].cpu(),
            "gp_state": {k: v.detach().cpu() for k, v in self._gp.state_dict().items()},
        }

    def save(self, path: str | Path) -> Path:
        """Write the model (training data, standardisation, hyper-parameters) with ``torch.save``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save(self.state(), path)
        return path

    @classmethod
    def from_state(cls, state: Mapping[str, Any], device: str | torch.device | None = None) -> DynamicsGP:
        """Rebuild a model from :meth:`state` (the cache is recomputed, bit-identical)."""
        if state.get("format") != _FORMAT:
            raise ValueError(f"not a DynamicsGP state (format {state.get('format')!r}, expected {_FORMAT!r})")
        gp = cls(
            standardize=bool(state["standardize"]),
            dtype=_DTYPES[state["dtype"]],
            fit_dtype=_DTYPES[state["fit_dtype"]],
            iterations=int(state["iterations"]),
            warm_iterations=int(state["warm_iterations"]),
            min_noise=float(state["min_noise"]),
            device=device,
        )
        X, Y = gp._validate(state["x"], state["y"])
        gp._set_stats(X, Y)
        gp._new_model(X, Y)
        assert gp._gp is not None
        gp._gp.load_state_dict({k: v.to(gp.device) for k, v in state["gp_state"].items()})
        gp._condition(X, Y)
        gp.n_fits = int(state["n_fits"])
        return gp

    @classmethod
    def load(cls, path: str | Path, device: str | torch.device | None = None) -> DynamicsGP:
        """Load a :meth:`save` file (``torch.load(weights_only=True)``)."""
        return cls.from_state(torch.load(Path(path), map_location="cpu", weights_only=True), device=device)
