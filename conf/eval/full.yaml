# The full experiment's conditions (distributions: lfd_torch/eval/conditions.py).
conditions: [retrieval, novel_initial, novel_goal]
n_retrieval: null         # all demonstrations' frames (9, Table 1)
n_novel_initial: 50       # the paper used 4
n_novel_goal: 50
goal_offset_xy: 0.02      # case moved uniformly in +-2 cm (x, y)
goal_yaw_deg: 15.0        # ... and rotated uniformly in +-15 deg
novel_seed: 100000
progress: true
plots: true
plot_episodes: 9
