# D4PG on scenario 2 with the paper's budget (SPEC section 2): 700 episodes of at most 600 steps.
# Everything else is the default of trainer/config.py (the paper's hyperparameters).
run:
  algo: d4pg
  scenario: 2
  episodes: 700
  max_steps: 600
