"""GP dynamics model (``lfd_torch.gp.DynamicsGP``): refit and prediction cost against plain gpytorch and
scikit-learn, in one process, at the size of seed 003's model (n = 400 transitions, 12 -> 7).

Data: real peg-in-hole transitions (``benchmarks/data/peg_transitions.npz``, recorded by
``benchmarks/record_peg_transitions.py``): inputs ``(s, a)`` (7 + 5, env units), targets ``s' - s``.
The "previous fit" is made on transitions ``[0, 400)``, the refit on ``[k, 400 + k)`` (``k`` = 40 new
transitions: about one episode), as after a training episode (Algorithm 1 line 6).

Timed (median of ``--repeats``):

* fits: ours cold (L-BFGS, float64 and float32), ours warm-started (float64 / float32), plain gpytorch
  (``batch_shape=[7]``, 100 Adam steps, lr 0.1, float64 / float32 -- the issue's reference), sklearn
  (7 ``GaussianProcessRegressor`` s, ``ConstantKernel * RBF(ARD) + WhiteKernel``, its L-BFGS-B, no
  restarts). Each fit's quality: the exact log marginal likelihood of its hyper-parameters, evaluated
  in float64 by :meth:`DynamicsGP.log_marginal_likelihood` (same standardisation);
* predictions of 64 query points: ours mean only, ours mean + exact variance, plain gpytorch in eval
  mode (exact, and with ``fast_pred_var``; caches warm), sklearn ``predict(return_std=True)``;
  the fast-path variance's error against the exact one;
* held-out quality (``--quality-only`` runs just this): the refitted model on every later transition,
  RMSE per state dimension against "no change", and the share of errors inside 1 / 2 predictive sd.

``PYTHONPATH=. python benchmarks/bench_gp.py [--repeats 5] [--out benchmarks/bench_gp.json]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from pathlib import Path

import gpytorch
import numpy as np
import torch

from lfd_torch.gp import DynamicsGP

_DATA = Path(__file__).parent / "data" / "peg_transitions.npz"


def load_xy(start: int, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    d = np.load(_DATA)
    X = np.concatenate([d["obs"], d["action"]], axis=1)[start : start + n]
    Y = (d["next_obs"] - d["obs"])[start : start + n]
    return X, Y


def timed(fn, repeats: int) -> tuple[float, object]:
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def lml_of(X, Y, lengthscale, outputscale, noise) -> float:
    """Exact float64 log marginal likelihood (standardised as DynamicsGP does, in Y's units)."""
    return DynamicsGP.from_hyperparameters(
        X, Y, lengthscale, outputscale, np.maximum(noise, 1e-6), standardize=True
    ).log_marginal_likelihood()


class PlainBatchGP(gpytorch.models.ExactGP):
    def __init__(self, x, y, lik, d_in, d_out):
        super().__init__(x, y, lik)
        b = torch.Size([d_out])
        self.mean_module = gpytorch.means.ZeroMean(batch_shape=b)
        self.covar_module = gpytorch.kernels.ScaleKernel(
            gpytorch.kernels.RBFKernel(ard_num_dims=d_in, batch_shape=b), batch_shape=b
        )

    def forward(self, x):
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def plain_gpytorch(Xs: torch.Tensor, Ys: torch.Tensor, dtype, steps: int = 100):
    d_out = Ys.shape[1]
    xb, yb = Xs.to(dtype).expand(d_out, *Xs.shape), Ys.to(dtype).T.contiguous()
    lik = gpytorch.likelihoods.GaussianLikelihood(batch_shape=torch.Size([d_out])).to(dtype)
    m = PlainBatchGP(xb, yb, lik, Xs.shape[1], d_out).to(dtype)
    m.train(), lik.train()
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, m)
    opt = torch.optim.Adam(m.parameters(), lr=0.1)
    for _ in range(steps):
        opt.zero_grad()
        loss = -mll(m(xb), yb).sum()
        loss.backward()
        opt.step()
    m.eval(), lik.eval()
    return m, lik


