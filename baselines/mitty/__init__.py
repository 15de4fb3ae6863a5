"""Mitty (Wan 2.2 in-context video diffusion) for h2r-bench: codec, text encoder, in-context transformer,
sampler, weights IO, trainer and the ``mitty`` adapter. Nothing heavy is imported here."""
