# 5 demonstrations per set from the joint-space kinesthetic-like teacher (joint 3 held, with the
# human features of lfd_torch.sim.insert_rotate_teacher), at 50 Hz, written to <run dir>/dataset as
# LeRobot v3.0 and read back.
source: demonstrator
n_demos: 5
fps: 50.0
seed_stride: 1000          # run seed s -> teacher seeds s*1000 .. s*1000+4
randomize_goal: false
hold_after_success: false
path: null
repo_id: local/insert_rotate
require_success: true
