# A method outside the package: `method=custom method.name=my_method method.target=my_pkg.methods:MyMethod`
# (a lfd_torch.eval.method.Method class or factory -- LfD policy, RL agent, ... -- called with **params; add options with +method.params.x=1).
name: ???
params: {}
target: ???
