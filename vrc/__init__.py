"""The ``vrc`` command line: one entry point dispatching to one small module per command."""
import os

# NumPy's and SciPy's OpenBLAS start a thread per core that spins after each call. Nothing vrc
# does is a large matrix product, and beside a session's decoding thread, the build's worker
# processes or other tests those threads only take CPU from the real work (vrc analyze of the
# demo: 5.9 -> 5.4 CPU s, mean of four runs each). A value the user set is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
