"""Every ``hddpg bench`` entry, one module each (:data:`hddpg.cli.BENCHES` registers them and
:mod:`benches.cli` is the ``hddpg bench`` subcommand); none of the packages it measures imports
a bench, so no package pulls another's heavy side for a benchmark:

- :mod:`benches.sim`: the simulator in process and over Zenoh lockstep;
- :mod:`benches.train` and :mod:`benches.update`: training throughput and one update on each path;
- :mod:`benches.serve`: the policy server's latency, memory and start-up, and its ONNX
  inference against torch actors rebuilt from the same bundle (:mod:`export.torch_from_onnx`);
- :mod:`benches.tour`: goal after goal on one running server;
- :mod:`benches.safety`: the policy server's safety figures (:mod:`benches.server_safety`)
  and the sim bridge's under a command flood (:mod:`benches.sim_flood`);
- :mod:`benches.replay`: replay and offline evaluation of an hour of lidar recorded from the
  simulator;
- :mod:`benches.paper`, :mod:`benches.value_fit`, :mod:`benches.subgoals`: the paper's protocol,
  whether the high networks can hold the maze's value, how well a high level points the way.
"""

__all__: list[str] = []
