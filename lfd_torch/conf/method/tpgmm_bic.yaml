# Single alpha-TP-GMR over the whole task, K by BIC.
# params: keyword arguments of lfd_torch.policies.make_policy("tpgmm_bic", **params) (its defaults when empty).
name: tpgmm_bic
params: {}
target: null
