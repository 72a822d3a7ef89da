# Single alpha-TP-GMR over the whole task, K = 13 (seed 000 baseline).
# params: keyword arguments of lfd_torch.policies.make_policy("tpgmm_k13", **params) (its defaults when empty).
name: tpgmm_k13
params: {}
target: null
