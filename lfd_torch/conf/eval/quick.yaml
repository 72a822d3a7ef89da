# Quick variant: 3 episodes per condition.
conditions: [retrieval, novel_initial, novel_goal]
n_retrieval: 3
n_novel_initial: 3
n_novel_goal: 3
goal_offset_xy: 0.02
goal_yaw_deg: 15.0
novel_seed: 100000
progress: true
plots: true
plot_episodes: 3
