"""The numerical contract between the numpy reference and the compiled kernels.

The QP kernel (``safewing.filters.qp_kernel``), its reference (:mod:`safewing.filters.qp_reference`)
and the compiled engine read these numbers from here, so that the reference and the kernels
decide alike (the same bits).
"""

#: A constraint row whose normal is shorter than this is treated as zero (its test is ``0 >= b``).
ROW_NORM_TINY = 1e-12
