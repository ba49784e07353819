"""Export trained actors to ONNX bundles the torch-free policy server runs.

:func:`export.bundle_writer.export_bundle` writes ``low.onnx`` (and ``high.onnx`` for HDDPG)
with a dynamic batch axis, a ``policy.yaml`` manifest, and checks onnxruntime against torch.
Reading and verifying a bundle is the serving side's job: :mod:`policy_server.bundle`.
"""

__all__: list[str] = []
