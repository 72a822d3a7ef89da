torch_threads: 1          # per job; jobs run in parallel (2 threads on 2 loaded cores were 6x slower)
deterministic: false
resume: true              # skip complete runs, reuse logged episodes of interrupted ones
