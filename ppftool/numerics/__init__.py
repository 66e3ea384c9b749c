"""Shared numerics: linear systems, the beam, rational fits, root loci, the PPF loop continuous
and sampled, and the compiled loop simulation. Nothing here knows of stages, files or the CLI."""
