# HDDPG on scenario 1 with the paper's budget (SPEC section 2): 400 episodes of at most 500 steps.
# Everything else is the default of trainer/config.py (the paper's hyperparameters).
run:
  algo: hddpg
  scenario: 1
  episodes: 400
  max_steps: 500
