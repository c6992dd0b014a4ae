"""hybridgen: scale a handful of robot demonstrations into thousands (HybridGen, ICCV 2025).

Importing this package loads no simulator, torch or VLM client; those load lazily in the
stage that needs them.
"""

__version__ = "0.1.0"
