# @package _global_
# The draws, not a parameter of the method: train_seed 320000 instead of 300000 seeds both the training
# episodes' starts and the operator (its noise and its wrong-correction draws; seed train_seed + 17).
method:
  name: corrections_std.train_seed_320000
  params:
    name: corrections_std.train_seed_320000
    train_seed: 320000
