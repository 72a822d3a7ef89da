# @package _global_
# Jobs one after the other in this process (Hydra's default launcher).
defaults:
  - override /hydra/launcher: basic
