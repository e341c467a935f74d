"""The learning side of mjdrive, built on torchrl.

* :mod:`agents.registry`: every task name -> its training config, success rule, shipped
  policy, evaluation, film and table columns (the simulator side's registry is
  :data:`mjdrive.tasks.TASKS`);
* :mod:`agents.learner`: configs, networks, DQN / Double DQN from torchrl's parts,
  training, policy files and the actors rebuilt from them;
* :mod:`agents.rules`: rules outside learning, seed 000's supervisor (with an optional
  TTC brake) and seed 004's collision-avoidance layer;
* :mod:`agents.evaluation`: one episode runner and one result type, with the town,
  highway and braking tables and plots on top;
* :mod:`agents.film`: one film loop for every task; :mod:`agents.cli`: the command line.

Agents act on the simulator through torchrl environments (:mod:`mjdrive.envs`) and read
tasks' classes for their inputs; films and the guide baseline see a task's state through
the environment's control-step hook and ``call``. Nothing in ``mjdrive`` imports ``agents``.
"""
