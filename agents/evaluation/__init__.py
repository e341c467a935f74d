"""Evaluation: one episode runner and one result type (:mod:`.episodes`), one table printer and
the plots (:mod:`.report`), braking metrics (:mod:`.braking`), the town, highway and latency
measurements, and how ``mjdrive eval TASK`` runs each kind of task (:mod:`.commands`)."""
