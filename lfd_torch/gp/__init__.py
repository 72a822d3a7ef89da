"""Gaussian-process models in torch (gpytorch 1.15.2).

* :class:`DynamicsGP` (:mod:`lfd_torch.gp.dynamics`) -- seed 003's GP dynamics model (sec. 4.1,
  eq. 23-27): independent exact GPs per output as one gpytorch batch model, ARD squared-exponential
  kernel with signal variance, Gaussian noise, standardisation stored in the model, exact marginal
  likelihood fitted by warm-started L-BFGS, cached Cholesky / ``K^-1 y`` for fast batched predictions
  of the mean and the latent variance.
"""

from lfd_torch.gp.dynamics import DynamicsGP

__all__ = ["DynamicsGP"]
