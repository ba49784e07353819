# TD3 (twin critic, delayed actor, target smoothing, Gaussian exploration) on scenario 2 with the
# paper's budget (SPEC section 2): 700 episodes of at most 600 steps. A fourth baseline beside the
# paper's; everything else is the default of trainer/config.py.
run:
  algo: td3
  scenario: 2
  episodes: 700
  max_steps: 600
