"""The learning side of mjdrive, built on torchrl: networks, DQN / Double DQN,
the braking and driving policies, the supervisor, training and evaluation.

It sees the simulator only through torchrl environments (``mjdrive.envs``);
nothing in ``mjdrive`` imports it. It fills in with the learning issue.
"""
