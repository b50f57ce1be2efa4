# The next move chosen by the learner (eq. 5), with the probabilities it was chosen from.
uint8 MOVE_LEFT=0
uint8 MOVE_STRAIGHT=1
uint8 MOVE_RIGHT=2
# How eq. 5 chose: no candidate (random), one candidate, all candidates above mu2 (random
# among them), least confident candidate, the first move of a run, or (greedy selection)
# the most confident candidate.
uint8 RULE_RANDOM_ALL=0
uint8 RULE_SINGLE=1
uint8 RULE_RANDOM_CONFIDENT=2
uint8 RULE_LEAST_CONFIDENT=3
uint8 RULE_FIRST=4
uint8 RULE_MOST_CONFIDENT=5
std_msgs/Header header
uint32 episode
uint8 move
uint8 rule
# p_k = P(move k is safe | images) for L, S, R (NaN when not computed).
float32[3] probabilities
