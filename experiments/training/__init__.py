"""Training: the PPO/SAC trainer and its callbacks, the pipelined trainer, the hyperparameter
search, the learning-speed study, run fingerprints and the privileged-critic policy.
"""
