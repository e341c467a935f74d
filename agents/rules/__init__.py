"""Rules outside learning: seed 000's supervisor (:mod:`.supervisor`, with an optional TTC brake,
config prefix ``ttc_brake``) and seed 004's collision-avoidance layer (:mod:`.avoidance`, config
prefix ``avoidance``)."""
