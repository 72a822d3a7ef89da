# Quick variant: the 9 retrieval episodes, 5 novel initial and 5 novel goal poses.
conditions: [retrieval, novel_initial, novel_goal]
n_retrieval: null
n_novel_initial: 5
n_novel_goal: 5
goal_offset_xy: 0.02
goal_yaw_deg: 15.0
novel_seed: 100000
progress: true
plots: true
plot_episodes: 3
