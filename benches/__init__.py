"""The ``hddpg bench`` entries that measure across packages, so that none of those packages
imports another's heavy side for a benchmark:

- :mod:`benches.serve`: the policy server's latency, memory and start-up, and its ONNX
  inference against torch actors rebuilt from the same bundle (:mod:`export.torch_from_onnx`);
- :mod:`benches.replay`: replay and offline evaluation of an hour of lidar recorded from the
  simulator (:mod:`sim_bridge`);
- :mod:`benches.safety`: the policy server's safety figures (:mod:`benches.server_safety`)
  and the sim bridge's under a command flood (:mod:`benches.sim_flood`).

A bench of one package lives beside it: :mod:`benches.sim`, :mod:`benches.train`,
:mod:`benches.update`, :mod:`benches.paper`, :mod:`benches.server_safety`.
:data:`hddpg.cli.BENCHES` registers them all.
"""

__all__: list[str] = []
