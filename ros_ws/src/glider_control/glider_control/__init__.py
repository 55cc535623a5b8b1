"""Glide-path controller for the underwater glider."""

import os

# The nodes' matrices are small (at most 25 x 25): OpenBLAS threads only add contention on
# a loaded machine (seen: 0.02 ms expm calls taking 10 ms). One thread unless the user says.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
