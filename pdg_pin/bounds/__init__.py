"""The paper's bounds over the joint box: ``compute_bounds`` -> ``DynamicsBounds``.

:mod:`.compute` is the entry point; :mod:`.search` samples the box and refines the best
samples; :mod:`.objectives` are the quantities per sample (lambda_min(M), lambda_max(M),
k_c, k_gi); :mod:`.certify` is the branch-and-bound certificate of k_gi and
:mod:`.cell_queue` its queue of cells.
"""
