# Single alpha-TP-GMR over the whole task, K = 8 (seed 000 baseline).
# params: keyword arguments of lfd_torch.policies.make_policy("tpgmm_k8", **params) (its defaults when empty).
name: tpgmm_k8
params: {}
target: null
