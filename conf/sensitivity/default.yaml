# @package _global_
# The sensitivity study's reference point: method=corrections_std exactly as conf/method/corrections_std.yaml
# (alpha 1, Sigma_y null, K by BIC, the default operator). Nothing is overridden.
