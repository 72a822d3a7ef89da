# A policy outside the package: `method=custom method.name=my_method method.target=my_pkg.policies:MyPolicy`
# (a lfd_torch.policies.Policy class or factory, called with **params; add options with +method.params.x=1).
name: ???
params: {}
target: ???
