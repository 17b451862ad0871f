"""numba kernels: flat arrays in, arrays out; no classes, no I/O.

FASTMATH lets LLVM fuse a·b + c into one FMA instruction ("contract") and nothing else: no
reassociation, no reciprocal tricks, NaN and infinity handled as usual. A fused result differs
from the unfused one by at most one rounding, which keeps granulab within 1e-11 of Yade over 300
steps of the reference packing, and saves about a tenth of the contact-loop time.
"""

FASTMATH = {"contract"}
