"""The learner: training configs, Q-networks, DQN / Double DQN from torchrl's parts, the training
loop, policy and training-state files, and greedy actors rebuilt from policy files."""
