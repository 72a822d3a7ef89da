# @package _global_
# hydra-ray-launcher on a local Ray cluster started for the sweep (127.0.0.1, dashboard off).
defaults:
  - override /hydra/launcher: ray
hydra:
  launcher:
    ray:
      init:
        address: null
        num_cpus: 2
        include_dashboard: false
        _node_ip_address: 127.0.0.1
      remote:
        num_cpus: 1
