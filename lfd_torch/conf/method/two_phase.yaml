# Two-phase framework (seed 000 sec. 2): approaching alpha-TP-GMR + assembling TP-GMR, switch strategy, orientation / wrench GMR, phase impedance.
# params: keyword arguments of lfd_torch.policies.make_policy("two_phase", **params) (its defaults when empty).
name: two_phase
params: {}
target: null
