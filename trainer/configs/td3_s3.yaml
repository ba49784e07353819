# TD3 (twin critic, delayed actor, target smoothing, Gaussian exploration) on scenario 3 with the
# paper's budget (SPEC section 2): 800 episodes of at most 1000 steps. A fourth baseline beside the
# paper's; everything else is the default of trainer/config.py.
run:
  algo: td3
  scenario: 3
  episodes: 800
  max_steps: 1000
