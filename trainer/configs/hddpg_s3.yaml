# HDDPG on scenario 3 with the paper's budget (SPEC section 2): 800 episodes of at most 1000 steps.
# Everything else is the default of trainer/config.py (the paper's hyperparameters).
run:
  algo: hddpg
  scenario: 3
  episodes: 800
  max_steps: 1000
