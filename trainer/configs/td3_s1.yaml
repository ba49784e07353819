# TD3 (twin critic, delayed actor, target smoothing, Gaussian exploration) on scenario 1 with the
# paper's budget (SPEC section 2): 400 episodes of at most 500 steps. A fourth baseline beside the
# paper's; everything else is the default of trainer/config.py.
run:
  algo: td3
  scenario: 1
  episodes: 400
  max_steps: 500