def quality(shift: int) -> dict:
    """Held-out prediction quality of the refitted model (fit on transitions [shift, 400 + shift), test
    on every later one): RMSE per state dim against predicting no change, the share of test errors
    inside the 1 / 2 sd bands of the predictive sd (latent variance + noise), in Y units."""
    d = np.load(_DATA)
    X = np.concatenate([d["obs"], d["action"]], axis=1)
    Y = d["next_obs"] - d["obs"]
    g = DynamicsGP().fit(X[:400], Y[:400])
    g.fit(X[shift : 400 + shift], Y[shift : 400 + shift])
    Xt, Yt = X[400 + shift :], Y[400 + shift :]
    mean, var = g.predict(torch.as_tensor(Xt))
    noise_y = g.noise.numpy() * g._stats["y_std"].numpy() ** 2
    sd = np.sqrt(var.numpy() + noise_y)
    err = Yt - mean.numpy()
    names = ["f_x", "f_y", "f_z", "m_x", "m_y", "p_z", "dp_z"]
    return {
        "n_test": len(Xt),
        "rmse": dict(zip(names, np.sqrt((err**2).mean(0)).round(6).tolist(), strict=True)),
        "rmse_no_change": dict(zip(names, np.sqrt((Yt**2).mean(0)).round(6).tolist(), strict=True)),
        "within_1sd": dict(zip(names, (np.abs(err) < sd).mean(0).round(3).tolist(), strict=True)),
        "within_2sd": dict(zip(names, (np.abs(err) < 2 * sd).mean(0).round(3).tolist(), strict=True)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--shift", type=int, default=40, help="new transitions between the two fits")
    ap.add_argument("--out", type=str, default=None)
    ap.add_argument("--quality-only", action="store_true", help="only the held-out prediction quality")
    args = ap.parse_args()
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    if args.quality_only:
        print(json.dumps(quality(args.shift), indent=1))
        return
    X0, Y0 = load_xy(0)
    X1, Y1 = load_xy(args.shift)
    rng = np.random.default_rng(0)
    Q = torch.as_tensor(X1[rng.choice(400, 64, replace=False)] + 0.01 * rng.standard_normal((64, 12)))
    res: dict[str, dict] = {"fit": {}, "predict_64": {}}
    r = args.repeats

    def hyper(g: DynamicsGP):
        return g.lengthscale.numpy(), g.outputscale.numpy(), g.noise.numpy()

    # ---- fits
    for name, dt in (("float64", torch.float64), ("float32", torch.float32)):
        t, g = timed(lambda dt=dt: DynamicsGP(fit_dtype=dt).fit(X1, Y1), max(1, r // 2))
        res["fit"][f"ours cold L-BFGS {g.iterations} it, {name}"] = {
            "s": t,
            "lml": lml_of(X1, Y1, *hyper(g)),
            "evaluations": g.fit_info["evaluations"],
        }
        prev = DynamicsGP(fit_dtype=dt).fit(X0, Y0)
        state = prev.state()

        def warm(state=state, dt=dt):
            g = DynamicsGP.from_state(state)
            g.fit_dtype = dt
            t0 = time.perf_counter()
            g.fit(X1, Y1)
            return time.perf_counter() - t0, g

        ts = [warm() for _ in range(r)]
        g = ts[-1][1]
        res["fit"][f"ours warm L-BFGS {g.warm_iterations} it, {name}"] = {
            "s": statistics.median(x[0] for x in ts),
            "lml": lml_of(X1, Y1, *hyper(g)),
            "evaluations": g.fit_info["evaluations"],
        }
    # warm refits with fewer / more L-BFGS iterations (float64): time and quality
    state = DynamicsGP().fit(X0, Y0).state()
    for it in (5, 10, 15, 30):

        def warm_it(it=it):
            g = DynamicsGP.from_state(state)
            t0 = time.perf_counter()
            g.fit(X1, Y1, iterations=it)
            return time.perf_counter() - t0, g

        ts = [warm_it() for _ in range(max(1, r // 2))]
        g = ts[-1][1]
        res["fit"][f"ours warm L-BFGS {it} it, float64 (sweep)"] = {
            "s": statistics.median(x[0] for x in ts),
            "lml": lml_of(X1, Y1, *hyper(g)),
            "evaluations": g.fit_info["evaluations"],
        }
    ref = DynamicsGP(standardize=True).fit(X1, Y1, iterations=0)  # only for the standardised data
    Xs = torch.as_tensor((X1 - ref._stats["x_mean"].numpy()) / ref._stats["x_std"].numpy())
    Ys = torch.as_tensor((Y1 - ref._stats["y_mean"].numpy()) / ref._stats["y_std"].numpy())
    plain = {}
    for name, dt in (("float64", torch.float64), ("float32", torch.float32)):
        t, (m, lik) = timed(lambda dt=dt: plain_gpytorch(Xs, Ys, dt), 1)
        plain[name] = (m, lik)
        res["fit"][f"plain gpytorch 100 Adam, {name}"] = {
            "s": t,
            "lml": lml_of(
                X1,
                Y1,
                m.covar_module.base_kernel.lengthscale.detach().reshape(7, 12).double().numpy(),
                m.covar_module.outputscale.detach().double().numpy(),
                lik.noise.detach().reshape(7).double().numpy(),
            ),
        }
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    def sk_fit():
        out = []
        for j in range(7):
            k = C(1.0, (1e-3, 1e3)) * RBF(np.ones(12), (1e-2, 1e4)) + WhiteKernel(0.1, (1e-6, 1e1))
            out.append(GaussianProcessRegressor(k, normalize_y=False).fit(Xs.numpy(), Ys[:, j].numpy()))
        return out

    t, sks = timed(sk_fit, 1)
    res["fit"]["sklearn L-BFGS-B (7 GPRs)"] = {
        "s": t,
        "lml": lml_of(
            X1,
            Y1,
            np.stack([s.kernel_.k1.k2.length_scale for s in sks]),
            np.array([s.kernel_.k1.k1.constant_value for s in sks]),
            np.array([s.kernel_.k2.noise_level for s in sks]),
        ),
    }

    # ---- predictions (64 points), warm caches
    g = DynamicsGP().fit(X1, Y1)
    g.predict(Q)
    n_rep = 200
    t, _ = timed(lambda: [g.predict_mean(Q) for _ in range(n_rep)], r)
    res["predict_64"]["ours mean"] = {"ms": t / n_rep * 1e3}
    t, (mu, var) = timed(lambda: [g.predict(Q) for _ in range(n_rep)][-1], r)
    res["predict_64"]["ours mean + exact var"] = {"ms": t / n_rep * 1e3}
    m, lik = plain["float64"]
    Qs = ((Q - ref._stats["x_mean"]) / ref._stats["x_std"]).expand(7, 64, 12)
    with torch.no_grad():
        m(Qs)

        def gp_exact():
            out = lik(m(Qs)) if False else m(Qs)
            return out.mean, out.variance

        def gp_fast():
            with gpytorch.settings.fast_pred_var():
                out = m(Qs)
                return out.mean, out.variance

        gp_fast()
        t, (_, v_exact) = timed(lambda: [gp_exact() for _ in range(20)][-1], r)
        res["predict_64"]["plain gpytorch exact mean + var"] = {"ms": t / 20 * 1e3}
        t, (_, v_fast) = timed(lambda: [gp_fast() for _ in range(20)][-1], r)
        res["predict_64"]["plain gpytorch fast_pred_var mean + var"] = {
            "ms": t / 20 * 1e3,
            "max_abs_var_error_vs_exact": float((v_fast - v_exact).abs().max()),
            "max_rel_var_error_vs_exact": float(
                ((v_fast - v_exact).abs() / v_exact.abs().clamp_min(1e-12)).max()
            ),
        }
    t, _ = timed(lambda: [s.predict(Qs[0].numpy(), return_std=True) for s in sks], r)
    res["predict_64"]["sklearn predict(return_std) x 7"] = {"ms": t * 1e3}
    base = res["predict_64"]["ours mean"]["ms"]
    for v in res["predict_64"].values():
        v["ratio_to_ours_mean"] = v["ms"] / base
    fbase = res["fit"][f"ours warm L-BFGS {DynamicsGP().warm_iterations} it, float64"]["s"]
    for v in res["fit"].values():
        v["ratio_to_ours_warm_float64"] = v["s"] / fbase
    res["held_out_quality"] = quality(args.shift)
    print(json.dumps(res, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
