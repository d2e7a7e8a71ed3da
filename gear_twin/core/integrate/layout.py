"""
Array layouts and sizes shared by the compiled kernels and the stepper.

Numbers only: the length of one step map and where its parts start, the tangent block length,
the per-lane record of an open tangent block, the columns of the forcing table. numba reads
them as compile-time constants.
"""

N_TANGENT = 3
"""Tangent vectors per lane: two of the full 6-D system and one of the mesh block (z5, z6)."""
N_MAP = 46
"""Numbers per step map (``maps.step_maps``): M (6 x 6, row-major), c (6), the mesh 2 x 2."""
MAP_C = 36
"""Index of c (the affine part, 6 numbers) in a step map."""
MAP_MESH = 42
"""Index of the mesh block's 2 x 2 tangent map (row-major, 4 numbers) in a step map."""
MAX_MAP_STEPS = 512
"""Step maps are built up to this many steps per period (3 x 512 maps, 0.56 MB per lane); above
it every step goes through the stage evaluation. The choice depends on the steps per period
only, never on the batch, so a lane's numbers stay the same at any batch width."""
TANGENT_BLOCK = 8
"""Steps per tangent block map (``maps.block_maps``): a power of two; block maps are built
when it divides the steps per period."""
N_BLOCK_STATE = 16
"""Per-lane numbers of the tangent block in progress between calls (``batch.advance``'s
``block``, shape (16, lanes)): its step count, its map row, then u, v (6 each) and mv (2) as
they were at the block's start; the rows are named below."""
BLOCK_STEPS, BLOCK_ROW, BLOCK_U, BLOCK_V, BLOCK_MV = 0, 1, 2, 8, 14
"""Rows of ``block``: the open block's step count (0: none open), its map row, and where its
u (6), v (6) and mv (2) start."""
MAX_CROSSINGS = 6
"""Most located dead-zone crossings in one step; further ones in the same step are stepped over."""
TAB_G, TAB_COS, TAB_SIN = 0, 1, 2
"""Columns of the forcing table (``forcing.forcing_table``): stiffness g, cos and sin of the
phase."""
