# @package _global_
# The draws, not a parameter of the method: train_seed 310000 instead of 300000 seeds both the training
# episodes' starts and the operator (its noise and its wrong-correction draws; seed train_seed + 17).
method:
  name: corrections_std.train_seed_310000
  params:
    name: corrections_std.train_seed_310000
    train_seed: 310000
